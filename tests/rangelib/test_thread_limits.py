"""When the system refuses threads, batched calls go on with the threads they have: in a child
process whose address space is too small for 2000 thread stacks, with the shared pool busy in
another Python thread (so the call starts threads of its own) and with it free (so the pool
itself has to grow)."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import textwrap

import pytest

SCRIPT = textwrap.dedent("""
    import threading
    import numpy as np
    import rangelib

    grid = rangelib.OccupancyGrid(np.random.default_rng(0).random((200, 200)) < 0.1, 0.05)
    caster = rangelib.RayMarching(grid, 5.0)
    poses = np.c_[np.random.default_rng(1).uniform(0, 10, (20000, 2)), np.linspace(-3, 3, 20000)]
    expected = caster.calc_range_many(poses, threads=1)
    stop = threading.Event()
    started = threading.Event()

    def keep_the_pool_busy():
        while not stop.is_set():
            caster.calc_range_many(poses, threads=2)
            started.set()

    busy = threading.Thread(target=keep_the_pool_busy)
    busy.start()
    started.wait()
    for _ in range(3):
        assert np.array_equal(caster.calc_range_many(poses, threads=2000), expected)
        assert np.array_equal(caster.calc_range_repeat_angles(poses[:3000], [0.0], threads=2000)[:, 0],
                              expected[:3000])
    stop.set()
    busy.join()
    # The pool free: it grows towards 2000 workers until the system says no.
    assert np.array_equal(caster.calc_range_many(poses, threads=2000), expected)
    print("ok")
""")


def limit_address_space() -> None:
    limit = 3_000_000 * 1024  # ulimit -v 3000000: room for a few hundred 8 MiB stacks, not 2000
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


@pytest.mark.skipif("san" in os.environ.get("LD_PRELOAD", ""),
                    reason="sanitizers reserve terabytes of address space: no RLIMIT_AS under them")
def test_thread_creation_failing_falls_back_to_fewer_threads():
    run = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                         timeout=300, preexec_fn=limit_address_space)
    assert run.returncode == 0 and run.stdout.strip() == "ok", run.stderr[-2000:]


def test_hardware_threads_is_the_machines_logical_cpu_count():
    # std::thread::hardware_concurrency, which counts what os.cpu_count counts; at least 1 when unknown.
    import rangelib

    assert rangelib.hardware_threads() == max(1, os.cpu_count() or 1)
