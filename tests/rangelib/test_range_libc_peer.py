"""``python -m rangelib.bench --range-libc DEST``: the worker protocol and the side-by-side tables.

The plumbing tests run the real worker (``rangelib/range_libc_worker.py``) against a fake
``range_libc`` module that casts with rangelib's Bresenham after undoing range_libc's frame as
its README and source define it (pixels, (row, column) from the top-left, heading from +row
towards +column), and logs what it is asked. The last test runs the real range_libc, which is an
external tool built outside the repository (/work/shared/tools/range_libc/build.sh): it runs
only when ``RANGE_LIBC_DEST`` names such a build and is skipped otherwise; that skip is allowed
for this external tool only.
"""

import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import rangelib
from rangelib import bench
from rangelib.range_libc_peer import RangeLibc, save_map_image, to_range_libc_frame

FAKE = '''
import json, os
import numpy as np
import rangelib
from rangelib.bench import load_image_grid

def log(**entry):
    with open(os.environ["FAKE_RANGE_LIBC_LOG"], "a") as f:
        f.write(json.dumps(entry) + "\\n")

class PyOMap:
    def __init__(self, path, threshold):
        log(op="omap", threshold=threshold)
        self.grid = load_image_grid(path.decode(), 1.0)
    def error(self): return False
    def width(self): return self.grid.shape[1]
    def height(self): return self.grid.shape[0]

class _Method:
    def __init__(self, omap, max_range, theta_disc=None):
        log(op="build", cls=type(self).__name__, max_range=max_range, theta_disc=theta_disc)
        self.omap, self.bl = omap, rangelib.Bresenham(omap.grid, max_range)
    def _world(self, ins):
        h = self.omap.grid.shape[0]
        return np.c_[ins[:, 1], h - ins[:, 0], ins[:, 2] - np.pi / 2]
    def prune(self): log(op="prune")
    def set_sensor_model(self, table): log(op="table", shape=list(table.shape), dtype=str(table.dtype))
    def calc_range_many(self, ins, outs):
        log(op="many", n=len(ins), dtype=str(ins.dtype))
        outs[:] = self.bl.calc_range_many(self._world(ins))
    def calc_range_repeat_angles(self, ins, angles, outs):
        log(op="repeat", n=len(ins), k=len(angles))
        outs[:] = self.bl.calc_range_repeat_angles(self._world(ins), angles).ravel()
    def calc_range_repeat_angles_eval_sensor_model(self, ins, angles, obs, weights):
        log(op="sensor", n=len(ins), k=len(angles), obs_max=float(obs.max()))
        weights[:] = 1.0

class PyBresenhamsLine(_Method): pass
class PyRayMarching(_Method): pass
class PyCDDTCast(_Method): pass
class PyGiantLUTCast(_Method): pass
'''


@pytest.fixture
def fake_dest(tmp_path, monkeypatch):
    dest = tmp_path / "range_libc"
    (dest / "pywrapper").mkdir(parents=True)
    (dest / "pywrapper" / "range_libc.py").write_text(FAKE)
    (dest / "venv" / "bin").mkdir(parents=True)
    python = dest / "venv" / "bin" / "python"
    python.write_text(f'#!/bin/sh\nexec "{sys.executable}" "$@"\n')  # this venv, with rangelib
    python.chmod(0o755)
    monkeypatch.setenv("FAKE_RANGE_LIBC_LOG", str(tmp_path / "log.jsonl"))
    return dest


def square_map(path: Path, n: int = 64) -> Path:
    img = np.full((n, n), 255, np.uint8)
    img[10:50, 30:33] = 0
    img[5, :] = 0
    img[:, n - 3] = 0
    Image.fromarray(img).save(path)
    return path


def table_rows(out: str, head: str) -> list[list[str]]:
    lines = out.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(head))
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("| "):
            break
        rows.append([c.strip() for c in line.split("|")[1:-1]])
    return rows


