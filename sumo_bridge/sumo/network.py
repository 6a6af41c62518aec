"""SUMO networks: the catalogue, routes, and the reference path built from lane shapes.

A catalogue entry is a folder ``networks/<name>/`` with a ``network.toml``::

    name = "paper_track"; net = "paper_track.net.xml"; licence = "..."; source = "..."
    default_route = "main"
    [routes.main]
    edges = ["e000", "e001"]; start_s_m = 30.0; lane = 0; closed = false; laps = 1

``net`` is relative to the entry's folder, or names a file inside the installed eclipse-sumo wheel as
``"{SUMO_HOME}/tools/..."`` (or with the key ``net_from_wheel = "tools/..."``); ``osm`` / ``osm_from_wheel``
name the OpenStreetMap extract the net was built from. ``--network`` also takes a path to a ``.net.xml``,
``.net.xml.gz`` or ``.osm`` file (imported by :mod:`sumo_bridge.sumo.osm`). Routes are resolved (by
name, edge list or ``auto``) in :mod:`sumo_bridge.sumo.road`; ``auto`` is :mod:`sumo_bridge.sumo.autoroute`.

A catalogue entry may ship named friction profiles, one value per SUMO lane, that a scenario selects
with ``mu_profile = "NAME"``::

    [mu_profiles.paper-cos]
    description = "..."
    lanes = { "e000_0" = 0.9993, ... }

The reference path of a route is the concatenation of the chosen lane of every route edge and the
internal junction ("via") lanes between them (sumolib ``withInternal=True``), smoothed by
:func:`vehiclemodel.path.build_path`.
"""

from __future__ import annotations

import dataclasses
import gzip
import math
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import sumolib

from vehiclemodel.path import PathCol, ReferencePath, arc_length_of_points, build_path, polyline_curvature_estimate

from ..errors import UserError
from ..package_data import networks_dir
from .osm import cached_net_path, import_osm, import_warnings, summarise_warnings, sumo_home

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

NETWORKS_DIR = networks_dir()  # the checkout's networks/, or the installed package sumo_bridge.networks


@dataclass(frozen=True)
class RouteSpec:
    name: str
    edges: tuple[str, ...]
    start_s_m: float = 10.0
    lane: int = 0
    laps: int = 1
    closed: bool = False  # a circuit: the last edge connects back to the first; driven for ``laps`` laps
    note: str = ""


@dataclass(frozen=True)
class NetworkEntry:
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
    """A catalogue entry from its ``network.toml`` (UserError if it cannot be read)."""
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
    """All catalogue networks shipped in ``networks/``."""
    out = {}
    if NETWORKS_DIR.is_dir():
        for t in sorted(NETWORKS_DIR.glob("*/network.toml")):
            e = load_entry(t)
            out[e.name] = e
    return out


def resolve_network(name_or_path: str) -> NetworkEntry:
    """A catalogue name, or a path to a ``.net.xml``/``.net.xml.gz`` or ``.osm`` file."""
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
    raise UserError(f"unknown network {name_or_path!r}; catalogue: {', '.join(cat) or '(empty)'}; "
                    "or give a path to a .net.xml, .net.xml.gz or .osm file")


CONFIG_ROOTS = ("configuration", "sumoConfiguration")
"""Root elements of a SUMO configuration file (sumo writes ``<configuration>``; older files and libsumo
write ``<sumoConfiguration>`` / ``<libsumoConfiguration>``)."""

DEMAND_ROOTS = ("routes", "additional")
"""Root elements of a route file and of an additional file (vehicle types, calibrators, detectors, ...)."""


