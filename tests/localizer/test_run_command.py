"""`localizer run` and `localizer config` end to end: outputs, flags, config files, clear errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image
from drives import RESOLUTION, write_drive

from localizer.cli import main
from localizer.run_config import RunConfig, config_text, load_config
from localizer.io.trajectory import read_tum


@pytest.fixture()
def world(tmp_path: Path) -> dict[str, Path]:
    """A ROS map (PNG + YAML) of the synthetic room and a 40-scan log driven in it."""
    map, truth = write_drive(tmp_path / "drive.log")
    pixels = np.where(map.occupied, 0, 254).astype(np.uint8)[::-1]  # the top row is the largest y
    Image.fromarray(pixels).save(tmp_path / "room.png")
    (tmp_path / "room.yaml").write_text(
        f"image: room.png\nresolution: {RESOLUTION}\norigin: [-1.0, -1.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    np.save(tmp_path / "truth.npy", truth)
    return {"map": tmp_path / "room.yaml", "log": tmp_path / "drive.log", "dir": tmp_path}


def _run(world: dict[str, Path], *extra: str) -> int:
    return main(["run", "--map", str(world["map"]), "--log", str(world["log"]), "--out", str(world["dir"] / "out"),
                 "--particles", "3000", "--threads", "1", "--quiet", *extra])


def test_run_writes_outputs(world: dict[str, Path]) -> None:
    assert _run(world, "--seed", "3", "--beams", "30", "--initial-pose", "1.6", "2.9", "0.15") == 0
    out = world["dir"] / "out"
    summary = json.loads((out / "summary.json").read_text())
    for key in ("scans", "particles", "beams", "method", "wall_seconds", "update_seconds", "updates_per_second",
                "converged_scan", "final_estimate", "parameters"):
        assert key in summary
    assert summary["particles"] == 3000 and summary["beams"] == 30 and summary["parameters"]["seed"] == 3
    assert set(summary["update_seconds"]) == {"median", "p95", "max"}
    times, poses = read_tum(out / "trajectory.tum")
    assert len(times) == summary["scans"] == 40
    truth = np.load(world["dir"] / "truth.npy")
    # Within a fifth of the default hit model's 1 m sigma (chosen for global localization on Wean).
    assert np.hypot(*(poses[-1, :2] - truth[-1, :2])) < 0.2
    # The picture holds the drive: pixels of the estimate's colour (tab:green), and the room's walls.
    picture = np.asarray(Image.open(out / "trajectory.png").convert("RGB")).astype(int)
    green = np.all(np.abs(picture - [44, 160, 44]) < 40, axis=2)
    assert green.sum() > 100 and (picture.sum(axis=2) < 150).sum() > 1000


def test_run_animate(world: dict[str, Path]) -> None:
    assert _run(world, "--initial-pose", "1.5", "3.0", "0.1", "--animate") == 0
    videos = list((world["dir"] / "out").glob("replay.*"))
    assert len(videos) == 1 and videos[0].suffix in (".mp4", ".gif")
    # A video of the replay, decoded: several frames (one per recorded scan, at most the 100 the
    # recorder keeps), each a picture of a useful size.
    if videos[0].suffix == ".gif":
        with Image.open(videos[0]) as gif:
            frames, size = gif.n_frames, gif.size
    else:
        import imageio_ffmpeg

        frames = imageio_ffmpeg.count_frames_and_secs(str(videos[0]))[0]
        size = next(imageio_ffmpeg.read_frames(str(videos[0])))["size"]
    assert 1 < frames <= 100 and min(size) >= 100


def test_config_round_trip(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config"]) == 0
    text = capsys.readouterr().out
    assert text == config_text()
    assert yaml.safe_load(text) == RunConfig().to_dict()  # every section and key, as the code has them
    entries = [line for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#")]
    values = [line for line in entries if not line.endswith(":")]  # a section's line ends with its colon
    assert len(values) == len(RunConfig.documentation()) and all("  # " in line for line in values)
    (tmp_path / "c.yaml").write_text(text)
    assert load_config(tmp_path / "c.yaml") == RunConfig()
    (tmp_path / "d.yaml").write_text(text.replace("particles: 5000", "particles: 1234"))
    assert load_config(tmp_path / "d.yaml").filter.particles == 1234


def test_flags_override_config_file(world: dict[str, Path]) -> None:
    (world["dir"] / "c.yaml").write_text("particles: 999\nbeams: 20\nseed: 5\n")
    assert _run(world, "--config", str(world["dir"] / "c.yaml"), "--initial-pose", "1.5", "3.0", "0.1") == 0
    summary = json.loads((world["dir"] / "out" / "summary.json").read_text())
    assert summary["particles"] == 3000 and summary["beams"] == 20 and summary["parameters"]["seed"] == 5


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda w: {"--map": str(w["dir"] / "nope.yaml")}, "not found"),
        (lambda w: {"--log": str(w["dir"] / "nope.log")}, "no such file"),
        (lambda w: {"--config": str(w["dir"] / "bad.yaml")}, "unknown configuration key.*partikles"),
        (lambda w: {"--config": str(w["dir"] / "broken.yaml")}, r"broken\.yaml:2: not valid YAML"),
        (lambda w: {"--method": "magic"}, "method"),
        (lambda w: {"--log": str(w["dir"] / "malformed.log")}, r"malformed\.log:3: malformed log line"),
        (lambda w: {"--log": str(w["dir"] / "odometry.log")}, "no laser scans"),
    ],
)
def test_bad_input_clear_message(world: dict[str, Path], capsys: pytest.CaptureFixture[str], change, message) -> None:
    d = world["dir"]
    (d / "bad.yaml").write_text("partikles: 10\n")
    (d / "broken.yaml").write_text("particles: 10\n  beams: [\n")
    lines = world["log"].read_text().splitlines()
    (d / "malformed.log").write_text("\n".join(lines[:2] + ["L 1 2 oops"] + lines[2:]) + "\n")
    (d / "odometry.log").write_text("\n".join(l for l in lines if l.startswith("O")) + "\n")
    args = {"--map": str(world["map"]), "--log": str(world["log"]), "--out": str(d / "out")}
    args.update(change(world))
    argv = ["run", "--quiet", "--particles", "500"] + [x for kv in args.items() for x in kv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("localizer run: error:") and "Traceback" not in err
    assert __import__("re").search(message, err)


def test_skip_bad_lines(world: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    lines = world["log"].read_text().splitlines()
    bad = world["dir"] / "malformed.log"
    bad.write_text("\n".join(lines[:2] + ["L 1 2 oops"] + lines[2:]) + "\n")
    world = {**world, "log": bad}
    assert _run(world, "--skip-bad-lines", "--initial-pose", "1.5", "3.0", "0.1") == 0
    assert "skipped 1 malformed line(s), first at line 3" in capsys.readouterr().err
    assert json.loads((world["dir"] / "out" / "summary.json").read_text())["bad_lines_skipped"] == 1


def test_unknown_flag_exits_nonzero(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["run", "--map", "m", "--log", "l", "--out", "o", "--partikles", "5"])
    assert exit_info.value.code == 2
    assert "unrecognized arguments: --partikles" in capsys.readouterr().err
