"""The executor's Ray side on the session's local instance: where it says it runs, how many cases
at once, a worker lost mid-case; and Ray's absence detected."""

from __future__ import annotations

import os
import sys

import pytest

from localizer.errors import LocalizerError
from localizer.experiments.executor import RayExecutor, Task, make_executor, ray_available, run_in_order


def _die() -> None:
    os._exit(3)  # the worker process goes away mid-case, as a crash or an OOM kill would


def test_the_ray_executor_describes_its_instance_and_counts_its_slots(ray_local) -> None:
    local = RayExecutor()  # Ray is already running: this executor joins it, starts nothing
    assert not local.started and local.startup_s == 0.0
    cpus = int(ray_local.cluster_resources()["CPU"])
    assert local.describe() == f"a local Ray instance: 1 node(s), {cpus} CPU(s)"
    assert local.slots(1) == cpus and local.slots(2) == max(1, cpus // 2)
    # On a cluster, --jobs caps how many cases run at once.
    capped = RayExecutor(address="auto", jobs=1)
    assert capped.slots(1) == 1 and capped.describe().startswith("the Ray cluster at auto:")
    local.close()
    assert ray_local.is_initialized()  # close() stops only an instance this executor started


def test_a_worker_lost_mid_case_is_a_failed_outcome_and_the_others_finish(ray_local) -> None:
    outcomes = run_in_order(RayExecutor(), [Task(_die, ()), Task(pow, (2, 10))])
    assert not outcomes[0].ok and outcomes[0].error.startswith("task lost:")
    assert outcomes[1].ok and outcomes[1].value == 1024


def test_ray_missing_is_detected_and_local_refuses_an_address(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    assert not ray_available()
    with pytest.raises(LocalizerError, match="--address needs Ray, not local processes"):
        make_executor(address="auto", local=True)
    with pytest.raises(LocalizerError, match="--jobs must be >= 1"):
        make_executor(jobs=0)
    assert make_executor(jobs=1).name == "local"  # the stand-in, told to no one