def xml_root_tag(path: Path) -> str:
    """The root element's tag of an XML file ("" if it is not XML or cannot be read)."""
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
    a network (called before a file given to ``--network`` is read as one)."""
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
    """sumolib network with internal lanes; a malformed file is a UserError."""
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
    """Lane ``friction`` attributes of a .net.xml (sumolib does not read them); default 1."""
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


@dataclass
class RouteGeometry:
    """The raw lane-centre polyline of a route and, per vertex, the lane it belongs to."""

    xy: np.ndarray  # (n, 2) [m]
    lane_ids: list[str]  # per vertex
    lane_speed_mps: np.ndarray  # per vertex
    lane_width_m: np.ndarray  # per vertex
    edge_ids: list[str]  # per vertex (internal edges included)
    route_edges: tuple[str, ...]
    lanes_in_order: list[str]
    closed: bool = False
    laps: int = 1
    vclass: str = "passenger"


DRIVABLE_VCLASSES = ("passenger", "vip")
"""The vehicle classes the ego may drive as, in order of preference (race tracks such as the Spreewaldring
allow only ``vip``, a passenger car with privileges)."""

LANE_CHANGE_COST_M = 100.0
"""Lane sequence: the cost of one lane change inside an edge, in metres of connection shift (so a change
is taken only where no chain of connections exists)."""
START_LANE_COST_M = 0.5
"""... and per lane index between the first lane and the route's preferred ``lane`` (a tie-breaker)."""
LANE_CHANGE_MAX_M = 100.0
"""A lane change inside an edge blends the two lane centres over at most this length [m] (or 80 % of the
edge), centred on the edge."""


def _shift_m(conn) -> float:
    """How far a connection moves the vehicle sideways [m]: on a straight-ish connection (heading change
    < 30 degrees) the distance of the to-lane's start from the from-lane's end line; on a turn the lane
    index change times the to-lane's width (a turn keeps its lane rank)."""
    a = np.asarray([p[:2] for p in conn.getFromLane().getShape()], float)
    b = np.asarray([p[:2] for p in conn.getToLane().getShape()], float)
    ha, hb = a[-1] - a[-2], b[1] - b[0]
    na, nb = np.hypot(*ha), np.hypot(*hb)
    if na < 1e-9 or nb < 1e-9:
        return 0.0
    ha, hb = ha / na, hb / nb
    if float(ha @ hb) < math.cos(math.radians(30.0)):
        return abs(conn.getToLane().getIndex() - conn.getFromLane().getIndex()) * conn.getToLane().getWidth()
    d = b[0] - a[-1]
    return abs(float(ha[0] * d[1] - ha[1] * d[0]))


def _lane_connections(net, prev_edge, edge, vclass: str) -> list:
    """Lane connections prev_edge -> edge a ``vclass`` vehicle may use (connection and via lanes allowing
    it); turn-arounds only if there is nothing else."""
    out, turns = [], []
    for lane in prev_edge.getLanes():
        if not lane.allows(vclass):
            continue
        for conn in lane.getOutgoing():
            if conn.getTo() != edge or not conn.getToLane().allows(vclass) or not conn.allows(vclass):
                continue
            if not all(v.allows(vclass) for v in _via_lanes(net, conn)):
                continue
            (turns if conn.getDirection() == "t" else out).append(conn)
    return out or turns


def _via_lanes(net, conn) -> list:
    out = []
    via = conn.getViaLaneID()
    guard = 0
    while via and guard < 16:
        vl = net.getLane(via)
        out.append(vl)
        nxt = [c for c in vl.getOutgoing()]
        via = nxt[0].getViaLaneID() if nxt and nxt[0].getViaLaneID() else ""
        guard += 1
    return out


@dataclass(frozen=True)
class LaneStep:
    """One edge of a lane sequence: the lane the vehicle enters it on, the lane it leaves it on (the same
    unless a lane change is unavoidable), and the connection to the next edge (None on the last edge of an
    open route)."""

    entry: object  # sumolib Lane
    exit: object
    conn: object | None


