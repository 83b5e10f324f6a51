"""The command-line entry point: exit codes of errors and interrupts, SIGTERM as Ctrl-C, the version."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from importlib import metadata
from pathlib import Path

import pytest

from localizer import cli, version
from localizer.commands import config as config_command
from localizer.errors import LocalizerError


def test_sigterm_stops_a_command_as_ctrl_c_does(monkeypatch, capsys) -> None:
    def terminated(args) -> int:
        os.kill(os.getpid(), signal.SIGTERM)
        raise AssertionError("SIGTERM did not stop the command")

    monkeypatch.setattr(config_command, "run", terminated)
    before = signal.getsignal(signal.SIGTERM)
    assert cli.main(["config"]) == 130
    assert "localizer config: interrupted" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGTERM) is before  # the handler is put back


def test_a_localizer_error_is_one_line_and_exit_code_2(monkeypatch, capsys) -> None:
    def fails(args) -> int:
        raise LocalizerError("the map is upside down")

    monkeypatch.setattr(config_command, "run", fails)
    assert cli.main(["config"]) == 2
    assert capsys.readouterr().err == "localizer config: error: the map is upside down\n"


def test_a_command_runs_from_a_thread_without_touching_signals(capsys) -> None:
    # signal.signal raises ValueError outside the main thread: the command must run all the same.
    codes: list[int] = []
    thread = threading.Thread(target=lambda: codes.append(cli.main(["config"])))
    thread.start()
    thread.join()
    assert codes == [0] and "particles: 5000" in capsys.readouterr().out


def test_a_command_module_not_written_is_left_out_but_a_broken_one_fails(monkeypatch) -> None:
    monkeypatch.setattr(cli, "COMMANDS", ("config", "not_a_command"))
    choices = cli.build_parser()._subparsers._group_actions[0].choices  # type: ignore[union-attr]
    assert list(choices) == ["config"]
    real_import = cli.importlib.import_module

    def broken(name: str):
        if name == "localizer.commands.config":
            raise ModuleNotFoundError("No module named 'missing_dependency'", name="missing_dependency")
        return real_import(name)

    monkeypatch.setattr(cli.importlib, "import_module", broken)
    with pytest.raises(ModuleNotFoundError, match="missing_dependency"):
        cli.build_parser()


def test_the_version_of_an_uninstalled_tree_is_unknown(monkeypatch) -> None:
    def not_installed(name: str) -> str:
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(cli.metadata, "version", not_installed)
    assert cli.version() == "unknown"
    monkeypatch.setattr(version.metadata, "version", not_installed)
    version.code_version.cache_clear()
    try:
        assert version.code_version().startswith("0+unknown")
    finally:
        version.code_version.cache_clear()


def test_the_commit_of_a_directory_outside_git_is_empty(tmp_path: Path) -> None:
    assert version._git_commit(tmp_path) == ""


def test_python_dash_m_localizer_is_the_command(tmp_path: Path) -> None:
    result = subprocess.run([sys.executable, "-m", "localizer", "config"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and result.stdout == subprocess.run(
        [sys.executable, "-c", "from localizer.run_config import config_text; print(config_text(), end='')"],
        capture_output=True, text=True, timeout=120,
    ).stdout
