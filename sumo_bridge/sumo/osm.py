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

netconvert's warnings (ways of unknown road types dropped, with the tunnels and bridges on them; speeds
reduced at tight turns; ...) are kept next to the cached net (``<net>.warnings.txt``), summarised in one
line by :func:`summarise_warnings` (count and kinds) and listed in full on request (``--verbose``).
"""

from __future__ import annotations

import hashlib
import os
import re
import subprocess
from collections import Counter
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
           "--output-file", str(out_file)]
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


def warnings_path(net_file: Path) -> Path:
    """Where the netconvert warnings of an imported net are kept."""
    return Path(str(net_file) + ".warnings.txt")


_TOTAL = re.compile(r"^(\d+) total messages of type: (.*)$")


def _kind(message: str) -> str:
    """A warning's kind: its text with quoted names and numbers replaced by %."""
    k = re.sub(r"'[^']*'", "'%'", message)
    return re.sub(r"-?\d+(\.\d+)?", "%", k)


def parse_warnings(text: str) -> list[str]:
    """The warning messages of netconvert's output (without the ``Warning: `` prefix)."""
    return [ln.strip()[len("Warning:"):].strip() for ln in text.splitlines() if ln.strip().startswith("Warning:")]


def warning_counts(messages: list[str]) -> Counter:
    """{kind: count}. netconvert prints the first few messages of a kind and then ``N total messages of
    type: PATTERN``; that total replaces the messages it covers."""
    counts: Counter = Counter()
    shown: list[tuple[str, str]] = []
    for m in messages:
        t = _TOTAL.match(m)
        if t:
            pat = re.compile("^" + ".*?".join(re.escape(x) for x in t.group(2).split("%")) + "$")
            for km, k in [x for x in shown if pat.match(x[0])]:
                counts[k] -= 1
                shown.remove((km, k))
            counts[_kind(t.group(2))] += int(t.group(1))
        else:
            k = _kind(m)
            counts[k] += 1
            shown.append((m, k))
    return Counter({k: c for k, c in counts.items() if c > 0})


def summarise_warnings(messages: list[str], max_kinds: int = 3, width: int = 60) -> str:
    """One line: how many import warnings (netconvert's and :func:`unknown_type_ways`) of how many kinds,
    the commonest kinds ("" if none)."""
    counts = warning_counts(messages)
    if not counts:
        return ""
    n = sum(counts.values())
    top = ", ".join(f"{c} x {k if len(k) <= width else k[:width - 3] + '...'}" for k, c in counts.most_common(max_kinds))
    more = f", {len(counts) - max_kinds} more kinds" if len(counts) > max_kinds else ""
    return (f"OSM import: {n} warning{'s' * (n != 1)} of {len(counts)} kind{'s' * (len(counts) != 1)} ({top}{more}), "
            "--verbose lists them")


def known_road_types() -> set[str]:
    """The ``highway.*`` type ids of the import's type maps (compound ids by their first part)."""
    import xml.etree.ElementTree as ET

    out = set()
    for t in TYPE_MAPS:
        try:
            root = ET.parse(sumo_home() / "data" / "typemap" / t).getroot()
        except (OSError, ET.ParseError):  # pragma: no cover
            continue
        out.update(el.attrib["id"].split("|")[0] for el in root.iter("type") if "id" in el.attrib)
    return out


def unknown_type_ways(osm_file: Path) -> list[str]:
    """One message per ``highway`` way of a type the type maps do not know: netconvert drops them without
    a word, and a tunnel or bridge on such a way goes with them."""
    import xml.etree.ElementTree as ET

    known = known_road_types()
    out = []
    try:
        for _ev, el in ET.iterparse(str(osm_file)):
            if el.tag == "way":
                tags = {t.attrib.get("k"): t.attrib.get("v", "") for t in el.iter("tag")}
                hw = tags.get("highway")
                if hw and f"highway.{hw}" not in known and tags.get("area") != "yes":
                    what = " (a tunnel)" if tags.get("tunnel", "no") != "no" else \
                        " (a bridge)" if tags.get("bridge", "no") != "no" else ""
                    out.append(f"way '{el.attrib.get('id', '?')}' of unknown road type 'highway={hw}' dropped{what}")
                el.clear()
            elif el.tag in ("node", "relation"):
                el.clear()
    except (ET.ParseError, OSError):  # netconvert has read it; a partial list is still a list
        pass
    return out


def import_warnings(net_file: Path) -> list[str]:
    """The netconvert warnings kept with an imported net ([] if none were kept)."""
    try:
        return [ln for ln in warnings_path(net_file).read_text().splitlines() if ln.strip()]
    except OSError:
        return []


def import_osm(osm_file: str | Path, lefthand: bool = False, force: bool = False) -> Path:
    """Path of the SUMO network imported from ``osm_file`` (imported on first use, then cached with its
    netconvert warnings, :func:`import_warnings`)."""
    osm_file = Path(osm_file)
    if not osm_file.is_file():
        raise UserError(f"OSM file {osm_file} does not exist")
    if osm_file.stat().st_size == 0:
        raise UserError(f"OSM file {osm_file} is empty")
    out = cached_net_path(osm_file, lefthand)
    if out.is_file() and out.stat().st_size > 0 and warnings_path(out).is_file() and not force:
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
        msgs = [ln.strip() for ln in (proc.stderr or proc.stdout or "").splitlines()
                if ln.strip() and not ln.strip().startswith("Warning:")]
        err = next((m for m in msgs if m.lower().startswith("error")), msgs[0] if msgs else "no output")
        err = err.split(":", 1)[1].strip() if err.lower().startswith("error:") else err
        raise UserError(f"OSM file {osm_file} could not be imported by netconvert: {err}")
    wtmp = warnings_path(tmp)
    msgs = parse_warnings((proc.stderr or "") + "\n" + (proc.stdout or "")) + unknown_type_ways(osm_file)
    wtmp.write_text("".join(m + "\n" for m in msgs))
    os.replace(tmp, out)
    os.replace(wtmp, warnings_path(out))
    return out


__all__ = ["import_osm", "cached_net_path", "import_args", "sumo_home", "TYPE_MAPS", "OSM_OPTIONS",
           "import_warnings", "summarise_warnings", "parse_warnings", "warning_counts", "warnings_path"]
