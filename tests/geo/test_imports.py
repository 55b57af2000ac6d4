"""uavfleet.geo has no import circle: each module imports alone, and no import, lazy or not, leads
back to the module that made it."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import uavfleet.geo

PACKAGE = "uavfleet.geo"
GEO_DIR = Path(uavfleet.geo.__file__).parent
MODULES = sorted(f"{PACKAGE}.{p.stem}" for p in GEO_DIR.glob("*.py") if p.stem != "__init__")

# The package's __init__ is left out, so a module that leans on it (or on a sibling the __init__
# happened to import first) fails here instead of passing by luck of the import order.
ALONE = """
import importlib, importlib.util, sys, types
spec = importlib.util.find_spec({package!r})
bare = types.ModuleType({package!r})
bare.__path__ = list(spec.submodule_search_locations)
sys.modules[{package!r}] = bare
importlib.import_module({module!r})
"""


def import_graph(directory: Path, package: str) -> dict[str, set[str]]:
    """Module -> the modules of ``package`` it imports anywhere in its source (top level,
    inside functions, under ``TYPE_CHECKING``); the package's ``__init__`` is ``package``."""
    names = {p.stem for p in directory.glob("*.py")} - {"__init__"}

    def resolve(module: str, imported: str | None = None) -> str | None:
        if imported is not None and module == package and imported in names:
            return f"{package}.{imported}"
        if module == package or module.startswith(f"{package}."):
            return module
        return None

    graph: dict[str, set[str]] = {}
    for path in directory.glob("*.py"):
        me = package if path.stem == "__init__" else f"{package}.{path.stem}"
        edges: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets = [resolve(alias.name) for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:  # relative: from . import x, from .area import Area
                    parent = package if me == package else me.rpartition(".")[0]
                    base = ".".join(filter(None, [parent.rsplit(".", node.level - 1)[0], base]))
                targets = [resolve(base, alias.name) for alias in node.names]
            else:
                continue
            edges.update(t for t in targets if t is not None and t != me)
        graph[me] = edges
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every module that can reach itself, with one path that does it."""
    found = []
    for start in sorted(graph):
        stack: list[tuple[str, list[str]]] = [(start, [start])]
        seen: set[str] = set()
        while stack:
            node, path = stack.pop()
            for nxt in sorted(graph.get(node, ())):
                if nxt == start:
                    found.append([*path, start])
                    stack.clear()
                    break
                if nxt not in seen:
                    seen.add(nxt)
                    stack.append((nxt, [*path, nxt]))
    return found


@pytest.mark.parametrize("module", MODULES)
def test_each_module_imports_alone_in_a_fresh_interpreter(module):
    code = ALONE.format(package=PACKAGE, module=module)
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_no_module_imports_one_that_imports_it_back():
    graph = import_graph(GEO_DIR, PACKAGE)
    assert set(graph) == {PACKAGE, *MODULES}
    assert graph[PACKAGE] >= {f"{PACKAGE}.area", f"{PACKAGE}.load"}  # the walk sees imports
    assert circles(graph) == []


def test_the_circle_check_finds_lazy_and_relative_circles(tmp_path):
    # The shape geo had: area forwards lazily to schema, which imports area back.
    (tmp_path / "__init__.py").write_text("from pkg.area import Area\n")
    (tmp_path / "area.py").write_text(
        "class Area:\n    def load(self):\n        from pkg import schema\n"
    )
    (tmp_path / "schema.py").write_text("from .area import Area\n")
    (tmp_path / "frame.py").write_text("import math\n")
    graph = import_graph(tmp_path, "pkg")
    assert graph["pkg.area"] == {"pkg.schema"} and graph["pkg.schema"] == {"pkg.area"}
    assert graph["pkg.frame"] == set()
    assert [c for c in circles(graph) if c[0] == "pkg.area"] == [
        ["pkg.area", "pkg.schema", "pkg.area"]
    ]
    (tmp_path / "schema.py").write_text("from pkg.frame import math\n")
    assert circles(import_graph(tmp_path, "pkg")) == []