def lane_sequence(net, edges, closed: bool, vclass: str, prefer_lane: int = 0) -> list[LaneStep] | None:
    """One consistent lane sequence along ``edges`` for a ``vclass`` vehicle (None if there is none).

    Every step is a lane of the edge that allows ``vclass``, joined to the next by one of SUMO's lane
    connections (from-lane, via lanes, to-lane: the vehicle's own path through the junction). Among all
    sequences (dynamic programming over the edges' lanes) it takes the least total cost: the sideways
    shift of each connection (:func:`_shift_m`, so it stays in its lane through a lane addition or
    drop), LANE_CHANGE_COST_M per lane change inside an edge (only where no chain of connections exists),
    START_LANE_COST_M per index between the first lane and ``prefer_lane``. A closed route's sequence
    also connects its last edge back to the lane it started on."""
    E = [net.getEdge(e) for e in edges]
    lanes = [[ln for ln in e.getLanes() if ln.allows(vclass)] for e in E]
    if any(not ls for ls in lanes):
        return None
    n = len(E)
    pairs = list(zip(range(n), range(1, n))) + ([(n - 1, 0)] if closed else [])
    conns = {i: _lane_connections(net, E[i], E[j], vclass) for i, j in pairs}
    if any(not c for c in conns.values()):
        return None
    shift = {id(c): _shift_m(c) for cs in conns.values() for c in cs}

    def change(a, b) -> float:
        return LANE_CHANGE_COST_M * abs(a.getIndex() - b.getIndex())

    best = None
    starts = lanes[0] if closed else [None]
    for s0 in starts:  # a circuit: one pass per first lane, closed back onto it
        # cost[x] = least cost to leave edge i on lane x; back[i][x] = (entry lane, previous exit, connection)
        first = [s0] if s0 is not None else lanes[0]
        cost, back = {}, [{}]
        for x in lanes[0]:
            c, e = min(((START_LANE_COST_M * abs(e.getIndex() - prefer_lane) + change(e, x), e) for e in first),
                       key=lambda t: (t[0], t[1].getIndex()))
            cost[x.getID()], back[0][x.getID()] = c, (e, None, None)
        for i in range(1, n):
            into: dict[str, tuple] = {}  # entry lane of edge i -> (cost, previous exit, connection)
            for conn in conns[i - 1]:
                y = conn.getFromLane()
                if y.getID() not in cost:
                    continue
                c = cost[y.getID()] + shift[id(conn)]
                e = conn.getToLane().getID()
                if e not in into or c < into[e][0] - 1e-12:
                    into[e] = (c, y, conn)
            new, bk = {}, {}
            for x in lanes[i]:
                opts = [(c + change(net.getLane(e), x), e, y, conn) for e, (c, y, conn) in into.items()]
                if not opts:
                    continue
                c, e, y, conn = min(opts, key=lambda t: (t[0], net.getLane(t[1]).getIndex()))
                new[x.getID()], bk[x.getID()] = c, (net.getLane(e), y, conn)
            if not new:
                break
            cost = new
            back.append(bk)
        if len(back) < n:
            continue
        if closed:
            ends = [(cost[c.getFromLane().getID()] + shift[id(c)], c) for c in conns[n - 1]
                    if c.getFromLane().getID() in cost and c.getToLane() is s0]
            if not ends:
                continue
            total, last_conn = min(ends, key=lambda t: (t[0], t[1].getFromLane().getIndex()))
            x_last = last_conn.getFromLane()
        else:
            total, x_last, last_conn = min(((c, net.getLane(x), None) for x, c in cost.items()),
                                           key=lambda t: (t[0], t[1].getIndex()))
        if best is None or total < best[0] - 1e-12:
            seq, x, conn = [], x_last, last_conn
            for i in range(n - 1, -1, -1):
                e, y, into_conn = back[i][x.getID()]
                seq.append(LaneStep(e, x, conn))
                x, conn = y, into_conn
            best = (total, seq[::-1])
    return None if best is None else best[1]


