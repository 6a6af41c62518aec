"""Every public function and class of ``controllers/``, ``vehiclemodel/`` and the Python API has a docstring
(numpydoc style, with units; a law's step function states its equation)."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("controllers", "vehiclemodel")
API_MODULES = ("sumo_bridge/api.py",)

def _public_defs(path: Path):
    """(qualified name, node) of every public module-level function and class and every public method of
    a public class in the file."""
    tree = ast.parse(path.read_text())
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and not node.name.startswith("_"):
            yield node.name, node
            if isinstance(node, ast.ClassDef):
                for sub in node.body:
                    if isinstance(sub, (ast.FunctionDef, ast.AsyncFunctionDef)) and not sub.name.startswith("_"):
                        yield f"{node.name}.{sub.name}", sub


def _files():
    for pkg in PACKAGES:
        yield from sorted((REPO / pkg).rglob("*.py"))
    for rel in API_MODULES:
        yield REPO / rel


def test_every_public_function_and_class_has_a_docstring():
    missing = []
    for f in _files():
        rel = f.relative_to(REPO).as_posix()
        for name, node in _public_defs(f):
            key = f"{rel}::{name}"
            if not ast.get_docstring(node):
                missing.append(key)
    assert not missing, f"{len(missing)} public definitions without a docstring:\n" + "\n".join(missing)


def test_the_python_api_exports_are_documented():
    """Every export of ``sumo_bridge`` and the public methods of the API's own classes (the Scenario's are
    the scenario module's)."""
    import sumo_bridge

    for name in sumo_bridge.__all__:
        obj = getattr(sumo_bridge, name)
        if not callable(obj):  # __version__
            continue
        assert inspect.getdoc(obj), name
        if inspect.isclass(obj) and obj.__module__ == "sumo_bridge.api":
            for meth, fn in vars(obj).items():
                if not meth.startswith("_") and (inspect.isfunction(fn) or isinstance(fn, property)):
                    assert inspect.getdoc(fn), f"{name}.{meth}"


@pytest.mark.parametrize("name", sorted(__import__("controllers.registry", fromlist=["_"]).CONTROLLERS))
def test_every_law_step_states_its_command(name):
    """The compiled step of every registered law documents what it returns: the steering command
    ``delta`` as an equation, with its unit."""
    from controllers.registry import get

    doc = inspect.getdoc(get(name).step.py_func) or ""
    assert "delta" in doc and "=" in doc and "[rad]" in doc, (name, doc)
