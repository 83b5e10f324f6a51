"""The executor of sweeps and experiments: shared inputs, failures as outcomes, Ray and local
processes behind one interface; the simulation table through it; Ctrl-C on `localizer sweep`."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from localizer.errors import LocalizerError
from localizer.experiments import sim_table
from localizer.experiments.executor import LocalExecutor, RayExecutor, Shared, Task, make_executor, run_in_order
from localizer.experiments.sweep import run_sweep
from localizer.experiments.sweep_spec import load_spec, parse_spec
from localizer.io.maps import load_map
from localizer.version import code_version

from shared_data import DATA

SPECS = Path(sim_table.__file__).parent / "specs"


def total_of(array: np.ndarray, offset: int) -> int:
    return int(array.sum()) + offset


def holder(array: np.ndarray) -> tuple[int, int]:
    """(pid, id of the shared object) of the worker that ran it."""
    return os.getpid(), id(array)


def fails(value: int) -> int:
    if value == 2:
        raise ValueError(f"case {value} cannot be run")
    return value


@pytest.fixture(params=["local", "ray"])
def executor(request, ray_local):
    if request.param == "ray":
        from ray import cloudpickle

        # Ray's workers import a task's function by module name; this test module is not on their
        # path, so its functions travel by value (the package's own travel by name).
        cloudpickle.register_pickle_by_value(sys.modules[__name__])
    engine = LocalExecutor(2) if request.param == "local" else RayExecutor()
    with engine:
        yield engine


def test_shared_inputs_reach_the_tasks_and_results_come_back_in_order(executor):
    shared = {"ones": np.ones(100_000)}  # over Ray's 100 kB inline limit: an object-store object
    outcomes = run_in_order(executor, [Task(total_of, (Shared("ones"), i)) for i in range(6)], shared)
    assert [o.value for o in outcomes] == [100_000 + i for i in range(6)]
    assert all(o.ok and o.worker and o.wall_s >= 0 for o in outcomes)


def test_a_task_that_raises_is_an_outcome_with_its_traceback(executor):
    outcomes = run_in_order(executor, [Task(fails, (i,)) for i in range(4)])
    assert [o.ok for o in outcomes] == [True, True, False, True]
    assert "ValueError: case 2 cannot be run" in outcomes[2].error and "Traceback" in outcomes[2].error
    assert [o.value for o in outcomes if o.ok] == [0, 1, 3]


def test_a_case_wider_than_the_local_ray_instance_is_refused(ray_local):
    with RayExecutor() as engine, pytest.raises(LocalizerError, match="asks for 3 CPUs"):
        list(engine.run([Task(fails, (0,), cpus=3)]))


def test_local_processes_receive_the_shared_inputs_once_each():
    with LocalExecutor(2) as executor:
        outcomes = run_in_order(executor, [Task(holder, (Shared("a"),)) for _ in range(8)], {"a": np.zeros(10)})
    seen: dict[int, set[int]] = {}
    for o in outcomes:
        seen.setdefault(o.value[0], set()).add(o.value[1])
    assert os.getpid() not in seen and all(len(ids) == 1 for ids in seen.values())


def test_executor_choices():
    assert make_executor(local=True, jobs=3).describe() == "3 local process(es)"
    with pytest.raises(LocalizerError, match="address"):
        make_executor(address="auto", local=True)
    with pytest.raises(LocalizerError, match="jobs"):
        make_executor(jobs=0)
    with pytest.raises(LocalizerError, match="no shared input"):
        list(LocalExecutor(1).run([Task(total_of, (Shared("missing"), 0))]))


def test_without_ray_the_local_processes_stand_in_and_say_so_once(monkeypatch):
    from localizer.experiments import executor as module

    monkeypatch.setattr(module, "ray_available", lambda: False)
    said: list[str] = []
    engine = make_executor(jobs=2, say=said.append)
    assert isinstance(engine, LocalExecutor) and len(said) == 1 and "Ray is not installed" in said[0]
    with pytest.raises(LocalizerError, match="needs Ray"):
        make_executor(address="ray://head:10001")


def test_the_code_version_is_the_package_version_and_the_commit():
    version = code_version()
    assert version.split("+")[0] == "0.1.0"


def test_the_simulation_table_spec_gives_the_tables_rows(ray_local, tmp_path):
    """A short drive of the table through `sim_table.run_case` and through the sweep of its spec."""
    values = yaml.safe_load((SPECS / "sim_table.yaml").read_text())
    wean = str(DATA / "cmu-wean" / "wean.dat.gz")
    values.update(map=wean, simulate={"duration": 3, "noise": "some"}, seeds=[1])
    spec = parse_spec(values)
    assert len(load_spec(SPECS / "sim_table.yaml").inputs) == 6  # 2 maps x 3 noise levels (x 3 seeds x 2 modes)
    with RayExecutor() as executor:
        report = run_sweep(spec, tmp_path / "sweep", executor)
    with open(tmp_path / "sweep" / "results.csv") as f:
        rows = {row["mode"]: row for row in csv.DictReader(f)}
    assert report.ran == 2 and set(rows) == {"tracking", "global"}
    for mode, row in rows.items():
        table = sim_table.run_case(load_map(wean), "wean", "some", 1, mode, duration=3, workdir=tmp_path / mode,
                                   filter_overrides={"ray_casting.threads": 1})
        assert row["status"] == "ok" and int(row["config.particles"]) == table.particles
        assert row["converged"] == str(table.converged)
        for column, value in [("position_rmse_m", table.position_rmse_m), ("heading_rmse_deg", table.heading_rmse_deg),
                              ("convergence_s", table.convergence_s)]:
            assert (row[column] == "") if value is None else float(row[column]) == pytest.approx(value, rel=1e-12)


def test_ctrl_c_keeps_every_finished_row(tmp_path):
    spec = {
        "map": str(DATA / "mit-stata" / "building_31.yaml"),
        "simulate": {"duration": 4, "noise": "some"},
        "seeds": list(range(12)),
        "config": {"particles": 300, "initial_particles_factor": 2, "scan.beams": 30},
        "initial": "tracking",
    }
    (tmp_path / "spec.yaml").write_text(yaml.safe_dump(spec))
    out = tmp_path / "out"
    process = subprocess.Popen([sys.executable, "-m", "localizer", "sweep", str(tmp_path / "spec.yaml"), "--out", str(out),
                                "--local", "--jobs", "1"], stderr=subprocess.PIPE, text=True,
                               # Ctrl-C's signal raises KeyboardInterrupt even under a shell that ignores it.
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    cases = out / "cases"
    while process.poll() is None and not (cases.is_dir() and len(list(cases.glob("*.json"))) >= 2):
        time.sleep(0.1)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    finished = len(list(cases.glob("*.json")))
    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    assert process.returncode == 130 and "interrupted" in err  # stopped before the last case ...
    assert 2 <= finished < 12 and len(rows) == finished and all(r["status"] == "ok" for r in rows)  # ... rows kept
    assert (out / "summary.png").is_file()
