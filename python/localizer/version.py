"""The version of the code that runs: the package version and, when known, the source tree's git commit.

The commit is the one the installed package was built from (``_build_info.json``, written by the
build from ``git rev-parse HEAD``, with ``-dirty`` for uncommitted changes); when the package
runs from a source checkout instead, that checkout's commit; otherwise none.
"""

from __future__ import annotations

import functools
import json
import subprocess
from importlib import metadata
from pathlib import Path

PACKAGE = "rangelib-localizer"


def _git_commit(directory: Path) -> str:
    """HEAD of the git checkout holding ``directory`` (``-dirty`` if changed), "" when not one."""
    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(directory), *args], capture_output=True, text=True, check=True,
                              timeout=10).stdout.strip()

    try:
        commit = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no", "--", ".")
    except (OSError, subprocess.SubprocessError):
        return ""
    return commit + ("-dirty" if dirty else "")


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """``VERSION`` or ``VERSION+COMMIT`` (``0.1.0+0e1f9b9c7a2d``, ``0.1.0+0e1f9b9c7a2d-dirty``)."""
    try:
        version = metadata.version(PACKAGE)
    except metadata.PackageNotFoundError:
        version = "0+unknown"
    here = Path(__file__).resolve().parent
    info = here / "_build_info.json"
    commit = ""
    if info.is_file():
        try:
            commit = str(json.loads(info.read_text()).get("git_commit", ""))
        except (OSError, ValueError):
            commit = ""
    elif (here.parent.parent / "pyproject.toml").is_file():  # python/localizer of a source tree
        commit = _git_commit(here)
    short = commit[:12] + ("-dirty" if commit.endswith("-dirty") else "")
    return f"{version}+{short}" if commit else version
