"""The experiment scripts on tiny synthetic inputs: their figures follow the runs, their verdicts
follow the figures.

The shared-data folder the scripts read (``--data``) is a temporary one holding the synthetic
room of :mod:`drives` under the name of the basement map, so that each script's whole path runs
in seconds; the bounds are the tests' own (issue 5's and issue 6's rules, or the synthetic
drive's truth).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from drives import room_map, write_drive

from localizer.eval.scan_fit import FitReport
from localizer.experiments import beam_skip, kidnap, log_benchmark, mapping_bench, sim_table
from localizer.experiments.log_benchmark import LogRun, run_log
from localizer.io.map_writer import save_map
from localizer.io.trajectory import write_tum
from localizer.run_config import RunConfig

# Issue 5's success rule for a log run: 70% of the beams within the tolerance in 95% of the scans
# after convergence, and the best nearby pose within 5 cm and 1 degree (median).
RULE_AGREEMENT, RULE_SHARE, RULE_OFFSET_M, RULE_OFFSET_DEG = 0.7, 0.95, 0.05, 1.0


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A shared-data folder with the synthetic room as the experiments' "basement" map."""
    root = tmp_path_factory.mktemp("data")
    save_map(room_map(), root / sim_table.MAPS["basement"])
    return root


@pytest.fixture(scope="module")
def drive(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, np.ndarray]:
    """The room's map file, an 80-scan log driven in it and the true poses."""
    root = tmp_path_factory.mktemp("drive")
    map, truth = write_drive(root / "drive.log", scans=80)
    return save_map(map, root / "room.yaml"), root / "drive.log", truth


def fit_report(agreement: list[float], offsets: list[tuple[float, float, float]]) -> FitReport:
    agreement_array = np.asarray(agreement, dtype=float)
    scans = np.arange(len(agreement_array))
    return FitReport(scans, agreement_array, scans[: len(offsets)], np.asarray(offsets, dtype=float).reshape(-1, 3), 0.2,
                     0.0, agreement_array, np.asarray(offsets, dtype=float).reshape(-1, 3))


def log_run(fit: FitReport | None) -> LogRun:
    return LogRun("drive.log", 0, 100, 3 if fit is not None else None, 1.0, (1.0, 2.0, 0.5), fit)


def test_a_log_run_succeeds_only_when_every_rule_holds() -> None:
    still = [(0.0, 0.0, 0.0)] * 3
    # 19 of 20 scans (95%) with 70% of their beams: exactly the rule.
    good = fit_report([0.7] * 19 + [0.2], still)
    assert log_run(good).scan_share == pytest.approx(RULE_SHARE) and log_run(good).succeeded
    assert not log_run(fit_report([0.7] * 18 + [0.2] * 2, still)).succeeded  # 90% of the scans
    assert not log_run(fit_report([0.69] * 20, still)).succeeded  # every scan just under 70%
    near = [(RULE_OFFSET_M * 1.2, 0.0, 0.0)] * 3  # a better pose 6 cm away
    assert not log_run(fit_report([1.0] * 20, near)).succeeded
    turned = [(0.0, 0.0, np.deg2rad(RULE_OFFSET_DEG * 1.5))] * 3
    assert not log_run(fit_report([1.0] * 20, turned)).succeeded
    lost = log_run(None)  # never converged: no fit
    assert lost.scan_share == 0.0 and not lost.succeeded
    assert lost.row().endswith("| no |") and "| no | - |" in lost.row()
    assert log_run(good).row().endswith("| yes |") and "| 0.950 |" in log_run(good).row()


def small_global_config() -> RunConfig:
    """Global localization of the room drive in a second: fewer particles, an update on every scan,
    a narrow hit model (the scans are exact)."""
    return RunConfig().with_filter(particles=2000, initial_particles_factor=20.0, **{
        "update.min_d": 0.0, "update.min_a": 0.0, "ray_casting.threads": 1, "beam.sigma_hit": 1.0, "beam.squash": 1.0,
    })  # fmt: skip


def test_run_log_localizes_the_drive_and_measures_its_fit(drive) -> None:
    map_path, log, truth = drive
    from localizer.io.maps import load_map

    run = run_log(load_map(map_path), log, seed=4, config=small_global_config(), search_every=10)
    assert (run.log, run.seed, run.scans) == ("drive.log", 4, len(truth))
    assert run.converged_scan is not None and run.fit is not None
    # The drive's scans are exact: the final estimate is where the robot ended, within 15 cm (three
    # cells) and 3 degrees.
    x, y, theta = run.final_pose
    assert np.hypot(x - truth[-1, 0], y - truth[-1, 1]) < 0.15 and abs(theta - truth[-1, 2]) < np.deg2rad(3)
    # The fit covers the scans from convergence on, and the share is of those scans.
    assert run.fit.scans[0] == run.converged_scan and run.fit.scans[-1] == len(truth) - 1
    assert run.scan_share == pytest.approx(np.mean(run.fit.agreement >= RULE_AGREEMENT))
    # Exact scans from a pose within a few cm: most scans fit (the estimate's few cm and the
    # Bresenham scans read by ray marching cost some beams near corners).
    assert run.scan_share > 0.5


