"""Import an OpenStreetMap extract with the wheel's netconvert, cached by content hash.

The options are the ones SUMO's OSM import page recommends (sumo-coupling.md 3.8)::

    netconvert --osm-files map.osm --type-files osmNetconvert.typ.xml,osmNetconvertUrbanDe.typ.xml
               --geometry.remove --ramps.guess --junctions.join --tls.guess-signals --tls.discard-simple
               --tls.join --tls.default-type actuated --output.original-names

``--type-files`` *replaces* netconvert's built-in OSM type map, so both maps from
``<SUMO_HOME>/data/typemap/`` are loaded together. Only edges a road vehicle may use are kept
(``--keep-edges.by-vclass passenger,vip``); isolated edges are kept (a one-road extract is
isolated); ``--lefthand`` on request.

The result ``<stem>.<sha256[:16]>.net.xml`` lives next to the input (or, if that folder is not writable,
in ``$XDG_CACHE_HOME/lateral-study/osm`` or ``~/.cache/lateral-study/osm``). The hash covers the .osm
bytes, the option list and the SUMO version, so editing the extract or upgrading SUMO re-imports it.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import tempfile
from pathlib import Path

from ..errors import UserError
from .netconvert import run_netconvert

TYPE_MAPS = ("osmNetconvert.typ.xml", "osmNetconvertUrbanDe.typ.xml")
OSM_OPTIONS = (
    "--geometry.remove", "true",
    "--ramps.guess", "true",
    "--junctions.join", "true",
    "--tls.guess-signals", "true",
    "--tls.discard-simple", "true",
    "--tls.join", "true",
    "--tls.default-type", "actuated",
    "--output.original-names", "true",
    "--keep-edges.by-vclass", "passenger,vip",
    "--proj.utm", "true",
)


def sumo_home() -> Path:
    import sumo  # the eclipse-sumo wheel

    return Path(sumo.SUMO_HOME)


def user_cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "lateral-study" / "osm"


def _writable(folder: Path) -> bool:
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".probe", delete=True):
            return True
    except OSError:
        return False


def import_args(osm_file: Path, out_file: Path, lefthand: bool = False) -> list[str]:
    """netconvert's arguments for the import of ``osm_file`` into ``out_file``."""
    tm = sumo_home() / "data" / "typemap"
    types = ",".join(str(tm / t) for t in TYPE_MAPS)
    cmd = ["--osm-files", str(osm_file), "--type-files", types, *OSM_OPTIONS,
           "--output-file", str(out_file), "--no-warnings", "true"]
    if lefthand:
        cmd += ["--lefthand", "true"]
    return cmd


def _sumo_version() -> str:
    try:
        from importlib.metadata import version

        return version("eclipse-sumo")
    except Exception:  # pragma: no cover
        return "unknown"


def cached_net_path(osm_file: Path, lefthand: bool = False) -> Path:
    """Where the import of ``osm_file`` is (or will be) cached; does not run netconvert."""
    h = hashlib.sha256()
    try:
        with open(osm_file, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
    except OSError as exc:
        raise UserError(f"cannot read OSM file {osm_file}: {exc.strerror or exc}") from None
    h.update(repr((OSM_OPTIONS, TYPE_MAPS, lefthand, _sumo_version())).encode())
    stem = osm_file.name[:-len(".osm")] if osm_file.name.endswith(".osm") else osm_file.stem
    name = f"{stem}.{h.hexdigest()[:16]}.net.xml"
    folder = osm_file.resolve().parent
    if not _writable(folder):
        folder = user_cache_dir()
    return folder / name


def import_osm(osm_file: str | Path, lefthand: bool = False, force: bool = False) -> Path:
    """Path of the SUMO network imported from ``osm_file`` (imported on first use, then cached)."""
    osm_file = Path(osm_file)
    if not osm_file.is_file():
        raise UserError(f"OSM file {osm_file} does not exist")
    if osm_file.stat().st_size == 0:
        raise UserError(f"OSM file {osm_file} is empty")
    out = cached_net_path(osm_file, lefthand)
    if out.is_file() and out.stat().st_size > 0 and not force:
        return out
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create the OSM import cache folder {out.parent}: {exc.strerror or exc}") from None
    tmp = out.with_name(out.name + f".tmp{os.getpid()}")
    try:
        proc = run_netconvert(import_args(osm_file, tmp, lefthand))
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise UserError(f"netconvert could not import {osm_file}: {exc}") from None
    if proc.returncode != 0 or not tmp.is_file() or tmp.stat().st_size == 0:
        tmp.unlink(missing_ok=True)
        msgs = [ln.strip() for ln in (proc.stderr or proc.stdout or "").splitlines() if ln.strip()]
        err = next((m for m in msgs if m.lower().startswith("error")), msgs[0] if msgs else "no output")
        err = err.split(":", 1)[1].strip() if err.lower().startswith("error:") else err
        raise UserError(f"OSM file {osm_file} could not be imported by netconvert: {err}")
    os.replace(tmp, out)
    return out


__all__ = ["import_osm", "cached_net_path", "import_args", "sumo_home", "TYPE_MAPS", "OSM_OPTIONS"]
