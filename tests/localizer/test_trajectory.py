"""TUM trajectory files: round trip, format, errors."""

import numpy as np
import pytest

from localizer.errors import LocalizerError
from localizer.io.trajectory import TumWriter, read_tum, write_tum


def test_round_trip_keeps_poses_and_wraps_heading(tmp_path):
    rng = np.random.default_rng(0)
    times = np.sort(rng.uniform(0, 100, 50))
    poses = np.column_stack([rng.uniform(-50, 50, 50), rng.uniform(-50, 50, 50), rng.uniform(-3 * np.pi, 3 * np.pi, 50)])
    write_tum(tmp_path / "t.tum", times, poses)
    t, p = read_tum(tmp_path / "t.tum")
    np.testing.assert_allclose(t, times, atol=1e-6)
    np.testing.assert_allclose(p[:, :2], poses[:, :2], atol=1e-6)
    wrapped = np.angle(np.exp(1j * (p[:, 2] - poses[:, 2])))
    np.testing.assert_allclose(wrapped, 0.0, atol=1e-7)
    assert np.all(np.abs(p[:, 2]) <= np.pi)


def test_line_format_is_tum_with_yaw_only_quaternion(tmp_path):
    write_tum(tmp_path / "t.tum", [1.5], [[2.0, -3.0, np.pi / 2]])
    fields = [float(v) for v in (tmp_path / "t.tum").read_text().split()]
    assert len(fields) == 8
    t, x, y, z, qx, qy, qz, qw = fields
    assert (t, x, y, z, qx, qy) == (1.5, 2.0, -3.0, 0.0, 0.0, 0.0)
    assert qz == pytest.approx(np.sqrt(0.5)) and qw == pytest.approx(np.sqrt(0.5))


def test_writer_flushes_each_line(tmp_path):
    path = tmp_path / "t.tum"
    with TumWriter(path) as writer:
        writer.write(0.0, np.zeros(3))
        assert len(path.read_text().splitlines()) == 1  # visible before close
        writer.write(0.1, np.ones(3))
    assert len(read_tum(path)[0]) == 2


def test_comments_and_blank_lines_are_skipped(tmp_path):
    path = tmp_path / "t.tum"
    path.write_text("# t x y z qx qy qz qw\n\n0 1 2 0 0 0 0 1\n")
    t, p = read_tum(path)
    assert t.tolist() == [0.0] and p.tolist() == [[1.0, 2.0, 0.0]]


@pytest.mark.parametrize("line", ["0 1 2 0 0 0 1", "0 1 2 0 0 0 zero 1", "0 1 2 0 0 0 0 1 9", "0 nan 2 0 0 0 0 1"])
def test_malformed_line_names_file_and_line(tmp_path, line):
    path = tmp_path / "bad.tum"
    path.write_text("0 0 0 0 0 0 0 1\n" + line + "\n")
    with pytest.raises(LocalizerError, match=r"bad\.tum:2"):
        read_tum(path)


def test_missing_file_is_a_localizer_error(tmp_path):
    with pytest.raises(LocalizerError, match="cannot read"):
        read_tum(tmp_path / "nope.tum")
