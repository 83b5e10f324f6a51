"""What a new user meets first: --version, method names in any case, defaults in --help, flags
checked before any work, image maps from the command line and the config, eval's matching."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from drives import RESOLUTION, write_drive
from PIL import Image

from localizer.cli import main
from localizer.io.trajectory import write_tum


@pytest.fixture()
def world(tmp_path: Path) -> dict[str, Path]:
    """The synthetic room as a plain PNG (no YAML) and a 40-scan log driven in it."""
    map, _ = write_drive(tmp_path / "drive.log")
    pixels = np.where(map.occupied, 0, 254).astype(np.uint8)[::-1]
    Image.fromarray(pixels).save(tmp_path / "room.png")
    return {"png": tmp_path / "room.png", "log": tmp_path / "drive.log", "dir": tmp_path}


def _run(world: dict[str, Path], *extra: str) -> int:
    return main(["run", "--log", str(world["log"]), "--out", str(world["dir"] / "out"), "--particles", "1000",
                 "--threads", "1", "--quiet", *extra])


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit:
        main(["--version"])
    assert exit.value.code == 0 and capsys.readouterr().out.startswith("localizer 0.")


def test_run_help_shows_the_defaults(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "(default 5000)" in text and "(default cddt)" in text and "(default 60)" in text


def test_an_image_map_from_flags_and_from_the_config(world: dict[str, Path], tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    assert _run(world, "--map", str(world["png"])) == 2
    assert "--resolution" in capsys.readouterr().err
    pose = ["--initial-pose", "1.5", "3.0", "0.1"]
    flags = ["--resolution", str(RESOLUTION), "--origin", "-1", "-1", "0"]
    assert _run(world, "--map", str(world["png"]), *flags, *pose, "--method", "CDDT") == 0
    summary = json.loads((world["dir"] / "out" / "summary.json").read_text())
    assert summary["method"] == "cddt" and summary["parameters"]["map"]["resolution"] == RESOLUTION
    config = tmp_path / "c.yaml"
    config.write_text(f"map:\n  resolution: {RESOLUTION}\n  origin: [-1, -1, 0]\nray_casting:\n  method: RM\n")
    assert _run(world, "--map", str(world["png"]), "--config", str(config), *pose) == 0
    summary = json.loads((world["dir"] / "out" / "summary.json").read_text())
    assert summary["method"] == "rm" and summary["converged"]


def test_image_flags_for_a_map_that_states_its_own_are_refused(world: dict[str, Path],
                                                               capsys: pytest.CaptureFixture[str]) -> None:
    yaml_map = world["dir"] / "room.yaml"
    yaml_map.write_text(f"image: room.png\nresolution: {RESOLUTION}\norigin: [-1.0, -1.0, 0.0]\n")
    assert _run(world, "--map", str(yaml_map), "--resolution", "0.1") == 2
    err = capsys.readouterr().err
    assert "room.yaml" in err and "--resolution applies to plain image maps" in err


def test_initial_pose_outside_the_map_and_beams_above_the_scan(world: dict[str, Path],
                                                               capsys: pytest.CaptureFixture[str]) -> None:
    flags = ["--map", str(world["png"]), "--resolution", str(RESOLUTION), "--origin", "-1", "-1", "0"]
    assert _run(world, *flags, "--initial-pose", "500", "3", "0") == 2
    assert "--initial-pose 500 3: outside the map" in capsys.readouterr().err
    assert _run(world, *flags, "--initial-pose", "1.5", "3.0", "0.1", "--beams", "200") == 2
    assert "--beams 200: the scans have only 180 beams" in capsys.readouterr().err


def test_demo_checks_its_flags_before_simulating(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", "--out", str(tmp_path / "demo"), "--particles", "0"]) == 2
    assert "particles must be >= 1" in capsys.readouterr().err
    assert not (tmp_path / "demo" / "log.log").exists()


def test_eval_refuses_few_matches_and_warns_on_some(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    t = np.arange(100) * 0.1
    poses = np.column_stack([t, np.zeros(100), np.zeros(100)])
    write_tum(tmp_path / "gt.tum", t, poses)
    write_tum(tmp_path / "few.tum", t + np.where(t < 1.0, 0.0, 0.05), poses)  # 10 of 100 within 0.01 s
    write_tum(tmp_path / "most.tum", t + np.where(t < 8.0, 0.0, 0.05), poses)  # 80 of 100
    assert main(["eval", "--gt", str(tmp_path / "gt.tum"), "--est", str(tmp_path / "few.tum")]) == 2
    assert "only 10 of 100 poses match" in capsys.readouterr().err
    assert main(["eval", "--gt", str(tmp_path / "gt.tum"), "--est", str(tmp_path / "most.tum")]) == 0
    assert "warning: only 80 of 100 poses match" in capsys.readouterr().err


def test_readme_python_blocks_run(monkeypatch: pytest.MonkeyPatch) -> None:
    import re

    root = Path(__file__).resolve().parents[2]
    blocks = re.findall(r"```python\n(.*?)```", (root / "README.md").read_text(), re.S)
    assert blocks
    monkeypatch.chdir(root)  # the README's ../shared/data paths are from the project root
    written = root / "map.cddt"
    existed = written.exists()
    try:
        for block in blocks:
            exec(compile(block, "README.md", "exec"), {})
    finally:
        if not existed:
            written.unlink(missing_ok=True)


def test_animation_writes_mp4_without_a_system_ffmpeg(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from drives import room_map

    from localizer.animation import Frame, ReplayRecorder

    monkeypatch.setenv("PATH", str(tmp_path))  # no ffmpeg on the PATH: imageio-ffmpeg's binary is used
    recorder = ReplayRecorder()
    for k in range(5):
        pose = np.array([1.0 + 0.2 * k, 3.0, 0.1])
        recorder.frames.append(Frame(0.1 * k, pose, np.tile(pose[:2], (10, 1)).astype(np.float32),
                                     np.zeros((0, 2), dtype=np.float32)))
    video = recorder.save(tmp_path / "replay.mp4", room_map(), dpi=40)
    assert video == tmp_path / "replay.mp4" and video.read_bytes()[4:8] == b"ftyp"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["replay.mp4"]
