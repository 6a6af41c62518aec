"""Where the data the package ships lives, and where commands write by default.

The network catalogue (``<name>/network.toml`` and its net files), the study specs (``studies/*.toml``)
and the example scenarios (``scenarios/*.toml``) live in the repository's top-level ``networks/`` folder.
The wheel ships that folder as the package ``sumo_bridge.networks`` (``pyproject.toml``: the setuptools
``package-dir`` entry ``"sumo_bridge.networks" = "networks"`` with its package data), so an installed
package reads it through :mod:`importlib.resources` and needs no checkout.

Resolution order of :func:`networks_dir`:

1. a source checkout: this module's package sits beside ``networks/`` and ``pyproject.toml`` (a checkout
   put on ``sys.path`` with ``PYTHONPATH``, or an editable install). The checkout's own folder wins, so
   code from one checkout never reads another checkout's catalogue through an editable install's
   import hook;
2. otherwise (a wheel, ``pip install .``): ``importlib.resources.files("sumo_bridge.networks")``.

Outputs: every command writes under the current folder unless ``--out`` says otherwise,
``./lateral-study-out/<command>/...`` (:func:`default_out`; git-ignored in the repository), never into the
package or the checkout's committed ``results/``.

Imports nothing from ``sumo_bridge`` but ``errors``; any module may import it.
"""

from __future__ import annotations

import functools
from pathlib import Path

from .errors import UserError

OUT_ROOT = "lateral-study-out"
"""The default output folder, relative to the current folder."""


def checkout_root() -> Path | None:
    """The source checkout this package runs from (the folder holding ``pyproject.toml``, ``networks/`` and
    ``sumo_bridge/``), or None for an installed package."""
    root = Path(__file__).resolve().parent.parent
    if (root / "pyproject.toml").is_file() and (root / "networks" / "__init__.py").is_file():
        return root
    return None


@functools.cache
def networks_dir() -> Path:
    """The folder of the shipped network catalogue, study specs and example scenarios."""
    root = checkout_root()
    if root is not None:
        return root / "networks"
    from importlib.resources import files

    try:
        return Path(str(files("sumo_bridge.networks")))
    except ModuleNotFoundError:  # pragma: no cover - a broken install
        raise UserError("the network catalogue (package sumo_bridge.networks) is not installed; "
                        "reinstall lateral-study") from None


@functools.cache
def docs_dir() -> Path:
    """The folder of the documentation (``model.md``, ``api.md``, ...): the checkout's ``docs/``, or the
    installed package ``sumo_bridge.docs`` (the wheel ships it)."""
    root = checkout_root()
    if root is not None:
        return root / "docs"
    from importlib.resources import files

    try:
        return Path(str(files("sumo_bridge.docs")))
    except ModuleNotFoundError:  # pragma: no cover - a broken install
        raise UserError("the documentation (package sumo_bridge.docs) is not installed; reinstall lateral-study") from None


def studies_dir() -> Path:
    """The shipped study specs (``batch traffic_density`` finds ``traffic_density.toml`` here)."""
    return networks_dir() / "studies"


def scenarios_dir() -> Path:
    """The shipped example scenarios (``run --scenario example``)."""
    return networks_dir() / "scenarios"


def shipped(kind: str) -> dict[str, Path]:
    """{name: path} of the shipped ``"studies"`` or ``"scenarios"`` TOML files, sorted by name."""
    folder = {"studies": studies_dir(), "scenarios": scenarios_dir()}[kind]
    return {p.stem: p for p in sorted(folder.glob("*.toml"))} if folder.is_dir() else {}


def resolve_toml(arg: str | Path, kind: str) -> Path:
    """A TOML file given on the command line: a path if it exists (or looks like one), else the name of a
    shipped file of ``kind`` (``"studies"`` or ``"scenarios"``); otherwise the path itself, so that the
    reader reports it missing."""
    p = Path(arg)
    if p.exists() or p.suffix or len(p.parts) > 1:
        return p
    return shipped(kind).get(str(arg), p)


def default_out(*parts: str) -> Path:
    """``./lateral-study-out/<parts...>`` under the current folder."""
    return Path.cwd() / OUT_ROOT / Path(*parts)


PROBE_PREFIX = ".write_probe."


def is_empty_dir(folder: Path) -> bool:
    """True for a folder with nothing in it (another command's write probe does not count)."""
    return not any(not p.name.startswith(PROBE_PREFIX) for p in Path(folder).iterdir())


def check_out_dir(out: Path, refuse_nonempty: bool = False, hint: str = "pass --overwrite to replace it") -> Path:
    """Create the output folder ``out`` if needed and check that it can be written; UserError (one line)
    if it is a file, cannot be created or written, or (``refuse_nonempty``) already holds something, with
    ``hint`` saying how to go on."""
    import os
    import tempfile

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UserError(f"output folder {out} is an existing file, not a folder")
    if refuse_nonempty and out.is_dir() and not is_empty_dir(out):
        first = sorted(p.name for p in out.iterdir() if not p.name.startswith(PROBE_PREFIX))
        raise UserError(f"output folder {out} is not empty (it holds {', '.join(first[:3])}"
                        f"{', ...' if len(first) > 3 else ''}); {hint}, or choose another --out")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create output folder {out}: {exc.strerror or exc}") from None
    try:  # a probe file of its own: two commands may check the same folder at once
        fd, probe = tempfile.mkstemp(prefix=PROBE_PREFIX, dir=out)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise UserError(f"output folder {out} is not writable: {exc.strerror or exc}") from None
    return out
