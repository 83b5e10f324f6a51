"""Run independent cases in parallel: as Ray tasks (a local instance or a cluster) or in local processes.

One interface (:class:`Executor`), two engines:

- :class:`RayExecutor`: ``ray.init()`` starts a local instance with the machine's cores (or
  ``jobs`` of them) when no address is given, or joins a cluster (``"auto"``,
  ``"ray://HOST:PORT"``). Each case is one task requesting as many CPUs as it asks for (the
  ray-casting threads of a replay). Large inputs every case reads (maps, logs) are put in the
  object store once (``ray.put``) and passed by reference, so each node fetches them once however
  many of its cases read them.
- :class:`LocalExecutor`: a pool of local processes (no Ray needed); the shared inputs are sent
  to each worker process once, when it starts.

A case names a shared input by a :class:`Shared` placeholder among its arguments. In the worker
it runs inside :func:`_call`, which times it and turns an exception into error text: a failing
case comes back as an :class:`Outcome` with ``error`` set and never stops the others.
:meth:`Executor.run` yields outcomes as they finish; leaving it early (Ctrl-C, an exception in
the caller) cancels the cases not yet finished.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import socket
import sys
import time
import traceback
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any

from localizer.errors import LocalizerError


@dataclass(frozen=True)
class Shared:
    """A case argument that stands for the shared input of this name (see :meth:`Executor.run`)."""

    name: str


@dataclass(frozen=True)
class Task:
    """One case: ``function(*args)`` in a worker, ``Shared`` arguments replaced by their objects.

    Attributes
    ----------
    function : callable
        A module-level function (workers import it by name).
    args : tuple
        Its positional arguments; :class:`Shared` placeholders only at the top level.
    cpus : int
        CPUs the case keeps busy (Ray's ``num_cpus`` of its task).
    """

    function: Callable[..., Any]
    args: tuple[Any, ...]
    cpus: int = 1


@dataclass(frozen=True)
class Outcome:
    """A finished case.

    Attributes
    ----------
    index : int
        Position of its task in the list given to :meth:`Executor.run`.
    value : object
        What the function returned (None if it failed).
    error : str or None
        The exception's traceback if it raised (or why the worker was lost), else None.
    wall_s : float
        Seconds the function ran in the worker.
    worker : str
        ``host:pid`` of the worker process.
    """

    index: int
    value: Any = None
    error: str | None = None
    wall_s: float = 0.0
    worker: str = ""

    @property
    def ok(self) -> bool:
        return self.error is None


def _call(function: Callable[..., Any], *args: Any) -> tuple[Any, str | None, float, str]:
    """Run one case in a worker: (value, error text, seconds, worker)."""
    start = time.perf_counter()
    try:
        value, error = function(*args), None
    except Exception:  # a failing case is a result, not a crash of the sweep
        value, error = None, traceback.format_exc()
    return value, error, time.perf_counter() - start, f"{socket.gethostname()}:{os.getpid()}"


class Executor(ABC):
    """Runs tasks; use as a context manager (``with make_executor(...) as executor:``)."""

    #: "ray" or "local".
    name: str = ""

    @abstractmethod
    def slots(self, cpus: int = 1) -> int:
        """How many tasks of ``cpus`` CPUs run at once."""

    @abstractmethod
    def describe(self) -> str:
        """One line for the user: where the tasks run."""

    @abstractmethod
    def run(self, tasks: Sequence[Task], shared: Mapping[str, Any] | None = None) -> Iterator[Outcome]:
        """Run ``tasks``, yielding each :class:`Outcome` as it finishes (in finishing order).

        Parameters
        ----------
        tasks : sequence of Task
        shared : mapping of str to object, optional
            The objects :class:`Shared` arguments name; each is shipped to a node (Ray) or a
            worker process (local) once.
        """

    def close(self) -> None:
        """Release the workers (and the Ray instance this executor started)."""

    def __enter__(self) -> "Executor":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _resolve(args: tuple[Any, ...], shared: Mapping[str, Any]) -> tuple[Any, ...]:
    missing = sorted({a.name for a in args if isinstance(a, Shared)} - set(shared))
    if missing:
        raise LocalizerError(f"no shared input named {', '.join(missing)}")
    return tuple(shared[a.name] if isinstance(a, Shared) else a for a in args)


# --- local processes -------------------------------------------------------------------------

_WORKER_SHARED: dict[str, Any] = {}


def _init_worker(shared: Mapping[str, Any]) -> None:
    _WORKER_SHARED.clear()
    _WORKER_SHARED.update(shared)


def _local_call(function: Callable[..., Any], *args: Any) -> tuple[Any, str | None, float, str]:
    return _call(function, *_resolve(args, _WORKER_SHARED))


class LocalExecutor(Executor):
    """A pool of ``jobs`` local processes (by default one per core), started fresh (forkserver).

    A task asking for more than one CPU takes one process but runs that many threads: the pool
    has ``jobs // cpus`` processes for a run whose tasks ask for ``cpus``.
    """

    name = "local"

    def __init__(self, jobs: int | None = None) -> None:
        self.jobs = max(1, jobs or os.cpu_count() or 1)

    def slots(self, cpus: int = 1) -> int:
        return max(1, self.jobs // max(1, cpus))

    def describe(self) -> str:
        return f"{self.jobs} local process(es)"

    def run(self, tasks: Sequence[Task], shared: Mapping[str, Any] | None = None) -> Iterator[Outcome]:
        if not tasks:
            return
        shared = dict(shared or {})
        context = multiprocessing.get_context("forkserver" if sys.platform != "win32" else "spawn")
        workers = min(len(tasks), self.slots(max(t.cpus for t in tasks)))
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_init_worker, initargs=(shared,))
        pending: dict[Future[Any], int] = {}
        try:
            for index, task in enumerate(tasks):
                _resolve(task.args, shared)  # a missing name fails here, not in a worker
                pending[pool.submit(_local_call, task.function, *task.args)] = index
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    index = pending.pop(future)
                    try:
                        value, error, wall, worker = future.result()
                    except Exception as lost:  # the worker died (a crash, killed): the case fails
                        value, error, wall, worker = None, f"worker lost: {type(lost).__name__}: {lost}", 0.0, ""
                    yield Outcome(index, value, error, wall, worker)
        finally:
            if not pending:
                pool.shutdown(wait=True)
            else:  # interrupted: drop the cases queued and stop those running
                processes = list((getattr(pool, "_processes", None) or {}).values())
                pool.shutdown(wait=False, cancel_futures=True)
                for process in processes:
                    if process.is_alive():
                        process.terminate()
                for process in processes:
                    process.join(timeout=10)


# --- Ray -------------------------------------------------------------------------------------

_REMOTE_CALL: Any = None


def _remote_call() -> Any:
    """``_call`` as a Ray remote function, made once per process (not once per task)."""
    global _REMOTE_CALL
    if _REMOTE_CALL is None:
        import ray

        _REMOTE_CALL = ray.remote(_call)
    return _REMOTE_CALL


class RayExecutor(Executor):
    """Cases as Ray tasks.

    Parameters
    ----------
    address : str, optional
        None: start a local Ray instance with ``jobs`` CPUs (default: the machine's cores);
        ``"auto"`` or ``"ray://HOST:PORT"``: join that cluster (then ``jobs`` caps how many
        cases run at once; by default the cluster's CPUs decide). Already connected (a
        ``ray.init()`` by the caller): use that instance.
    jobs : int, optional
    """

    name = "ray"

    def __init__(self, address: str | None = None, jobs: int | None = None) -> None:
        import ray

        self.address = address
        self.jobs = jobs
        self.started = False
        self.startup_s = 0.0
        if not ray.is_initialized():
            start = time.perf_counter()
            try:
                ray.init(
                    address=address,
                    num_cpus=(jobs or os.cpu_count() or 1) if address is None else None,
                    include_dashboard=False,
                    logging_level="WARNING",
                    log_to_driver=True,
                )
            except ConnectionError as error:
                raise LocalizerError(f"cannot join the Ray cluster at {address}: {error}") from None
            self.started = True
            self.startup_s = time.perf_counter() - start

    def cluster_cpus(self) -> int:
        import ray

        return max(1, int(ray.cluster_resources().get("CPU", 1)))

    def slots(self, cpus: int = 1) -> int:
        slots = max(1, self.cluster_cpus() // max(1, cpus))
        return min(slots, self.jobs) if self.jobs and self.address is not None else slots

    def describe(self) -> str:
        import ray

        nodes = sum(1 for n in ray.nodes() if n.get("Alive"))
        where = "a local Ray instance" if self.address is None else f"the Ray cluster at {self.address}"
        return f"{where}: {nodes} node(s), {self.cluster_cpus()} CPU(s)"

    def run(self, tasks: Sequence[Task], shared: Mapping[str, Any] | None = None) -> Iterator[Outcome]:
        import ray

        if not tasks:
            return
        widest = max(t.cpus for t in tasks)
        if self.address is None and widest > self.cluster_cpus():  # would wait forever for a bigger node
            raise LocalizerError(f"a case asks for {widest} CPUs; this Ray instance has {self.cluster_cpus()} (--jobs)")
        refs = {name: ray.put(value) for name, value in (shared or {}).items()}  # once, not per case
        remote = _remote_call()
        limit = self.jobs if self.jobs and self.address is not None else len(tasks)
        queue = list(enumerate(tasks))[::-1]
        pending: dict[Any, int] = {}
        try:
            while queue or pending:
                while queue and len(pending) < limit:
                    index, task = queue.pop()
                    args = _resolve(task.args, refs)  # top-level ObjectRefs: Ray hands the task the objects
                    pending[remote.options(num_cpus=task.cpus).remote(task.function, *args)] = index
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    index = pending.pop(ref)
                    try:
                        value, error, wall, worker = ray.get(ref)
                    except ray.exceptions.RayError as lost:  # worker or node lost, out of memory, ...
                        value, error, wall, worker = None, f"task lost: {type(lost).__name__}: {lost}", 0.0, ""
                    yield Outcome(index, value, error, wall, worker)
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)

    def close(self) -> None:
        if self.started:
            import ray

            ray.shutdown()
            self.started = False


def ray_available() -> bool:
    """Whether Ray can be imported (the ``[cluster]`` extra is installed)."""
    try:
        import ray  # noqa: F401
    except ImportError:
        return False
    return True


def make_executor(address: str | None = None, jobs: int | None = None, local: bool = False,
                  say: Callable[[str], None] | None = None) -> Executor:
    """Ray when it is installed (and ``local`` is False), else local processes.

    Parameters
    ----------
    address : str, optional
        A Ray cluster to join (see :class:`RayExecutor`); refused with ``local`` or without Ray.
    jobs : int, optional
        CPUs of a local Ray instance, processes of the local pool, or a cap on concurrent cases
        on a cluster.
    local : bool
        Use local processes even when Ray is installed.
    say : callable, optional
        Told once when Ray is missing and local processes stand in.

    Raises
    ------
    LocalizerError
        For an address without Ray (or with ``local``), a cluster that cannot be joined.
    """
    if jobs is not None and jobs < 1:
        raise LocalizerError(f"--jobs must be >= 1, got {jobs}")
    if local:
        if address is not None:
            raise LocalizerError("--address needs Ray, not local processes")
        return LocalExecutor(jobs)
    if not ray_available():
        if address is not None:
            raise LocalizerError("--address needs Ray: pip install 'rangelib-localizer[cluster]'")
        executor = LocalExecutor(jobs)
        if say is not None:
            say(f"Ray is not installed (pip install 'rangelib-localizer[cluster]'): running in {executor.describe()}")
        return executor
    return RayExecutor(address, jobs)


def run_in_order(executor: Executor, tasks: Sequence[Task], shared: Mapping[str, Any] | None = None,
                 on_outcome: Callable[[Outcome, list[Outcome]], None] | None = None) -> list[Outcome]:
    """Every task's :class:`Outcome`, in task order; after each one, ``on_outcome`` sees it and
    those finished so far (in task order)."""
    done: dict[int, Outcome] = {}
    for outcome in executor.run(tasks, shared):
        done[outcome.index] = outcome
        if on_outcome is not None:
            on_outcome(outcome, [done[i] for i in sorted(done)])
    return [done[i] for i in range(len(tasks))]


def add_executor_arguments(parser: argparse.ArgumentParser, jobs_help: str) -> None:
    """``--address``, ``--jobs`` and ``--local``: where the cases of a command run."""
    parser.add_argument("--address", help="join this Ray cluster (auto, ray://HOST:PORT); default: a local Ray instance")
    parser.add_argument("--jobs", type=int, help=jobs_help)
    parser.add_argument("--local", action="store_true", help="run in local processes even when Ray is installed")


def executor_from_args(args: argparse.Namespace, prog: str) -> Executor:
    """The executor :func:`add_executor_arguments`'s flags ask for (the Ray fallback said on stderr)."""
    return make_executor(args.address, args.jobs, args.local, say=lambda text: print(f"{prog}: {text}", file=sys.stderr))
