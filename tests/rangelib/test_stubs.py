"""The type stubs of the compiled module agree with it, and both packages say they are typed."""

from __future__ import annotations

import ast
import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

import localizer
import rangelib
import rangelib._rangelib as compiled

STUB = Path(rangelib.__file__).with_name("_rangelib.pyi")  # beside the package, as installed or in the source tree


def stub_tree() -> ast.Module:
    return ast.parse(STUB.read_text())


def stub_defs(body: list[ast.stmt]) -> dict[str, ast.stmt]:
    """Top-level functions and classes of a stub body (or a class's members), by name."""
    return {node.name: node for node in body if isinstance(node, (ast.FunctionDef, ast.ClassDef))}


def stub_members(cls: ast.ClassDef, classes: dict[str, ast.stmt]) -> dict[str, ast.FunctionDef]:
    """A stub class's members, its stub-only bases' included."""
    members: dict[str, ast.FunctionDef] = {}
    for base in cls.bases:
        if isinstance(base, ast.Name) and base.id in classes:
            members.update(stub_members(classes[base.id], classes))
    members.update({n.name: n for n in cls.body if isinstance(n, ast.FunctionDef)})
    return members


def decorators(node: ast.FunctionDef) -> set[str]:
    return {d.id for d in node.decorator_list if isinstance(d, ast.Name)}


def runtime_public(obj: object) -> set[str]:
    return {n for n in vars(obj) if not n.startswith("_")} | ({"__init__"} if "__init__" in vars(obj) else set())


def parameters(args: ast.arguments) -> list[tuple[str, str, object]]:
    """(name, kind, default) of each parameter but self; a default as its literal value."""
    positional = args.posonlyargs + args.args
    defaults = [None] * (len(positional) - len(args.defaults)) + list(args.defaults)
    out = [(a.arg, "positional", d) for a, d in zip(positional, defaults)]
    out += [(a.arg, "keyword", d) for a, d in zip(args.kwonlyargs, args.kw_defaults)]

    def value(d: ast.expr | None) -> object:
        if d is None:
            return "<required>"
        v = ast.literal_eval(d)
        return list(v) if isinstance(v, tuple) else v

    return [(name, kind, value(d)) for name, kind, d in out if name != "self"]


def runtime_parameters(fn: object, name: str) -> list[tuple[str, str, object]]:
    """The parameters of a bound function, from the signature pybind11 writes atop its docstring."""
    line = (fn.__doc__ or "").splitlines()[0]
    assert line.startswith(name + "("), f"{name}: no signature in {line!r}"
    tree = ast.parse(f"def {line}: ...")
    return parameters(tree.body[0].args)


def test_every_public_name_is_in_the_stub_and_only_those():
    stub = stub_defs(stub_tree().body)
    public = {n for n in stub if not n.startswith("_")}
    assert public == {n for n in vars(compiled) if not n.startswith("_")}
    assert set(rangelib.__all__) <= public


@pytest.mark.parametrize("name", sorted(n for n, v in vars(compiled).items() if isinstance(v, type)))
def test_each_class_has_the_stub_members_and_signatures(name):
    classes = stub_defs(stub_tree().body)
    cls = getattr(compiled, name)
    members = stub_members(classes[name], classes)
    assert set(members) == runtime_public(cls), name
    for member, node in members.items():
        runtime = vars(cls)[member]
        if isinstance(runtime, property):
            assert decorators(node) == {"property"}, f"{name}.{member} is a property"
            continue
        if isinstance(runtime, staticmethod):
            assert decorators(node) == {"staticmethod"}, f"{name}.{member} is a static method"
        else:
            assert not decorators(node), f"{name}.{member} is a method"
        fn = getattr(cls, member)
        assert parameters(node.args) == runtime_parameters(fn, member), f"{name}.{member}"


def test_module_functions_have_the_stub_signatures():
    for name, node in stub_defs(stub_tree().body).items():
        if isinstance(node, ast.FunctionDef):
            assert parameters(node.args) == runtime_parameters(getattr(compiled, name), name)


@pytest.mark.skipif(importlib.util.find_spec("mypy") is None, reason="needs mypy (the test extra)")
def test_mypy_stubtest_finds_no_error(tmp_path):
    # pybind11's classes have its own metaclass, which stubs do not spell out: the one error
    # allowed, on the classes alone (their members are still checked).
    classes = sorted(n for n, v in vars(compiled).items() if isinstance(v, type))
    allowlist = tmp_path / "allowlist.txt"
    allowlist.write_text("".join(f"rangelib._rangelib.{n}\n" for n in classes))
    result = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "rangelib._rangelib", "--allowlist", str(allowlist)],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.mark.parametrize("package", [rangelib, localizer])
def test_packages_are_marked_typed(package):
    assert Path(package.__file__).with_name("py.typed").is_file()