def test_bench_times_range_libc_on_the_same_queries_and_prints_ratios(tmp_path, capsys, fake_dest):
    path = square_map(tmp_path / "map.png")
    runs = 2
    assert bench.main(["--map", str(path), "--queries", "1500", "--runs", str(runs), "--theta-bins", "36",
                       "--max-range-cells", "50", "--range-libc", str(fake_dest)]) == 0
    out = capsys.readouterr().out
    rates = table_rows(out, "| method | call |")
    assert [(r[0], r[1]) for r in rates] == [(m, c) for m in ("BL", "RM", "CDDT", "PCDDT", "GLT")
                                             for c in ("many", "repeat", "sensor")]
    for method, call, ours, theirs, ratio in rates:
        assert float(ours) > 0 and float(theirs) > 0
        assert float(ratio.rstrip("x")) == pytest.approx(float(ours) / float(theirs), rel=0.02, abs=0.006)
    accuracy = table_rows(out, "| method | library |")
    assert [r[1] for r in accuracy] == ["rangelib", "range_libc"] * 5
    for row in accuracy:
        if row[1] == "range_libc":  # the fake casts exactly after undoing the frame: same ranges
            assert row[3:6] == ["100.0%"] * 3 and float(row[6]) < 1e-2

    log = [json.loads(line) for line in (tmp_path / "log.jsonl").read_text().splitlines()]
    assert [e["threshold"] for e in log if e["op"] == "omap"] == [128.0]
    builds = [e for e in log if e["op"] == "build"]
    assert [b["cls"] for b in builds] == ["PyBresenhamsLine", "PyRayMarching", "PyCDDTCast", "PyCDDTCast",
                                          "PyGiantLUTCast"]
    assert all(b["max_range"] == 50 for b in builds)
    assert [b["theta_disc"] for b in builds[2:]] == [36, 36, 36]
    assert sum(e["op"] == "prune" for e in log) == 1  # PCDDT only
    assert [e["shape"] for e in log if e["op"] == "table"] == [[201, 201]] * 5
    calls = [e for e in log if e["op"] in ("many", "repeat", "sensor")]
    # per method: a warm-up and `runs` timed calls of each, then one calc_range_many for accuracy
    per_method = [("many", 1500)] * (runs + 1) + [("repeat", 1000)] * (runs + 1) + [("sensor", 1000)] * (runs + 1)
    assert [(e["op"], e["n"]) for e in calls] == (per_method + [("many", 1500)]) * 5
    assert all(e["dtype"] == "float32" for e in calls if e["op"] == "many")
    assert all(e["k"] == 100 for e in calls if e["op"] != "many")
    assert max(e["obs_max"] for e in calls if e["op"] == "sensor") <= 50  # observed ranges in pixels


def test_round_robin_alternates_the_timers():
    order = []
    seconds = bench.round_robin([lambda: order.append("a") or 1.0, lambda: order.append("b") or 3.0], 3)
    assert order == ["a", "b"] * 4  # one warm-up round, then three
    assert seconds == [1.0, 3.0]


def test_range_libc_frame_is_rows_from_the_top_and_headings_from_plus_row():
    grid = rangelib.OccupancyGrid(np.zeros((8, 8), bool), 0.5, (1.0, 2.0, 0.0))
    poses = np.array([[1.0 + 0.5 * 3.25, 2.0 + 0.5 * 1.5, 0.0], [2.0, 3.0, np.pi / 2]])
    frame = to_range_libc_frame(grid, poses)
    # cell (3.25, 1.5) from the bottom-left is row 8 - 1.5 from the top; heading +x (east) is
    # +column, a quarter turn from +row (south)
    np.testing.assert_allclose(frame[0], [6.5, 3.25, np.pi / 2], rtol=1e-6)
    np.testing.assert_allclose(frame[1], [6.0, 2.0, np.pi], rtol=1e-6)
    assert frame.dtype == np.float32


def test_range_libc_is_refused_what_it_fails_on(tmp_path):
    grid = rangelib.OccupancyGrid(np.zeros((8, 10), bool), 1.0)
    with pytest.raises(ValueError, match="square"):
        save_map_image(grid, tmp_path / "m.png")
    with pytest.raises(ValueError, match="inside the grid"):
        to_range_libc_frame(grid, np.array([[10.5, 1.0, 0.0]]))
    with pytest.raises(ValueError, match="not a range_libc build"):
        RangeLibc(tmp_path)


def test_worker_errors_reach_the_harness(fake_dest):
    with RangeLibc(fake_dest) as peer:
        with pytest.raises(RuntimeError, match="unknown op"):
            peer.request("launch")
        with pytest.raises(RuntimeError, match="no method built"):
            peer.time("many", cpu=True)
        with pytest.raises(RuntimeError, match="unknown method"):
            peer.build("octree", 10, 36)


@pytest.mark.skipif(not os.environ.get("RANGE_LIBC_DEST"), reason="external tool: set RANGE_LIBC_DEST to its build")
def test_real_range_libc_sees_the_same_map_and_queries(tmp_path, capsys):
    path = square_map(tmp_path / "map.png", 96)
    assert bench.main(["--map", str(path), "--queries", "5000", "--runs", "1", "--theta-bins", "108",
                       "--max-range-cells", "80", "--range-libc", os.environ["RANGE_LIBC_DEST"]]) == 0
    accuracy = {(r[0], r[1]): r for r in table_rows(capsys.readouterr().out, "| method | library |")}
    # range_libc's own ranges in its frame, against our exact ones: the frames agree when its
    # exact-ish casters (BL, RM) land within 2 cells on nearly every ray
    for method in ("BL", "RM"):
        assert float(accuracy[method, "range_libc"][5].rstrip("%")) >= 95.0
    for method in ("CDDT", "GLT"):
        assert float(accuracy[method, "range_libc"][5].rstrip("%")) >= 60.0
