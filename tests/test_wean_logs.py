"""The default configuration on the real Wean Hall logs: global localization converges and, from
then on, the scans fit the map (issue 5's rule), for 3 seeds on each log."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from localizer.log_benchmark import MAX_OFFSET_DEG, MAX_OFFSET_M, MIN_AGREEMENT, MIN_SCAN_SHARE, run_log
from localizer.maps import load_map

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cmu-wean"


@pytest.fixture(scope="module")
def wean():
    return load_map(DATA / "wean.dat.gz")


@pytest.mark.slow
@pytest.mark.parametrize("log", ["robotdata1.log.gz", "robotdata2.log.gz"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_default_filter_localizes_and_fits(wean, log: str, seed: int) -> None:
    run = run_log(wean, DATA / log, seed, search_every=20)
    assert run.converged_scan is not None, "did not converge"
    assert run.converged_scan < run.scans // 2
    assert run.fit.share_of_scans(MIN_AGREEMENT) >= MIN_SCAN_SHARE
    assert run.fit.median_offset_xy < MAX_OFFSET_M
    assert np.degrees(run.fit.median_offset_theta) < MAX_OFFSET_DEG