def _lane_change_shape(a, b, length_m: float) -> tuple[list, list]:
    """Points and their lane ids along one edge from lane ``a`` into lane ``b`` (same edge): both centres
    sampled at the same fractions of their length, blended with a smoothstep over at most
    LANE_CHANGE_MAX_M (80 % of the edge) in its middle."""
    pa = np.asarray([p[:2] for p in a.getShape()], float)
    pb = np.asarray([p[:2] for p in b.getShape()], float)
    ua, ub = arc_length_of_points(pa), arc_length_of_points(pb)
    m = max(int(math.ceil(length_m / 2.0)), 2) + 1
    f = np.linspace(0.0, 1.0, m)
    qa = np.c_[np.interp(f * ua[-1], ua, pa[:, 0]), np.interp(f * ua[-1], ua, pa[:, 1])]
    qb = np.c_[np.interp(f * ub[-1], ub, pb[:, 0]), np.interp(f * ub[-1], ub, pb[:, 1])]
    w_len = min(LANE_CHANGE_MAX_M, 0.8 * length_m) / max(length_m, 1e-9)
    t = np.clip((f - 0.5 + 0.5 * w_len) / max(w_len, 1e-9), 0.0, 1.0)
    w = t * t * (3.0 - 2.0 * t)
    q = (1.0 - w)[:, None] * qa + w[:, None] * qb
    ids = [a.getID() if fi < 0.5 else b.getID() for fi in f]
    return [tuple(p) for p in q], ids


def route_geometry(net, route: RouteSpec) -> RouteGeometry:
    """Concatenate lane and via-lane shapes along the route's lane sequence (:func:`lane_sequence`, for
    the first of DRIVABLE_VCLASSES that has one); errors name the offending edge.

    For a closed route the junction lanes from the last edge back to the first are appended, so the
    polyline closes on itself."""
    for i, eid in enumerate(route.edges):
        if not net.hasEdge(eid):
            raise UserError(f"route edge {eid!r} does not exist in the network")
        edge = net.getEdge(eid)
        if edge.getFunction() == "internal":
            raise UserError(f"route edge {eid!r} is an internal junction edge; list normal edges only")
        if i > 0 and edge not in net.getEdge(route.edges[i - 1]).getOutgoing():
            raise UserError(f"route does not connect: no connection from edge {route.edges[i - 1]!r} "
                            f"to edge {eid!r}")
    if route.closed and net.getEdge(route.edges[0]) not in net.getEdge(route.edges[-1]).getOutgoing():
        raise UserError(f"closed route does not close: no connection from its last edge "
                        f"{route.edges[-1]!r} to its first {route.edges[0]!r}")
    seq, vclass = None, DRIVABLE_VCLASSES[0]
    for vclass in DRIVABLE_VCLASSES:
        seq = lane_sequence(net, route.edges, route.closed, vclass, route.lane)
        if seq is not None:
            break
    if seq is None:
        raise UserError(_undrivable(net, route))
    pts, lids, spd, wid, eids, order = [], [], [], [], [], []

    def add(points, ids):
        if pts:
            points, ids = _join(pts[-1], points, ids)
        for (x, y, *_), lid in zip(points, ids):
            ln = net.getLane(lid)
            pts.append((x, y))
            lids.append(lid)
            spd.append(ln.getSpeed())
            wid.append(ln.getWidth())
            eids.append(ln.getEdge().getID())
        for lid in dict.fromkeys(ids):
            order.append(lid)

    for st in seq:
        if st.entry is st.exit:
            add(st.entry.getShape(), [st.entry.getID()] * len(st.entry.getShape()))
        else:
            add(*_lane_change_shape(st.entry, st.exit, st.exit.getLength()))
        if st.conn is not None:
            for vl in _via_lanes(net, st.conn):
                add(vl.getShape(), [vl.getID()] * len(vl.getShape()))
    if route.closed and pts:  # close the ring on the first lane's start
        x0, y0 = pts[0]
        pts.append((x0, y0))
        lids.append(lids[0]); spd.append(spd[0]); wid.append(wid[0]); eids.append(eids[0])
    geom = RouteGeometry(np.array(pts, float), lids, np.array(spd), np.array(wid), eids,
                         tuple(route.edges), order)
    geom.closed = bool(route.closed)
    geom.laps = int(route.laps)
    geom.vclass = vclass
    return geom


