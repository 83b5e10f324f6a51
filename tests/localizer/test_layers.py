"""The package's layers: core imports nothing above it, io only core, and no import cycles.

Layers, lowest first: ``localizer.errors``; ``core`` (models and the filter); ``io`` (readers and
writers); ``sim``, ``eval`` and ``mapping``; the application (``cli``, ``commands``, ``replay``,
``run_config``, ``plots``, ``animation``, ``experiments``). A module may import its own layer and those below.
"""

from __future__ import annotations

import ast
from pathlib import Path

import localizer

PACKAGE = Path(localizer.__file__).parent
LAYERS = {"errors": 0, "core": 1, "io": 2, "sim": 3, "eval": 3, "mapping": 3}
APPLICATION = 4


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def layer(module: str) -> int:
    """The layer of a ``localizer`` module (its first component below the package)."""
    first = module.split(".")[1] if "." in module else ""
    return LAYERS.get(first, APPLICATION) if first else 0


def imports() -> dict[str, set[str]]:
    """Every localizer module -> the localizer modules it imports (anywhere in its body)."""
    names = {module_name(p) for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for path in PACKAGE.rglob("*.py"):
        found = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                targets = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                continue
            found |= {t for t in targets if t in names and t.startswith("localizer")}
        graph[module_name(path)] = found - {module_name(path)}
    return graph


def test_every_import_goes_down_the_layers_or_stays_level():
    graph = imports()
    assert "localizer.core.filter" in graph and "localizer.io.records" in graph
    upward = [(m, t) for m, targets in graph.items() for t in targets if layer(t) > layer(m)]
    assert upward == []


def test_no_import_cycle():
    graph = imports()
    state: dict[str, int] = {}  # 1 = on the current path, 2 = done

    def visit(module: str, path: list[str]) -> None:
        state[module] = 1
        for target in sorted(graph.get(module, ())):
            if state.get(target) == 1:
                raise AssertionError(" -> ".join(path[path.index(target):] + [module, target]))
            if target not in state:
                visit(target, path + [module])
        state[module] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [])


def test_the_layers_hold_what_they_should():
    graph = imports()
    assert {layer(m) for m in graph if m.startswith("localizer.core")} == {1}
    assert layer("localizer.replay") == layer("localizer.experiments.bench") == APPLICATION
    # The filter's core reads no file format and knows no reader.
    assert not any(t.startswith(("localizer.io", "localizer.sim")) for t in graph["localizer.core.filter"])

