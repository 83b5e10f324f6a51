"""Files small enough to read: Python modules of at most 400 lines, C++ files of at most 450."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def long_files(folder: str, suffixes: tuple[str, ...], limit: int) -> dict[str, int]:
    files = (p for p in (ROOT / folder).rglob("*") if p.suffix in suffixes)
    return {str(p.relative_to(ROOT)): n for p in files if (n := len(p.read_text().splitlines())) > limit}


def test_no_python_module_is_longer_than_400_lines():
    assert (ROOT / "python" / "localizer" / "core" / "filter.py").is_file()
    assert long_files("python", (".py",), 400) == {}


def test_no_cpp_file_is_longer_than_450_lines():
    assert (ROOT / "cpp" / "include" / "rangelib" / "batch.hpp").is_file()
    assert long_files("cpp", (".hpp", ".cpp"), 450) == {}
