"""Every YAML input is read by one rule (localizer.io.yaml_file): its errors name the file and the line."""

from pathlib import Path

import pytest

from localizer.errors import LocalizerError
from localizer.io.yaml_file import read_yaml


def test_the_document_is_read_in_any_encoding_yaml_allows(tmp_path: Path) -> None:
    for codec, bom in (("utf-8", b""), ("utf-8", b"\xef\xbb\xbf"), ("utf-16-le", b"\xff\xfe"), ("utf-16-be", b"\xfe\xff")):
        (tmp_path / "a.yaml").write_bytes(bom + "name: café\nlist: [1, 2]\n".encode(codec))
        assert read_yaml(tmp_path / "a.yaml", "test") == {"name": "café", "list": [1, 2]}
    (tmp_path / "empty.yaml").write_text("")
    assert read_yaml(tmp_path / "empty.yaml", "test") is None


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("absent.yaml", None, r"absent\.yaml: no such widget file"),
        ("folder.yaml", "dir", r"folder\.yaml: cannot read the widget file: Is a directory"),
        ("latin1.yaml", "a: 1\nb: caf\xe9\n".encode("latin-1"), r"latin1\.yaml:2: not UTF-8 text \(byte 0xe9\)"),
        ("broken.yaml", b"a: 1\nb: [1, 2\nc: 3\n", r"broken\.yaml:[34]: not valid YAML: "),
        ("deep.yaml", b"x: " + b"[" * 3000 + b"]" * 3000 + b"\n", r"deep\.yaml: not valid YAML: nested too deeply"),
    ],
)
def test_a_file_that_cannot_be_read_is_named_with_its_reason(tmp_path: Path, name: str, content, message: str) -> None:
    path = tmp_path / name
    if content == "dir":
        path.mkdir()
    elif content is not None:
        path.write_bytes(content)
    with pytest.raises(LocalizerError, match=message):
        read_yaml(path, "widget")