JOIN_STEP_M = 0.05
"""A lane piece that starts farther than this from where the previous one ended is joined by a blend."""
JOIN_BLEND = 8.0
"""... over this many times the step along the new piece (at least 5 m, at most 40 m or the piece)."""


def _join(end, points, ids) -> tuple[list, list]:
    """The start of a lane piece joined to the end of the previous one.

    SUMO's junction lanes meet the next lane's centre where both have the same width; where they do not
    (a 5 m connection into a 10 m lane: the connection keeps to one side), the next centre starts up to
    half the width difference to the side. Joining the centres there is a sideways step the smoothing
    turns into a sub-metre radius; instead the piece's first JOIN_BLEND x step metres are replaced by a
    straight line from the previous end onto it."""
    q = np.asarray([p[:2] for p in points], float)
    step = float(np.hypot(*(q[0] - np.asarray(end, float))))
    if step <= JOIN_STEP_M or len(q) < 2:
        return points, ids
    u = arc_length_of_points(q)
    blend = min(max(JOIN_BLEND * step, 5.0), 40.0, float(u[-1]))
    k = int(np.searchsorted(u, blend, side="left"))
    if k >= len(q):
        return [tuple(q[-1])], [ids[-1]]
    p0 = q[k - 1] + (q[k] - q[k - 1]) * (blend - u[k - 1]) / max(u[k] - u[k - 1], 1e-12)
    return [tuple(p0)] + [tuple(x) for x in q[k:]], [ids[k]] + list(ids[k:])


def _undrivable(net, route: RouteSpec) -> str:
    """Why no lane sequence exists: the first edge with no lane a car may use, else the first pair of
    edges with no usable lane connection."""
    for eid in route.edges:
        e = net.getEdge(eid)
        if not any(ln.allows(vc) for ln in e.getLanes() for vc in DRIVABLE_VCLASSES):
            perms = sorted(set().union(*(ln.getPermissions() for ln in e.getLanes())))
            return (f"route is not drivable by a car: no lane of edge {eid!r} allows "
                    f"{' or '.join(DRIVABLE_VCLASSES)} (its lanes allow: {', '.join(perms[:6]) or 'nothing'}"
                    f"{', ...' if len(perms) > 6 else ''})")
    edges = list(route.edges) + ([route.edges[0]] if route.closed else [])
    for a, b in zip(edges, edges[1:]):
        if not any(_lane_connections(net, net.getEdge(a), net.getEdge(b), vc) for vc in DRIVABLE_VCLASSES):
            return (f"route is not drivable by a car: no lane connection from edge {a!r} to edge {b!r} "
                    f"allows {' or '.join(DRIVABLE_VCLASSES)}")
    return (f"route is not drivable by a car: no one vehicle class of {', '.join(DRIVABLE_VCLASSES)} may use "
            "a lane of every edge and connection")


def route_vclass(lanes) -> str:
    """The SUMO vehicle class the ego drives as on ``lanes`` (the normal ones are checked): the first of
    DRIVABLE_VCLASSES every lane allows (UserError if none)."""
    allowed = [ln.getPermissions() for ln in lanes if not ln.getID().startswith(":")]
    for vc in DRIVABLE_VCLASSES:
        if all(vc in a for a in allowed):
            return vc
    bad = next((ln.getID() for ln in lanes if not ln.getID().startswith(":")
                and not (set(DRIVABLE_VCLASSES) & ln.getPermissions())), "?")
    raise UserError(f"route is not drivable by a car: lane {bad!r} allows neither "
                    f"{' nor '.join(DRIVABLE_VCLASSES)}")


def lane_lookup(path: ReferencePath, geom: RouteGeometry, laps: int = 1):
    """Per grid point of ``path``: index into ``geom.lanes_in_order`` (nearest raw vertex by arc length)."""
    u = arc_length_of_points(geom.xy)
    scale = u[-1] / (path.length_m / laps) if path.length_m > 0 else 1.0
    s = (path.s_m % (path.length_m / laps)) * scale
    idx = np.clip(np.searchsorted(u, s, side="right") - 1, 0, len(u) - 1)
    order = {lid: k for k, lid in enumerate(geom.lanes_in_order)}
    return np.array([order[geom.lane_ids[i]] for i in idx], dtype=np.int64), idx


