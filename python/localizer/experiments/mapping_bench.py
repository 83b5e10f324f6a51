"""The speed of mapping with known poses: beams integrated per second, scan by scan and in one batch.

Run as a script on a log and its trajectory (a run's ``trajectory.tum``)::

    python -m localizer.experiments.mapping_bench --log ../shared/data/cmu-wean/robotdata1.log.gz \\
        --trajectory out1/trajectory.tum --resolution 0.05

Scan by scan is what an online mapper does (one call per scan, one thread: a call's threads split
its scans); a batch is what ``localizer map`` does (every scan in one call, split over threads).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from localizer.core.se2 import laser_poses
from localizer.io.cmu_log import read_cmu_log
from localizer.io.trajectory import read_tum
from localizer.mapping import MapBuilder, MappingConfig, match_scans, scan_extent


def best_of(repeats: int, run) -> tuple[float, float]:
    """The shortest wall and process CPU times of ``repeats`` calls of ``run()``, seconds (on a
    shared machine, the CPU time of one thread is its wall time had it had a core of its own)."""
    wall, cpu = [], []
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        run()
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return min(wall), min(cpu)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Beams per second of LogOddsGrid.integrate on a log.")
    parser.add_argument("--log", required=True, type=Path)
    parser.add_argument("--trajectory", required=True, type=Path)
    parser.add_argument("--resolution", type=float, default=0.05)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    times, poses = read_tum(args.trajectory)
    with read_cmu_log(args.log) as records:
        posed = match_scans(records, times, poses)
    config = MappingConfig(resolution=args.resolution)
    extent = scan_extent(posed, config.margin)
    first = posed.scans[0]
    lasers = np.ascontiguousarray(laser_poses(posed.poses, first.laser_pose))
    ranges = np.array([s.ranges for s in posed.scans], dtype=float)
    angles = np.asarray(first.angles, dtype=float)
    beams = ranges.size
    print(f"{len(posed)} scans of {ranges.shape[1]} beams, map {MapBuilder(extent, config).logodds.shape} cells of "
          f"{args.resolution} m")
    for threads in (1, 2):
        def batch() -> None:
            MapBuilder(extent, config).grid.integrate(lasers, angles, ranges, first.range_max, threads=threads)

        seconds, cpu = best_of(args.repeats, batch)
        print(f"batch, {threads} thread(s): {seconds:.3f} s wall ({cpu:.3f} s CPU), {beams / seconds / 1e6:.2f} M beams/s")
    grid = MapBuilder(extent, config).grid

    def scan_by_scan() -> None:
        for i in range(len(ranges)):
            grid.integrate(lasers[i : i + 1], angles, ranges[i : i + 1], first.range_max, threads=1)

    seconds, cpu = best_of(args.repeats, scan_by_scan)
    print(f"scan by scan, 1 thread: {1e6 * seconds / len(ranges):.0f} us a scan wall ({1e6 * cpu / len(ranges):.0f} us CPU), "
          f"{beams / seconds / 1e6:.2f} M beams/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
