"""The import rules of the layout (README "Layout"), read from every module's source with ``ast``.

Function-local imports count like module-level ones: a cycle hidden behind a local import is still a cycle.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("sumo_bridge", "controllers", "vehiclemodel")
SUMO_LIBS = ("libsumo", "traci", "sumolib", "sumo")  # ``sumo`` is the eclipse-sumo wheel's module
ROOMS = ("sim", "sumo", "studies", "paper")

# room -> the sumo_bridge rooms / top-level modules it must not import
# ``api`` (the Python API) sits beside ``cli``: it may use every room but ``paper``, and nothing imports it
# but the package's lazy ``__init__``; ``package_data`` (where the shipped data lives) imports nothing but
# ``errors``, and every module may import it.
FORBIDDEN = {
    "sim": {"sumo", "studies", "paper", "runner", "cli", "bench", "api"},
    "sumo": {"studies", "paper", "runner", "cli", "bench", "api"},
    "studies": {"sumo", "paper", "cli", "bench", "api"},
    "paper": {"cli", "bench", "api"},
    "runner": {"studies", "paper", "cli", "bench", "api"},
    "bench": {"studies", "paper", "cli", "api"},
    "errors": {"sim", "sumo", "studies", "paper", "runner", "cli", "bench", "api", "package_data"},
    "package_data": {"sim", "sumo", "studies", "paper", "runner", "cli", "bench", "api"},
    "api": {"paper", "cli", "bench"},
    "cli": {"api"},
    "__init__": {"sim", "sumo", "studies", "paper", "runner", "cli", "bench", "package_data"},
}


def module_sources(root: Path = REPO) -> dict[str, str]:
    """{dotted module name: source} of every module of the three packages."""
    out = {}
    for pkg in PACKAGES:
        for f in sorted((root / pkg).rglob("*.py")):
            rel = f.relative_to(root).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = f.read_text()
    return out


def imports_of(name: str, source: str, is_package: bool, known: set[str]) -> set[str]:
    """Absolute names a module imports, anywhere in it (``from X import y`` gives X.y if that is a
    module, else X)."""
    tree = ast.parse(source)
    base = name.split(".") if is_package else name.split(".")[:-1]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parent = base[: len(base) - (node.level - 1)]
                mod = ".".join(parent + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            for a in node.names:
                sub = f"{mod}.{a.name}"
                out.add(sub if sub in known else mod)
    return out


def room_of(module: str) -> str | None:
    """The room of a sumo_bridge module (``sim``, ``sumo``, ..., or its top-level module name)."""
    parts = module.split(".")
    if parts[0] != "sumo_bridge":
        return None
    if len(parts) == 1:
        return "__init__"
    return parts[1]


def violations(sources: dict[str, str]) -> list[str]:
    known = set(sources)
    packages = {m for m in known if any(k.startswith(m + ".") for k in known)}
    graph: dict[str, set[str]] = {}
    bad = []
    for mod, src in sources.items():
        imps = imports_of(mod, src, mod in packages, known)
        graph[mod] = {i for i in imps if i in known and i != mod}
        top = mod.split(".")[0]
        for imp in imps:
            head = imp.split(".")[0]
            if head in SUMO_LIBS and not mod.startswith("sumo_bridge.sumo."):
                bad.append(f"{mod} imports {imp}: only sumo_bridge.sumo talks to SUMO")
            if top in ("controllers", "vehiclemodel"):
                other = {"controllers": "vehiclemodel", "vehiclemodel": "controllers"}[top]
                # vehiclemodel.jitcache (where the compiled code is cached, no numerics) is the one exception:
                # both packages' numba functions must share its keyed cache
                if head in ("sumo_bridge", other) and imp != "vehiclemodel.jitcache":
                    bad.append(f"{mod} imports {imp}: {top} is pure numerics and imports neither "
                               f"sumo_bridge nor {other}")
            if top == "sumo_bridge" and room_of(imp) is not None:
                room, target = room_of(mod), room_of(imp)
                if target in FORBIDDEN.get(room, set()):
                    bad.append(f"{mod} imports {imp}: {room} must not import {target}")
    bad += [f"import cycle: {' -> '.join(c)}" for c in cycles(graph)]
    return bad


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle per strongly connected component with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp) + [sorted(comp)[0]])

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_tree_has_the_four_rooms():
    for room in ROOMS:
        assert (REPO / "sumo_bridge" / room / "__init__.py").is_file(), room
        doc = ast.get_docstring(ast.parse((REPO / "sumo_bridge" / room / "__init__.py").read_text()))
        assert doc and "import" in doc, f"sumo_bridge/{room}/__init__.py must say what it may import"


def test_imports_follow_the_rules():
    assert violations(module_sources()) == []


@pytest.mark.parametrize("mod, line, expect", [
    ("sumo_bridge.sim.loop", "import libsumo", "only sumo_bridge.sumo talks to SUMO"),
    ("sumo_bridge.sim.loop", "from ..sumo import backend", "sim must not import sumo"),
    ("sumo_bridge.studies.table", "from ..paper import report", "studies must not import paper"),
    ("controllers.stanley", "from vehiclemodel.params import VehicleParams", "pure numerics"),
    ("sumo_bridge.sim.results", "def f():\n    from .loop import run_episode", "import cycle"),
    ("sumo_bridge.studies.batch", "from ..cli.common import Parser", "studies must not import cli"),
    ("sumo_bridge.runner", "from .cli import main", "runner must not import cli"),
    ("sumo_bridge.cli.run", "from ..api import run", "cli must not import api"),
])
def test_a_forbidden_import_is_caught(mod, line, expect):
    """The checker itself: adding one forbidden import (or a function-local cycle) to the real tree fails."""
    src = module_sources()
    src[mod] = src[mod] + "\n" + line + "\n"
    found = violations(src)
    assert any(expect in v for v in found), found


def test_the_cache_module_controllers_may_import_holds_no_numerics():
    """``vehiclemodel.jitcache``, the one exception to "controllers imports no vehiclemodel", imports only the
    standard library and numba/numpy (for their versions and numba's config): no plant code."""
    import sys

    src = (REPO / "vehiclemodel" / "jitcache.py").read_text()
    heads = {i.split(".")[0] for i in imports_of("vehiclemodel.jitcache", src, False, set())}
    assert heads and heads <= set(sys.stdlib_module_names) | {"numba", "numpy", "__future__"}, heads
