"""SUMO networks: the catalogue, networks given by path, reading a net and its lane frictions.

A catalogue entry is a folder ``networks/<name>/`` with a ``network.toml``::

    name = "paper_track"; net = "paper_track.net.xml"; licence = "..."; source = "..."
    default_route = "main"
    [routes.main]
    edges = ["e000", "e001"]; start_s_m = 30.0; lane = 0; closed = false; laps = 1

``net`` is relative to the entry's folder, or names a file inside the installed eclipse-sumo wheel as
``"{SUMO_HOME}/tools/..."`` (or with the key ``net_from_wheel = "tools/..."``); ``osm`` / ``osm_from_wheel``
name the OpenStreetMap extract the net was built from. ``--network`` also takes a path to a ``.net.xml``,
``.net.xml.gz`` or ``.osm`` file (imported by :mod:`sumo_bridge.sumo.osm`). Routes are resolved (by
name, edge list or ``auto``) in :mod:`sumo_bridge.sumo.road`; ``auto`` is :mod:`sumo_bridge.sumo.autoroute`;
a route's geometry and reference path are :mod:`sumo_bridge.sumo.geometry`.

A catalogue entry may ship named friction profiles, one value per SUMO lane, that a scenario selects
with ``mu_profile = "NAME"``::

    [mu_profiles.paper-cos]
    description = "..."
    lanes = { "e000_0" = 0.9993, ... }
"""

from __future__ import annotations

import dataclasses
import gzip
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import sumolib

from ..errors import UserError, did_you_mean
from ..package_data import networks_dir
from .osm import cached_net_path, import_osm, import_warnings, summarise_warnings, sumo_home

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

NETWORKS_DIR = networks_dir()  # the checkout's networks/, or the installed package sumo_bridge.networks


@dataclass(frozen=True)
class RouteSpec:
    """A named ego route of a network: its edges, where the ego starts (``start_s_m`` [m] along the
    reference path), the preferred lane index, and for a circuit (``closed``) the laps driven."""

    name: str
    edges: tuple[str, ...]
    start_s_m: float = 10.0
    lane: int = 0
    laps: int = 1
    closed: bool = False  # a circuit: the last edge connects back to the first; driven for ``laps`` laps
    note: str = ""


@dataclass(frozen=True)
class NetworkEntry:
    """A network: its net file, licence and source, named routes, the smoothing tolerance policy of its
    reference paths (``path_tol_m``, ``min_radius_m``, ``max_tol_m`` [m]) and friction profiles."""

    name: str
    net_file: Path
    description: str = ""
    licence: str = ""
    source: str = ""
    default_route: str = ""
    routes: dict = field(default_factory=dict)
    path_tol_m: float = 0.05  # default smoothing tolerance of the reference path to the lane centre
    # with the network's own tolerance, relax it (up to max_tol_m) where the tightest smoothed radius
    # would otherwise be below min_radius_m (sparse OSM corners); None = the tolerance is binding
    min_radius_m: float | None = None
    max_tol_m: float | None = None
    osm_file: Path | None = None
    kind: str = "catalogue"  # catalogue | catalogue-osm (an .osm imported on first use) | net | osm
    # named friction profiles: {name: {lane id: mu}}, from the entry's [mu_profiles.NAME] tables
    mu_profiles: dict = field(default_factory=dict)
    # an OSM import's netconvert warnings (osm.import_warnings), all of them
    import_warnings: tuple[str, ...] = ()
    # a SUMO configuration shipped with the entry (its net and demand: --sumocfg NAME), from ``sumocfg``
    sumocfg: Path | None = None

    @property
    def warnings_summary(self) -> str:
        """The import warnings in one line ("" if none)."""
        return summarise_warnings(list(self.import_warnings))


def _wheel_path(rel: str) -> Path:
    return (sumo_home() / rel).resolve()


def _entry_file(toml_path: Path, doc: dict, key: str) -> Path | None:
    if f"{key}_from_wheel" in doc:
        return _wheel_path(doc[f"{key}_from_wheel"])
    if key not in doc:
        return None
    val = str(doc[key])
    if "{SUMO_HOME}" in val:
        return Path(val.replace("{SUMO_HOME}", str(sumo_home()))).resolve()
    return (toml_path.parent / val).resolve()


