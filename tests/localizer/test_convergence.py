"""Convergence as a user reads it: the first scan after which the test held for a sustained
stretch, later losses listed as intervals, on constructed sequences and on a short run."""

from __future__ import annotations

import numpy as np
import pytest
from drives import write_drive

from localizer.convergence import Convergence, settle
from localizer.core.config import FilterConfig
from localizer.io.cmu_log import read_cmu_log
from localizer.replay import replay


def _holds(text: str) -> np.ndarray:
    return np.array([c == "1" for c in text])


def test_settles_at_the_first_sustained_stretch_and_lists_the_losses() -> None:
    # Blips at 2 and 5 are too short; settled at 10 (5 scans in a row); lost 15-17 and 20 onwards.
    holds = _holds("0010010000" + "11111" + "000" + "11" + "0000")
    result = settle(holds, settle_scans=5)
    assert result.settled_scan == 10
    assert result.losses == [(15, 18), (20, None)]
    assert result.stable_scan is None
    assert result.first_scan == 2


def test_the_old_reading_would_report_the_last_recovery() -> None:
    # Settled early, one short loss late: converged at the early scan (not at the recovery).
    holds = _holds("0" * 56 + "1" * 600 + "0" * 3 + "1" * 54)
    result = settle(holds, settle_scans=20)
    assert result.settled_scan == 56
    assert result.losses == [(656, 659)]
    assert result.stable_scan == 659


@pytest.mark.parametrize(
    "text, settled",
    [("", None), ("0000", None), ("1111", 0), ("0011", 2), ("0110", None), ("01", 1)],
)
def test_short_stretches_count_only_when_they_last_to_the_end(text: str, settled: int | None) -> None:
    assert settle(_holds(text), settle_scans=5).settled_scan == settled


def test_settle_scans_must_be_positive() -> None:
    from localizer.errors import LocalizerError

    with pytest.raises(LocalizerError, match="settle_scans"):
        Convergence(settle_scans=0)


def test_a_short_run_reports_its_settled_scan_and_no_loss(tmp_path) -> None:
    map, _ = write_drive(tmp_path / "drive.log")
    config = FilterConfig().updated({"particles": 2000, "ray_casting.threads": 1})
    with read_cmu_log(tmp_path / "drive.log") as records:
        result = replay(map, records, config, initial_pose=np.array([1.5, 3.0, 0.1]),
                        convergence=Convergence(settle_scans=5))
    assert result.converged_scan is not None and result.converged_scan < 10
    summary = result.summary()
    assert summary["converged_scan"] == result.converged_scan
    assert summary["convergence_losses"] == [] and summary["converged_at_end"] is True
    assert summary["status"] == "complete"
