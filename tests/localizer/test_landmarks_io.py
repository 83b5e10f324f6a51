"""Landmark files (YAML list of id, x, y) and the LM line of CMU-format logs."""

from __future__ import annotations

import numpy as np
import pytest

from localizer.core.landmarks import LandmarkMap
from localizer.errors import LocalizerError
from localizer.io.cmu_log import count_scans, format_cmu_line, parse_cmu_line, read_cmu_log, write_cmu_log
from localizer.io.landmarks import read_landmarks, write_landmarks
from localizer.io.records import LandmarkObservation, Odometry, Scan
from localizer.io.cmu_log import CMU_LASER


def test_a_landmark_file_round_trips(tmp_path):
    lm = LandmarkMap(np.array([4, 0, 17]), np.array([[1.5, -2.25], [1e-5, 3.0], [-7.125, 12345.678]]))
    path = tmp_path / "lm.yaml"
    write_landmarks(path, lm)
    again = read_landmarks(path)
    np.testing.assert_array_equal(again.ids, lm.ids)
    np.testing.assert_array_equal(again.xy, lm.xy)
    (tmp_path / "hand.yaml").write_text("- {id: 1, x: 2, y: 3.5}\n- id: 2\n  x: -1\n  y: 0\n")
    hand = read_landmarks(tmp_path / "hand.yaml")
    np.testing.assert_array_equal(hand.xy, [[2.0, 3.5], [-1.0, 0.0]])


@pytest.mark.parametrize(
    "text, message",
    [
        ("- {id: 1, x: 0, y: 0}\n- {id: 2, x: 1, y: 1}\n- {id: 1, x: 2, y: 2}\n", "landmark 3: duplicate id 1 .also landmark 1"),
        ("- {id: 1, x: 0}\n", "landmark 1: missing key.s. y"),
        ("- {id: 1, x: 0, y: north}\n", "landmark 1: y must be a finite number"),
        ("- {id: 1, x: .nan, y: 0}\n", "x must be a finite number"),
        ("- {id: 1.5, x: 0, y: 0}\n", "id must be an integer >= 0"),
        ("- {id: -2, x: 0, y: 0}\n", "id must be an integer >= 0"),
        ("- {id: 1, x: 0, y: 0, z: 1}\n", "unknown key.s. z"),
        ("[]\n", "non-empty YAML list"),
        ("", "non-empty YAML list"),
        ("id: 1\n", "non-empty YAML list"),
        ("- [1, 2, 3]\n", "landmark 1: expected a mapping"),
        ("- {id: 1, x: [0, y: 0}\n", "not valid YAML"),
    ],
)
def test_bad_landmark_files_are_errors_naming_the_file(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(LocalizerError, match=f"^{path}.*{message}"):
        read_landmarks(path)


def test_a_missing_landmark_file_is_an_error(tmp_path):
    with pytest.raises(LocalizerError, match="no such landmark file"):
        read_landmarks(tmp_path / "none.yaml")


def observation(stamp: float = 1.25) -> LandmarkObservation:
    return LandmarkObservation(
        stamp, np.array([1.5, -2.0, 0.75]), np.array([3, -1, 12]), np.array([2.5, 0.123456, 9.0]), np.array([0.5, -3.1, 3.1])
    )


def test_an_lm_line_round_trips_in_centimetres():
    obs = observation()
    line = format_cmu_line(obs)
    assert line.startswith("LM 150.000000 -200.000000 0.750000000 3 3 250.000000 0.500000000 -1 ")
    again = parse_cmu_line(line, source="x:1")
    assert isinstance(again, LandmarkObservation) and again.source == "x:1"
    assert again.stamp == obs.stamp
    np.testing.assert_array_equal(again.ids, obs.ids)
    np.testing.assert_allclose(again.ranges, obs.ranges, atol=1e-8)
    np.testing.assert_allclose(again.bearings, obs.bearings, atol=1e-9)
    np.testing.assert_allclose(again.odometry, obs.odometry, atol=1e-8)
    np.testing.assert_array_equal(again.sensor_pose, 0.0)
    empty = parse_cmu_line(format_cmu_line(LandmarkObservation(2.0, np.zeros(3), np.zeros(0, int), np.zeros(0), np.zeros(0))))
    assert isinstance(empty, LandmarkObservation) and len(empty.ids) == 0 and empty.stamp == 2.0


def test_a_log_with_lm_lines_round_trips_and_lm_lines_are_not_scans(tmp_path):
    records = [
        Odometry(1.0, np.array([0.1, 0.2, 0.3])),
        CMU_LASER.scan(1.2, np.full(180, 3.0), np.array([0.1, 0.2, 0.3])),
        observation(1.2),
    ]
    path = tmp_path / "log.log"
    write_cmu_log(path, records)
    again = list(read_cmu_log(path))
    assert [type(r) for r in again] == [Odometry, Scan, LandmarkObservation]
    assert again[2].source == f"{path}:3"
    assert count_scans(path) == 1


@pytest.mark.parametrize(
    "line, message",
    [
        ("LM 0 0 0 2 1 100 0.5 1.0", "an LM line has"),
        ("LM 0 0 0 1 1 100 0.5", "an LM line has"),
        ("LM 0 0 0 1 1.5 100 0.5 1.0", "a landmark id is not an integer"),
        ("LM 0 0 0 1 1 -100 0.5 1.0", "a landmark range is negative"),
        ("LM 0 0 0", "an LM line has"),
        ("LM 0 0 0 1.5 1 100 0.5 1.0", "an LM line has"),
    ],
)
def test_malformed_lm_lines_are_errors_naming_the_line(tmp_path, line, message):
    path = tmp_path / "bad.log"
    path.write_text("O 0 0 0 0.5\n" + line + "\n")
    with pytest.raises(LocalizerError, match=f"{path}:2: malformed log line: {message}"):
        list(read_cmu_log(path))


def test_an_observation_from_a_sensor_mount_is_refused_by_the_lm_writer():
    obs = LandmarkObservation(1.0, np.zeros(3), np.array([1]), np.array([1.0]), np.array([0.0]), np.array([0.2, 0.0, 0.0]))
    with pytest.raises(LocalizerError, match="robot centre only"):
        format_cmu_line(obs)
