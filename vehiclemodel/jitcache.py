"""Where lateral-study keeps what it computes once: numba's compiled functions and the reference paths.

Standard library only (numba is imported when it is configured). It lives in ``vehiclemodel`` but holds no
numerics: it is the one module of ``vehiclemodel`` that ``controllers`` may import (tests/test_layering.py),
because both packages' compiled functions must share one keyed cache; ``sumo_bridge`` uses it too.

**The user cache dir** (:func:`user_cache_dir`): ``$LATERAL_STUDY_CACHE_DIR`` if set, else
``$XDG_CACHE_HOME/lateral-study``, else ``~/.cache/lateral-study``; if that is not writable (a read-only
home), ``<tempdir>/lateral-study-<uid>``; None if nothing is writable (then nothing is cached on disk).

**numba's file cache, keyed on the sources** (:func:`configure_numba`). numba checks a cached function
against its *own* source file only, but our compiled functions read layouts from other modules
(``vehiclemodel.dynamics.X``/``P``, ``controllers.base.Obs``/``Nom``/``Diag``,
``sumo_bridge.sim.results.Col``, ...): after an edit of such a layout numba would load machine code with
the old indices. So the cache lives in ``<base>/<key>``, where ``key`` hashes every ``.py`` file of the
packages that hold compiled code (:data:`JIT_ROOTS`) with the numba, numpy and Python versions; an edit
anywhere there starts a fresh directory, and a stale entry is never looked at. ``<base>`` is
``$NUMBA_CACHE_DIR`` if the user set it, else ``<user cache dir>/numba``. Key directories unused for
:data:`PRUNE_AFTER_S` are removed. This must run before the first ``@njit(cache=True)`` decoration
(numba picks a function's cache location when it is decorated): the ``__init__`` of ``vehiclemodel`` and
``controllers`` call it, and it is idempotent.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
"""The folder that holds the three packages (the checkout, or site-packages)."""

JIT_ROOTS = ("vehiclemodel", "controllers", "sumo_bridge/sim")
"""Folders (relative to :data:`ROOT`) whose modules hold numba-compiled code or layouts it reads; a test
checks that no module outside them uses numba."""

PRUNE_AFTER_S = 14 * 86400.0
"""A key directory of the numba cache not used for this long (its mtime, touched by every process that
uses it) is deleted when a new key directory is created."""

_ENV_DIR = "LATERAL_STUDY_CACHE_DIR"

_state: dict = {}


def _writable_dir(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".probe.", dir=path)
        os.close(fd)
        os.unlink(probe)
        return True
    except OSError:
        return False


def user_cache_dir() -> Path | None:
    """The per-user cache folder (created), or None if no candidate is writable (see the module doc)."""
    env = os.environ.get(_ENV_DIR)
    if env in _state.get("user_dir", {}):
        return _state["user_dir"][env]
    if env:
        cands = [Path(env)]
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        home = Path(xdg) if xdg else Path.home() / ".cache"
        uid = os.getuid() if hasattr(os, "getuid") else os.getpid()
        cands = [home / "lateral-study", Path(tempfile.gettempdir()) / f"lateral-study-{uid}"]
    found = next((c for c in cands if _writable_dir(c)), None)
    _state.setdefault("user_dir", {})[env] = found
    return found


def source_files(roots=JIT_ROOTS, base: Path = ROOT) -> list[Path]:
    """The ``.py`` files under ``roots`` (relative to ``base``), sorted; missing roots are skipped."""
    out = []
    for r in roots:
        for folder, dirs, files in os.walk(base / r):  # a missing root yields nothing
            dirs[:] = [d for d in dirs if d != "__pycache__"]  # not walked: byte code and numba's files
            out += [Path(folder) / f for f in files if f.endswith(".py")]
    return sorted(out)


def source_key(roots=JIT_ROOTS, base: Path = ROOT, extra: tuple = ()) -> str:
    """16 hex digits of sha256 over the relative path and bytes of every file of :func:`source_files`,
    and ``extra`` (e.g. library versions)."""
    h = hashlib.sha256()
    for item in extra:
        h.update(repr(item).encode())
        h.update(b"\0")
    for f in source_files(roots, base):
        h.update(f.relative_to(base).as_posix().encode())
        h.update(b"\0")
        h.update(f.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


def numba_key() -> str:
    """The key of the numba cache directory: :data:`JIT_ROOTS` sources, numba, numpy and Python versions."""
    if "numba_key" not in _state:
        import numba
        import numpy

        _state["numba_key"] = source_key(extra=("numba", numba.__version__, "numpy", numpy.__version__,
                                                "python", sys.version, sys.platform))
    return _state["numba_key"]


def numba_cache_dir() -> Path | None:
    """``<base>/<numba_key()>`` (see the module doc), created; None if no writable base exists."""
    if "numba_dir" in _state:
        return _state["numba_dir"]
    user_base = os.environ.get("NUMBA_CACHE_DIR", "")
    if user_base:
        base = Path(user_base)
    else:
        ucd = user_cache_dir()
        base = ucd / "numba" if ucd is not None else None
    d = None
    if base is not None:
        d = base / numba_key()
        fresh = not d.exists()
        if not _writable_dir(d):
            d = None
        else:
            try:
                os.utime(d)  # in use: not pruned
            except OSError:
                pass
            if fresh:
                _prune(base, keep=d)
    _state["numba_dir"] = d
    return d


def _prune(base: Path, keep: Path) -> None:
    now = time.time()
    try:
        entries = list(base.iterdir())
    except OSError:
        return
    for e in entries:
        try:
            if e.is_dir() and e != keep and now - e.stat().st_mtime > PRUNE_AFTER_S:
                shutil.rmtree(e, ignore_errors=True)
        except OSError:
            pass


def configure_numba() -> Path | None:
    """Point numba's file cache at :func:`numba_cache_dir` (idempotent; call before decorating).

    Sets ``numba.config.CACHE_DIR`` only (not the environment: child processes configure themselves). If
    no writable directory exists, numba keeps its default locations."""
    d = numba_cache_dir()
    if d is not None:
        from numba.core import config

        config.CACHE_DIR = str(d)
    return d


__all__ = ["user_cache_dir", "source_key", "source_files", "numba_key", "numba_cache_dir", "configure_numba",
           "JIT_ROOTS"]
