"""CDDT.prune from one Python thread while others query the same object: every query from a
cell that stays free gets the unpruned answer, bit for bit, and nothing crashes (the pruned
arrays used to be written in place and the old ones freed under the readers' feet)."""

from __future__ import annotations

import threading

import numpy as np

import rangelib


def test_prune_while_other_threads_query():
    rng = np.random.default_rng(3)
    occupied = rng.random((90, 110)) < 0.08
    grid = rangelib.OccupancyGrid(occupied, 0.1, (-1.0, 2.0, 0.4))
    free = ~occupied
    free[:, 55:] = False  # prune keeps what queries from here need
    narrower = free.copy()
    narrower[:, 30:] = False
    rows, cols = np.nonzero(narrower)  # where the queries start
    pick = rng.integers(0, rows.size, 400)
    uv = np.c_[cols[pick] + rng.random(400), rows[pick] + rng.random(400)]
    poses = np.c_[grid.cell_to_world(uv), rng.uniform(-np.pi, np.pi, 400)]
    angles = np.linspace(-np.pi / 2, np.pi / 2, 31)
    table = rangelib.SensorTable(rng.random((60, 60)) + 0.1)
    reference = rangelib.CDDT(grid, 4.0, theta_bins=180)
    expected = {
        "many": reference.calc_range_many(poses),
        "fan": reference.calc_range_repeat_angles(poses, angles),
        "weights": reference.eval_sensor_model(poses, angles, np.full(31, 2.0), table, log=True),
    }
    failures: list[str] = []

    for trial in range(12):
        caster = rangelib.CDDT(grid, 4.0, theta_bins=180)
        go = threading.Barrier(4)
        done = threading.Event()

        def query(kind: str) -> None:
            go.wait()
            rounds = 0
            while not done.is_set() or rounds < 3:
                rounds += 1
                if kind == "many":
                    got = caster.calc_range_many(poses, threads=2)
                elif kind == "fan":
                    got = caster.calc_range_repeat_angles(poses, angles, threads=2)
                else:
                    got = caster.eval_sensor_model(poses, angles, np.full(31, 2.0), table, log=True)
                    assert caster.intervals > 0 and caster.memory_bytes > 0
                if not np.array_equal(got, expected[kind]):
                    failures.append(f"trial {trial}: {kind} differs after {rounds} rounds")
                    return

        threads = [threading.Thread(target=query, args=(kind,)) for kind in expected]
        for t in threads:
            t.start()
        go.wait()
        caster.prune(free)
        caster.prune(narrower)  # a second change, from the pruned arrays
        done.set()
        for t in threads:
            t.join()
        assert caster.pruned and caster.intervals < reference.intervals
    assert not failures, failures[:5]