def test_the_log_benchmark_script_prints_a_row_per_seed_and_its_verdict(drive, capsys, monkeypatch) -> None:
    map_path, log, _ = drive
    monkeypatch.setattr(log_benchmark, "RunConfig", small_global_config)
    code = log_benchmark.main(["--map", str(map_path), "--log", str(log), "--seeds", "2", "--search-every", "20",
                               "--threads", "1"])
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.startswith("| drive.log |")]
    assert [row.split("|")[2].strip() for row in rows] == ["0", "1"]
    verdicts = [row.rstrip(" |").rsplit("|", 1)[-1].strip() for row in rows]
    summary = f"drive.log: {verdicts.count('yes')}/2 succeeded"
    assert summary in out and "2/2 converged" in out
    assert code == (0 if verdicts == ["yes", "yes"] else 1)


def test_the_mapping_benchmark_integrates_every_posed_scan(drive, capsys, tmp_path) -> None:
    _, log, truth = drive
    times = 0.1 * np.arange(len(truth)) + 0.05  # the drive's scan stamps
    write_tum(tmp_path / "truth.tum", times, truth)
    assert mapping_bench.main(["--log", str(log), "--trajectory", str(tmp_path / "truth.tum"), "--repeats", "1",
                               "--resolution", "0.1"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith(f"{len(truth)} scans of 180 beams") and "cells of 0.1 m" in out[0]
    assert [line.split(",")[0] for line in out[1:]] == ["batch", "batch", "scan by scan"]
    assert all(float(line.split()[-3]) > 0 for line in out[1:])  # M beams/s of a run that integrated beams


def test_the_simulation_table_script_judges_each_row_by_its_figures(data, tmp_path, capsys) -> None:
    code = sim_table.main(["--data", str(data), "--maps", "basement", "--noise", "none", "--seeds", "0", "--modes",
                           "tracking", "--duration", "4", "--local", "--jobs", "1", "--json", str(tmp_path / "rows.json"),
                           "--set", "particles=1000"])
    rows = json.loads((tmp_path / "rows.json").read_text())
    assert len(rows) == 1 and (rows[0]["map"], rows[0]["noise"], rows[0]["mode"], rows[0]["particles"]) == (
        "basement", "none", "tracking", 1000)
    row = rows[0]
    # Issue 6's target for noise "none": under 5 cm and 1 degree after convergence.
    meets = row["converged"] and row["position_rmse_m"] < 0.05 and row["heading_rmse_deg"] < 1.0
    assert row["passes"] == meets and code == (0 if meets else 1)
    assert row["position_rmse_m"] < 0.25  # tracking from a start near the truth, exact map: it held
    table = capsys.readouterr().out
    assert "| basement | none | 0 | tracking | 1000 |" in table and table.rstrip().endswith("yes |" if meets else "NO |")


def test_the_kidnap_script_reports_the_recovery(data, tmp_path, capsys) -> None:
    code = kidnap.main(["--data", str(data), "--maps", "basement", "--seeds", "0", "--kidnap-at", "2", "--duration", "4",
                        "--local", "--jobs", "1", "--json", str(tmp_path / "rows.json")])
    rows = json.loads((tmp_path / "rows.json").read_text())
    assert len(rows) == 1 and rows[0]["recovery"] and rows[0]["kidnap_at"] == 2.0
    row = rows[0]
    assert row["error_before_m"] < 0.25  # tracked up to the kidnap (issue 6's convergence: 0.25 m)
    assert code == (0 if row["recovered"] else 1)
    assert (row["recovery_s"] is None) == (not row["recovered"])
    assert "| basement | some | 0 | on |" in capsys.readouterr().out


def test_the_beam_skip_comparison_prints_a_row_per_model(data, capsys) -> None:
    assert beam_skip.main(["--data", str(data), "--map", "basement", "--obstacles", "2", "--seeds", "0", "--duration",
                           "3"]) == 0
    rows = [line.split("|")[1:-1] for line in capsys.readouterr().out.splitlines()[2:]]
    assert [cells[1].strip() for cells in rows] == list(beam_skip.MODELS)
    for cells in rows:
        assert cells[0].strip() == "2"
        assert float(cells[3]) < 25.0  # cm: tracking from near the truth held for 3 s


def test_the_calibration_benchmark_recovers_a_short_drives_noise(tmp_path, capsys, monkeypatch) -> None:
    """A short floor drive, calibrated three ways: each row's figures are the fit against the
    simulator's truth, and at the true poses the fit meets issue 14's bounds (sigma within 10%,
    the weights within 0.03)."""
    from localizer.experiments import calibration_bench

    floor = {**calibration_bench.SETTINGS["floor"], "duration": 12}
    monkeypatch.setattr(calibration_bench, "SETTINGS", {"floor": floor})
    calibration_bench.main_bench(["--out", str(tmp_path)])
    rows = [line.split("|")[1:-1] for line in capsys.readouterr().out.splitlines()[2:]]
    assert [row[1].strip() for row in rows] == list(calibration_bench.RUNS)
    for row in rows:
        fitted, true = zip(*((float(a), float(b.strip("()"))) for a, b in (cell.split() for cell in row[4:9])))
        # From the printed (4-decimal) values: within their rounding and the percentage's.
        assert float(row[9].strip().rstrip("%")) == pytest.approx(100 * (fitted[0] / true[0] - 1), abs=0.05 + 5e-3 / true[0])
        assert float(row[10]) == pytest.approx(max(abs(f - t) for f, t in zip(fitted[1:], true[1:])), abs=2e-4)
    at_truth = rows[0]
    assert abs(float(at_truth[9].strip().rstrip("%"))) < 10 and float(at_truth[10]) < 0.03