def reference_path_from_route(geom: RouteGeometry, tol_m: float = 0.05, ds_m: float = 0.25,
                              closed: bool | None = None, min_radius_m: float | None = None,
                              max_tol_m: float | None = None) -> tuple[ReferencePath, np.ndarray]:
    """Smooth reference path of a route, with lane speed limits and half widths filled in.

    Returns the path and, per grid point, the index of the SUMO lane it lies on
    (into ``geom.lanes_in_order``). ``closed=None``: as the route (``geom.closed``). ``info`` gains
    ``laps``, ``vclass`` and ``real_min_radius_m`` (the tightest corner of the raw lane centre, measured
    over 10 m chords, see :func:`vehiclemodel.path.polyline_curvature_estimate`).
    """
    closed = geom.closed if closed is None else bool(closed)
    if len(geom.xy) < 2:
        raise UserError("route has fewer than two shape points")
    try:
        path = build_path(geom.xy, ds_m=ds_m, tol_m=tol_m, closed=closed, min_radius_m=min_radius_m,
                          max_tol_m=max_tol_m)
    except ValueError as exc:
        raise UserError(f"cannot build a reference path: {exc}") from None
    lane_idx, vidx = lane_lookup(path, geom)
    g = path.grid.copy()
    g[PathCol.VREF_MPS] = geom.lane_speed_mps[vidx]
    g[PathCol.HALF_WIDTH_M] = 0.5 * geom.lane_width_m[vidx]
    info = dict(path.info)
    kr = polyline_curvature_estimate(geom.xy, 5.0, closed=closed)
    info["real_min_radius_m"] = 1.0 / max(float(np.abs(kr).max()), 1e-12) if kr.size else math.inf
    info["laps"] = geom.laps
    info["vclass"] = geom.vclass
    return ReferencePath(path.ds_m, g, closed, info), lane_idx


def route_path(entry: NetworkEntry, net, rspec: RouteSpec, tol_m: float | None = None,
               ds_m: float = 0.25) -> tuple[RouteGeometry, ReferencePath, np.ndarray]:
    """Geometry and reference path of a route with the network's tolerance policy
    (``tol_m`` given: that tolerance is binding; None: the entry's, relaxed as the entry allows)."""
    geom = route_geometry(net, rspec)
    if tol_m is None:
        path, idx = reference_path_from_route(geom, entry.path_tol_m, ds_m, min_radius_m=entry.min_radius_m,
                                              max_tol_m=entry.max_tol_m)
    else:
        path, idx = reference_path_from_route(geom, tol_m, ds_m)
    return geom, path, idx


def sumo_route_edges(rspec: RouteSpec, path: ReferencePath, start_s_m: float, duration_s: float) -> tuple[str, ...]:
    """The edge list SUMO gets: a closed route repeated for its laps, and at least for as many laps
    as the run can cover at the profile's top speed (plus one), so SUMO never reaches the route's end."""
    if not rspec.closed:
        return tuple(rspec.edges)
    vmax = float(np.max(path.col(PathCol.VREF_MPS))) if path.n else 0.0
    reach = (start_s_m + duration_s * max(vmax, 1.0)) / max(path.length_m, 1.0)
    n = max(int(rspec.laps), int(math.ceil(reach))) + 1
    return tuple(rspec.edges) * n


__all__ = [
    "NETWORKS_DIR", "RouteSpec", "NetworkEntry", "catalogue", "resolve_network", "read_net", "lane_frictions",
    "route_geometry", "reference_path_from_route", "route_path", "sumo_route_edges", "route_vclass",
    "DRIVABLE_VCLASSES", "FILE_NET_MIN_RADIUS_M",
]
