"""An output directory that never mixes the files of two runs.

A command names the files it may write. :meth:`OutputDir.clear` removes those of an earlier run
(and any half-written ``*.partial.*`` file) once the inputs have been read, so a failed start
loses nothing and a finished or interrupted run leaves only its own files. Every file is written
under a ``NAME.partial.SUFFIX`` name and renamed into place when complete (:func:`atomic_path`):
a killed run leaves a ``.partial.`` file, never a truncated file under a final name.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

from localizer.errors import LocalizerError


def partial_path(path: Path) -> Path:
    """Where ``path`` is written before it is complete: ``dir/NAME.partial.SUFFIX``."""
    return path.with_name(f"{path.stem}.partial{path.suffix}")


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it to ``path`` if the block succeeds.

    The temporary file is removed when the block raises (the old ``path``, if any, is kept).
    """
    path = Path(path)
    temporary = partial_path(path)
    try:
        yield temporary
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    os.replace(temporary, path)


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file and a rename; returns ``path``."""
    with atomic_path(path) as temporary:
        temporary.write_text(text)
    return Path(path)


class OutputDir:
    """The output directory of one command run.

    Parameters
    ----------
    path : Path
        The directory (created with its parents).
    names : iterable of str
        The files (or, ending in ``/``, ROS 2 bag directories) the command may write.
    flag : str
        The option that named the directory, for messages.

    Raises
    ------
    LocalizerError
        When the path exists and is not a directory, or cannot be created.
    """

    def __init__(self, path: Path, names: tuple[str, ...], flag: str = "--out") -> None:
        self.path = Path(path)
        self.names = names
        self.written: list[str] = []
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except (FileExistsError, NotADirectoryError):
            raise LocalizerError(f"{flag} {path}: exists and is not a directory") from None
        except OSError as error:
            raise LocalizerError(f"{flag} {path}: cannot create: {error.strerror or error}") from None

    def clear(self) -> list[str]:
        """Remove the files an earlier run wrote here (only this command's names); returns them."""
        removed = []
        for name in self.names:
            target = self.path / name.rstrip("/")
            if name.endswith("/"):
                # Only a ROS 2 bag (it has metadata.yaml) is removed; any other directory is kept.
                if (target / "metadata.yaml").is_file():
                    shutil.rmtree(target)
                    removed.append(name)
            elif target.is_file() or target.is_symlink():
                target.unlink()
                removed.append(name)
        for stale in self.path.glob("*.partial.*"):
            if stale.is_file():
                stale.unlink()
                removed.append(stale.name)
        return removed

    def __truediv__(self, name: str) -> Path:
        return self.path / name

    def wrote(self, name: str) -> None:
        """Note that ``name`` was written (listed by :meth:`listing`)."""
        if name not in self.written:
            self.written.append(name)

    def write_text(self, name: str, text: str) -> Path:
        """Write a text file atomically and note it."""
        path = write_text_atomic(self.path / name, text)
        self.wrote(name)
        return path

    def listing(self) -> str:
        """``"wrote a, b, c in DIR"``."""
        return f"wrote {', '.join(self.written)} in {self.path}"