def load_entry(toml_path: Path) -> NetworkEntry:
    """A catalogue entry from its ``network.toml``.

    Parameters
    ----------
    toml_path : Path
        The entry's ``network.toml``.

    Returns
    -------
    NetworkEntry
        Paths in it resolved against its folder (or the eclipse-sumo wheel).

    Raises
    ------
    UserError
        If it cannot be read or lacks a field it needs.
    """
    try:
        doc = tomllib.loads(toml_path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise UserError(f"{toml_path}: cannot read network catalogue entry: {exc}") from None
    routes = {}
    try:
        for rname, r in doc.get("routes", {}).items():
            routes[rname] = RouteSpec(rname, tuple(r["edges"]), float(r.get("start_s_m", 10.0)),
                                      int(r.get("lane", 0)), int(r.get("laps", 1)), bool(r.get("closed", False)),
                                      str(r.get("note", "")))
        net_file = _entry_file(toml_path, doc, "net")
        osm_only = net_file is None and "osm" in doc  # an extract imported on first use (resolve_network)
        if osm_only:
            net_file = cached_net_path(_entry_file(toml_path, doc, "osm"))
        if net_file is None:
            raise KeyError("net")
        return NetworkEntry(
            name=doc.get("name", toml_path.parent.name),
            net_file=net_file,
            description=doc.get("description", ""),
            licence=doc.get("licence", ""),
            source=doc.get("source", ""),
            default_route=doc.get("default_route", next(iter(routes), "")),
            routes=routes,
            path_tol_m=float(doc.get("path_tol_m", 0.05)),
            min_radius_m=float(doc["min_radius_m"]) if "min_radius_m" in doc else None,
            max_tol_m=float(doc["max_tol_m"]) if "max_tol_m" in doc else None,
            osm_file=_entry_file(toml_path, doc, "osm"),
            mu_profiles={str(k): {str(lid): float(v) for lid, v in t["lanes"].items()}
                         for k, t in doc.get("mu_profiles", {}).items()},
            sumocfg=_entry_file(toml_path, doc, "sumocfg"),
            kind="catalogue-osm" if osm_only else "catalogue",
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise UserError(f"{toml_path}: bad network catalogue entry ({type(exc).__name__}: {exc})") from None


# tolerance for networks given by path: 0.2 m to the lane centre, relaxed up to 1 m where a sparse OSM
# corner would otherwise leave a radius under 8 m (about 3 wheelbases; a tighter one needs more steering
# than the 0.5 rad the configurations allow once the controller's margin is counted)
FILE_NET_TOL_M = 0.2
FILE_NET_MAX_TOL_M = 1.0
FILE_NET_MIN_RADIUS_M = 8.0


def catalogue() -> dict[str, NetworkEntry]:
    """All catalogue networks shipped in ``networks/``.

    Returns
    -------
    dict of str to NetworkEntry
        By name, in folder order.
    """
    out = {}
    if NETWORKS_DIR.is_dir():
        for t in sorted(NETWORKS_DIR.glob("*/network.toml")):
            e = load_entry(t)
            out[e.name] = e
    return out


def resolve_network(name_or_path: str) -> NetworkEntry:
    """The network of ``--network``: a catalogue name, or a path to a ``.net.xml``/``.net.xml.gz`` or
    ``.osm`` file (imported with netconvert; a path gets the FILE_NET_* tolerance policy).

    Parameters
    ----------
    name_or_path : str
        Catalogue name or file path.

    Returns
    -------
    NetworkEntry
        The entry.

    Raises
    ------
    UserError
        An unknown name, a missing or empty file, or a configuration or demand file.
    """
    cat = catalogue()
    if name_or_path in cat:
        e = cat[name_or_path]
        if e.kind == "catalogue-osm":
            net = import_osm(e.osm_file)
            return dataclasses.replace(e, net_file=net, import_warnings=tuple(import_warnings(net)))
        if not e.net_file.is_file():
            raise UserError(f"network {e.name}: its net file {e.net_file} does not exist")
        return e
    p = Path(name_or_path).expanduser()
    name = p.name.lower()
    is_osm = name.endswith((".osm", ".osm.xml"))
    if is_osm or name.endswith((".xml", ".gz", ".sumocfg")) or p.exists() or "/" in name_or_path:
        refuse_non_network(p)  # a .sumocfg or a demand file: say which option takes it
        if not p.is_file():
            raise UserError(f"{'OSM' if is_osm else 'network'} file {p} does not exist")
        if p.stat().st_size == 0:
            raise UserError(f"{'OSM' if is_osm else 'network'} file {p} is empty")
        kw = dict(path_tol_m=FILE_NET_TOL_M, max_tol_m=FILE_NET_MAX_TOL_M, min_radius_m=FILE_NET_MIN_RADIUS_M)
        if is_osm:
            net = import_osm(p)
            return NetworkEntry(name=p.name.split(".")[0], net_file=net, osm_file=p.resolve(), kind="osm",
                                source=f"imported from {p} by netconvert", licence="as the OSM extract's",
                                import_warnings=tuple(import_warnings(net)), **kw)
        return NetworkEntry(name=p.name.split(".")[0], net_file=p.resolve(), kind="net", **kw)
    raise UserError(f"unknown network {name_or_path!r}{did_you_mean(name_or_path, cat)}; catalogue: "
                    f"{', '.join(cat) or '(empty)'}; "
                    "or give a path to a .net.xml, .net.xml.gz or .osm file")


CONFIG_ROOTS = ("configuration", "sumoConfiguration")
"""Root elements of a SUMO configuration file (sumo writes ``<configuration>``; older files and libsumo
write ``<sumoConfiguration>`` / ``<libsumoConfiguration>``)."""

DEMAND_ROOTS = ("routes", "additional")
"""Root elements of a route file and of an additional file (vehicle types, calibrators, detectors, ...)."""


def xml_root_tag(path: Path) -> str:
    """The root element's tag of an XML file.

    Parameters
    ----------
    path : Path
        The file (``.gz`` is read compressed).

    Returns
    -------
    str
        The tag, or "" if it is not XML or cannot be read.
    """
    try:
        opener = gzip.open if str(path).endswith(".gz") else open
        with opener(path, "rb") as fh:
            for _ev, el in ET.iterparse(fh, events=("start",)):
                return el.tag
    except (ET.ParseError, OSError, EOFError):
        return ""
    return ""


def refuse_non_network(path: Path) -> None:
    """A UserError naming the right option if ``path`` is a SUMO configuration or a demand file rather than
    a network (called before a file given to ``--network`` is read as one).

    Parameters
    ----------
    path : Path
        The file given to ``--network``.

    Raises
    ------
    UserError
        If it is a ``.sumocfg``, a route file or an additional file (by name or root element).
    """
    name = path.name.lower()
    tag = xml_root_tag(path) if path.is_file() else ""
    if name.endswith(".sumocfg") or tag in CONFIG_ROOTS or tag.endswith("Configuration"):
        raise UserError(f"{path} is a SUMO configuration, not a network: pass it as --sumocfg {path} "
                        "(sumocfg = ... in a scenario file); it names its own net and demand")
    if name.endswith((".rou.xml", ".rou.alt.xml", ".trips.xml", ".flows.xml")) or tag == "routes":
        raise UserError(f"{path} is a route (demand) file, not a network: pass it as --routes {path} beside "
                        "--network NET (routes = ... in a scenario file)")
    if name.endswith((".add.xml", ".vtype.xml", ".vtypes.xml")) or tag == "additional":
        raise UserError(f"{path} is an additional file (vehicle types, calibrators, ...), not a network: pass "
                        f"it as --additional {path} beside --network NET (additional = ... in a scenario file)")


_NET_CACHE: dict = {}


def read_net(net_file: Path):
    """The sumolib network with internal lanes (the last one read is kept in memory).

    Parameters
    ----------
    net_file : Path
        A ``.net.xml`` or ``.net.xml.gz``.

    Returns
    -------
    sumolib.net.Net
        The network.

    Raises
    ------
    UserError
        A missing, malformed or empty file.
    """
    key = (str(net_file), Path(net_file).stat().st_mtime_ns if Path(net_file).exists() else 0)
    if key in _NET_CACHE:
        return _NET_CACHE[key]
    if not Path(net_file).is_file():
        raise UserError(f"network file {net_file} does not exist")
    try:
        net = sumolib.net.readNet(str(net_file), withInternal=True)
        if not net.getEdges(withInternal=False):
            raise ValueError("it has no edges")
        _NET_CACHE.clear()
        _NET_CACHE[key] = net
        return net
    except Exception as exc:
        raise UserError(f"network file {net_file} is not a readable SUMO network: "
                        f"{str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__}") from None


def lane_frictions(net_file: Path) -> dict[str, float]:
    """Lane ``friction`` attributes of a .net.xml (sumolib does not read them).

    Parameters
    ----------
    net_file : Path
        The net.

    Returns
    -------
    dict of str to float
        Friction coefficient [-] by lane id, only for the lanes that state one (the default is 1).
    """
    out: dict[str, float] = {}
    try:
        opener = gzip.open if str(net_file).endswith(".gz") else open
        with opener(net_file, "rb") as fh:
            for _ev, el in ET.iterparse(fh):
                if el.tag == "lane" and "friction" in el.attrib:
                    out[el.attrib["id"]] = float(el.attrib["friction"])
                el.clear()
    except (ET.ParseError, OSError, ValueError) as exc:
        raise UserError(f"network file {net_file} is malformed: {exc}") from None
    return out


__all__ = [
    "NETWORKS_DIR", "RouteSpec", "NetworkEntry", "catalogue", "resolve_network", "read_net", "lane_frictions",
    "load_entry", "refuse_non_network", "xml_root_tag", "CONFIG_ROOTS", "DEMAND_ROOTS", "FILE_NET_MIN_RADIUS_M",
]
