"""Run an experiment's cases in worker processes (the ray casting of each then uses one thread)."""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any, TypeVar

from localizer.core.grid_map import Map
from localizer.io.maps import load_map

T = TypeVar("T")


@functools.cache
def cached_map(path: Path) -> Map:
    """The map at ``path``, loaded once per process."""
    return load_map(path)


def run_cases(
    function: Callable[..., T], cases: Sequence[tuple[Any, ...]], jobs: int, on_progress: Callable[[list[T]], None] | None = None
) -> list[T]:
    """``function(*case)`` for every case in up to ``jobs`` processes; the results in case order.

    ``on_progress`` sees the results finished so far (in case order) after each one.
    """
    done: dict[int, T] = {}
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as pool:
        futures = {pool.submit(function, *case): index for index, case in enumerate(cases)}
        for future in as_completed(futures):
            done[futures[future]] = future.result()
            if on_progress is not None:
                on_progress([done[i] for i in sorted(done)])
    return [done[i] for i in range(len(cases))]
