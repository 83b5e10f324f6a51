"""The benchmark harness runs end to end on a small map and reports every method."""

import numpy as np
import pytest
from PIL import Image

from rangelib import bench


@pytest.mark.parametrize("sensor_table", ["prepared", "array"])
def test_bench_prints_one_row_per_method_with_accuracy(tmp_path, capsys, sensor_table):
    img = np.full((60, 80), 255, np.uint8)
    img[10:50, 30:33] = 0  # a wall
    img[5, :] = 0
    path = tmp_path / "map.png"
    Image.fromarray(img).save(path)
    assert bench.main(["--map", str(path), "--queries", "2000", "--runs", "1", "--theta-bins", "36",
                       "--max-range-cells", "50", "--sensor-table", sensor_table]) == 0
    out = capsys.readouterr().out
    assert f"{sensor_table} sensor table" in out
    rows = [line for line in out.splitlines() if line.startswith("| ") and not line.startswith("| method")]
    assert [r.split("|")[1].strip() for r in rows] == ["BL", "RM", "CDDT", "PCDDT", "GLT"]
    for row in rows[1:]:
        cells = [c.strip() for c in row.split("|")[1:-1]]
        assert all(float(v) > 0 for v in cells[3:9])  # Mrays/s
        shares = [float(v.rstrip("%")) for v in cells[9:12]]
        assert 0 < shares[0] <= shares[1] <= shares[2] <= 100
    assert "| RM |" in out and "100.0%" in rows[1]  # ray marching is exact


def test_random_poses_cover_the_map_rectangle():
    from rangelib import OccupancyGrid

    g = OccupancyGrid(np.zeros((10, 20), bool), 0.5, (1.0, 2.0, 0.0))
    p = bench.random_poses(g, 5000, np.random.default_rng(0))
    assert p.shape == (5000, 3)
    assert p[:, 0].min() >= 1.0 and p[:, 0].max() <= 11.0 and p[:, 1].min() >= 2.0 and p[:, 1].max() <= 7.0
    assert p[:, 2].min() >= -np.pi and p[:, 2].max() < np.pi
