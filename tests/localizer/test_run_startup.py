"""What `localizer run` does besides the filter: the ray caster read from the user's cache on the
second run (the same trajectory), and the libraries a run does not need left unimported."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from test_run_command import world  # noqa: F401  (the fixture: a room map and a drive in it)

from localizer.cli import main


def run(world: dict[str, Path], out: str, *extra: str) -> dict:  # noqa: F811
    args = ["run", "--map", str(world["map"]), "--log", str(world["log"]), "--out", str(world["dir"] / out),
            "--particles", "500", "--threads", "1", "--quiet", "--initial-pose", "1.6", "2.9", "0.15", *extra]
    assert main(args) == 0
    return json.loads((world["dir"] / out / "summary.json").read_text())


@pytest.fixture()
def cache(monkeypatch, tmp_path: Path) -> Path:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    return tmp_path / "xdg" / "localizer" / "casters"


def test_the_second_run_reads_the_caster_from_the_cache_and_gives_the_same_trajectory(world, cache) -> None:  # noqa: F811
    assert run(world, "first")["caster_cache"] == "miss"
    assert len(list(cache.glob("*.bin"))) == 1
    assert run(world, "second")["caster_cache"] == "hit"
    first, second = ((world["dir"] / out / "trajectory.tum").read_text() for out in ("first", "second"))
    assert first == second and len(first.splitlines()) == 40


def test_no_cache_builds_the_caster_and_stores_nothing(world, cache) -> None:  # noqa: F811
    assert run(world, "out", "--no-cache")["caster_cache"] == "off"
    assert not cache.exists()


def test_a_sensor_model_without_ray_casting_builds_no_caster(world, cache) -> None:  # noqa: F811
    assert run(world, "out", "--sensor-model", "likelihood_field")["caster_cache"] == "off"
    assert not cache.exists()


def test_a_corrupt_cache_entry_is_rebuilt_and_the_run_is_the_same(world, cache) -> None:  # noqa: F811
    run(world, "first")
    (entry,) = cache.glob("*.bin")
    raw = bytearray(entry.read_bytes())
    raw[len(raw) // 3] ^= 0x01
    entry.write_bytes(bytes(raw))
    assert run(world, "second")["caster_cache"] == "miss"
    assert (world["dir"] / "first" / "trajectory.tum").read_text() == (world["dir"] / "second" / "trajectory.tum").read_text()


# Run in a fresh interpreter: records the output directory's files at the moment matplotlib is
# first imported, then the libraries imported by the end.
WATCH = """
import json, sys
from pathlib import Path
out = Path(sys.argv[1])
seen = {}
class Watch:
    def find_spec(self, name, path=None, target=None):
        if name == "matplotlib" and "matplotlib" not in seen:
            seen["matplotlib"] = sorted(p.name for p in out.iterdir()) if out.is_dir() else []
        return None
sys.meta_path.insert(0, Watch())
from localizer.cli import main
code = main(sys.argv[2:])
seen["modules"] = [m for m in ("scipy.stats", "rosbags", "tqdm", "ray") if m in sys.modules]
print(json.dumps({"code": code, **seen}))
"""


def watch(*argv: str, out: Path) -> dict:
    result = subprocess.run([sys.executable, "-c", WATCH, str(out), *argv], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.splitlines()[-1])


def test_a_run_imports_matplotlib_only_to_draw_its_plot(world) -> None:  # noqa: F811
    out = world["dir"] / "out"
    seen = watch("run", "--map", str(world["map"]), "--log", str(world["log"]), "--out", str(out), "--particles",
                 "300", "--quiet", "--initial-pose", "1.6", "2.9", "0.15", out=out)  # fmt: skip
    assert seen["code"] == 0
    assert "summary.json" in seen["matplotlib"] and "trajectory.tum" in seen["matplotlib"]
    assert "trajectory.png" not in seen["matplotlib"]
    assert seen["modules"] == []  # nor the other commands' libraries, nor the progress bar of --quiet


def test_the_configuration_command_imports_no_plotting_library(tmp_path: Path) -> None:
    seen = watch("config", out=tmp_path)
    assert seen["code"] == 0 and "matplotlib" not in seen and seen["modules"] == []


def test_help_lists_every_command_without_importing_matplotlib(tmp_path: Path) -> None:
    code = WATCH.replace("code = main(sys.argv[2:])", "try:\n    main(['--help'])\nexcept SystemExit as e:\n    code = e.code")
    result = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, timeout=300)
    seen = json.loads(result.stdout.splitlines()[-1])
    assert seen["code"] == 0 and "matplotlib" not in seen
    for command in ("run", "demo", "calibrate", "sweep", "bag-info", "map", "refine"):
        assert command in result.stdout
