"""Reading a YAML file with errors that name the file and the line: the one rule for every YAML
input (map_server maps, configuration files, profiles' users, landmark maps, sweep specs)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from localizer.errors import LocalizerError

_BYTE_ORDER_MARKS = ((b"\xff\xfe\x00\x00", "utf-32"), (b"\x00\x00\xfe\xff", "utf-32"), (b"\xff\xfe", "utf-16"),
                     (b"\xfe\xff", "utf-16"), (b"\xef\xbb\xbf", "utf-8-sig"))  # fmt: skip


def read_yaml(path: str | Path, kind: str) -> Any:
    """The document of a YAML file (None for an empty one).

    Parameters
    ----------
    path : path
    kind : str
        What the file is, for the messages ("map", "configuration", "landmark", "spec").

    Raises
    ------
    LocalizerError
        ``PATH: no such KIND file``; ``PATH: cannot read the KIND file: ...``; ``PATH:LINE: not
        UTF-8 text ...`` (naming the line of the first byte that is not, a Latin-1 file say);
        ``PATH:LINE: not valid YAML: PROBLEM``.
    """
    path = Path(path)
    try:
        text = _text(path.read_bytes(), path)
    except FileNotFoundError:
        raise LocalizerError(f"{path}: no such {kind} file") from None
    except OSError as error:
        raise LocalizerError(f"{path}: cannot read the {kind} file: {error.strerror or error}") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f"{path}:{mark.line + 1}" if mark is not None else str(path)
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        raise LocalizerError(f"{where}: not valid YAML: {problem}") from None
    except RecursionError:
        raise LocalizerError(f"{path}: not valid YAML: nested too deeply") from None


def _text(data: bytes, path: Path) -> str:
    """The file's text: UTF-8, or UTF-16 / UTF-32 with a byte-order mark, as YAML allows."""
    codec = next((codec for bom, codec in _BYTE_ORDER_MARKS if data.startswith(bom)), "utf-8")
    try:
        return data.decode(codec)
    except UnicodeDecodeError as error:
        line = data[: error.start].count(b"\n") + 1
        raise LocalizerError(
            f"{path}:{line}: not {codec.upper().removesuffix('-SIG')} text (byte 0x{data[error.start]:02x}): "
            "save the file as UTF-8"
        ) from None
