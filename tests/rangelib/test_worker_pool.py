"""The worker threads the batched calls share: concurrent callers, forked children, thread counts."""

import multiprocessing
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import rangelib

from shared_data import random_poses


@pytest.fixture(scope="module")
def caster(synthetic_grid):
    return rangelib.CDDT(synthetic_grid, 20.0, 108)


@pytest.fixture(scope="module")
def poses(synthetic_grid):
    return random_poses(synthetic_grid, 20000, np.random.default_rng(5))


def test_concurrent_callers_each_get_their_own_answers(caster, poses):
    """Python threads call at once (the GIL is released): one uses the pool, the others threads
    of their own, and every answer is the single-threaded one."""
    want = caster.calc_range_many(poses, threads=1)
    jobs = [(poses[i % 4::4], 2 + i % 3) for i in range(12)]
    with ThreadPoolExecutor(4) as pool:
        got = list(pool.map(lambda job: caster.calc_range_many(job[0], threads=job[1]), jobs))
    for i, g in enumerate(got):
        np.testing.assert_array_equal(g, want[i % 4::4])


def _child_ranges(queue, grid, poses):
    caster = rangelib.CDDT(grid, 20.0, 108)
    queue.put(caster.calc_range_many(poses, threads=2))


def test_a_forked_child_starts_workers_of_its_own(caster, poses, synthetic_grid):
    """A child forked after the parent's pool started has none of its threads."""
    caster.calc_range_many(poses, threads=2)  # the parent's pool is running
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    child = ctx.Process(target=_child_ranges, args=(queue, synthetic_grid, poses[:5000]))
    child.start()
    got = queue.get(timeout=60)
    child.join(timeout=60)
    assert child.exitcode == 0
    np.testing.assert_array_equal(got, caster.calc_range_many(poses[:5000], threads=1))


@pytest.mark.parametrize("threads", [2, 3, 8])
def test_more_threads_than_cores_still_answer_the_same(caster, poses, threads):
    np.testing.assert_array_equal(caster.calc_range_many(poses, threads=threads), caster.calc_range_many(poses, threads=1))
