"""SUMO networks: the catalogue, routes, and the reference path built from lane shapes.

A catalogue entry is a folder ``networks/<name>/`` with a ``network.toml``::

    name = "paper_track"; net = "paper_track.net.xml"; licence = "..."; source = "..."
    default_route = "main"
    [routes.main]
    edges = ["e000", "e001"]; start_s_m = 30.0; lane = 0

The reference path of a route is the concatenation of the chosen lane of every route edge and the
internal junction ("via") lanes between them (sumolib ``withInternal=True``), smoothed by
:func:`vehiclemodel.path.build_path`.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import sumolib

from vehiclemodel.path import PathCol, ReferencePath, arc_length_of_points, build_path

from .errors import UserError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

NETWORKS_DIR = Path(__file__).resolve().parent.parent / "networks"


@dataclass(frozen=True)
class RouteSpec:
    name: str
    edges: tuple[str, ...]
    start_s_m: float = 10.0
    lane: int = 0
    laps: int = 1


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


def _load_entry(toml_path: Path) -> NetworkEntry:
    try:
        doc = tomllib.loads(toml_path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise UserError(f"{toml_path}: cannot read network catalogue entry: {exc}") from None
    routes = {}
    for rname, r in doc.get("routes", {}).items():
        routes[rname] = RouteSpec(rname, tuple(r["edges"]), float(r.get("start_s_m", 10.0)),
                                  int(r.get("lane", 0)), int(r.get("laps", 1)))
    return NetworkEntry(
        name=doc.get("name", toml_path.parent.name),
        net_file=(toml_path.parent / doc["net"]).resolve(),
        description=doc.get("description", ""),
        licence=doc.get("licence", ""),
        source=doc.get("source", ""),
        default_route=doc.get("default_route", next(iter(routes), "")),
        routes=routes,
        path_tol_m=float(doc.get("path_tol_m", 0.05)),
    )


def catalogue() -> dict[str, NetworkEntry]:
    """All catalogue networks shipped in ``networks/``."""
    out = {}
    if NETWORKS_DIR.is_dir():
        for t in sorted(NETWORKS_DIR.glob("*/network.toml")):
            e = _load_entry(t)
            out[e.name] = e
    return out


def resolve_network(name_or_path: str) -> NetworkEntry:
    """A catalogue name, or a path to a ``.net.xml``/``.net.xml.gz`` file."""
    cat = catalogue()
    if name_or_path in cat:
        return cat[name_or_path]
    p = Path(name_or_path)
    if p.suffix in (".xml", ".gz") or p.exists():
        if not p.is_file():
            raise UserError(f"network file {p} does not exist")
        if p.stat().st_size == 0:
            raise UserError(f"network file {p} is empty")
        return NetworkEntry(name=p.name.split(".")[0], net_file=p.resolve())
    raise UserError(f"unknown network {name_or_path!r}; catalogue: {', '.join(cat) or '(empty)'}; "
                    "or give a path to a .net.xml file")


def read_net(net_file: Path):
    """sumolib network with internal lanes; a malformed file is a UserError."""
    try:
        return sumolib.net.readNet(str(net_file), withInternal=True)
    except Exception as exc:
        raise UserError(f"network file {net_file} is not a readable SUMO network: "
                        f"{str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__}") from None


def resolve_route(entry: NetworkEntry, route: str | None) -> RouteSpec:
    """A route name from the catalogue entry, or a comma/space separated edge list."""
    if not route:
        if not entry.default_route:
            raise UserError(f"network {entry.name} has no default route; pass --route EDGE1,EDGE2,...")
        return entry.routes[entry.default_route]
    if route in entry.routes:
        return entry.routes[route]
    edges = tuple(e for e in route.replace(",", " ").split() if e)
    if not edges:
        raise UserError(f"empty route {route!r}")
    return RouteSpec("custom", edges)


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


def route_geometry(net, route: RouteSpec) -> RouteGeometry:
    """Concatenate lane and via-lane shapes along the route; errors name the offending edge."""
    lane_seq: list = []
    for i, eid in enumerate(route.edges):
        if not net.hasEdge(eid):
            raise UserError(f"route edge {eid!r} does not exist in the network")
        edge = net.getEdge(eid)
        if edge.getFunction() == "internal":
            raise UserError(f"route edge {eid!r} is an internal junction edge; list normal edges only")
        nl = edge.getLaneNumber()
        li = min(route.lane, nl - 1)
        if i == 0:
            lane_seq.append(edge.getLane(li))
            continue
        prev = lane_seq[-1]
        prev_edge = net.getEdge(route.edges[i - 1])
        if edge not in prev_edge.getOutgoing():
            raise UserError(f"route does not connect: no connection from edge {route.edges[i - 1]!r} "
                            f"to edge {eid!r}")
        # the lane of the previous edge that connects to this edge, preferring the chosen index
        cands = []
        for lane in prev_edge.getLanes():
            for conn in lane.getOutgoing():
                if conn.getTo() == edge:
                    cands.append((abs(lane.getIndex() - route.lane) + abs(conn.getToLane().getIndex() - li),
                                  lane.getIndex(), conn))
        if not cands:
            raise UserError(f"route does not connect: no lane connection from edge {route.edges[i - 1]!r} "
                            f"to edge {eid!r}")
        cands.sort(key=lambda c: (c[0], c[1]))
        conn = cands[0][2]
        if conn.getFromLane() != prev:
            lane_seq[-1] = conn.getFromLane()
        via = conn.getViaLaneID()
        guard = 0
        while via and guard < 16:
            vl = net.getLane(via)
            lane_seq.append(vl)
            nxt = [c for c in vl.getOutgoing()]
            via = nxt[0].getViaLaneID() if nxt and nxt[0].getViaLaneID() else ""
            guard += 1
        lane_seq.append(conn.getToLane())
    pts, lids, spd, wid, eids = [], [], [], [], []
    for lane in lane_seq:
        for (x, y, *_) in lane.getShape():
            pts.append((x, y))
            lids.append(lane.getID())
            spd.append(lane.getSpeed())
            wid.append(lane.getWidth())
            eids.append(lane.getEdge().getID())
    return RouteGeometry(np.array(pts, float), lids, np.array(spd), np.array(wid), eids,
                         tuple(route.edges), [ln.getID() for ln in lane_seq])


def lane_lookup(path: ReferencePath, geom: RouteGeometry, laps: int = 1):
    """Per grid point of ``path``: index into ``geom.lanes_in_order`` (nearest raw vertex by arc length)."""
    u = arc_length_of_points(geom.xy)
    scale = u[-1] / (path.length_m / laps) if path.length_m > 0 else 1.0
    s = (path.s_m % (path.length_m / laps)) * scale
    idx = np.clip(np.searchsorted(u, s, side="right") - 1, 0, len(u) - 1)
    order = {lid: k for k, lid in enumerate(geom.lanes_in_order)}
    return np.array([order[geom.lane_ids[i]] for i in idx], dtype=np.int64), idx


def reference_path_from_route(geom: RouteGeometry, tol_m: float = 0.05, ds_m: float = 0.25,
                              closed: bool = False) -> tuple[ReferencePath, np.ndarray]:
    """Smooth reference path of a route, with lane speed limits and half widths filled in.

    Returns the path and, per grid point, the index of the SUMO lane it lies on
    (into ``geom.lanes_in_order``).
    """
    if len(geom.xy) < 2:
        raise UserError("route has fewer than two shape points")
    try:
        path = build_path(geom.xy, ds_m=ds_m, tol_m=tol_m, closed=closed)
    except ValueError as exc:
        raise UserError(f"cannot build a reference path: {exc}") from None
    lane_idx, vidx = lane_lookup(path, geom)
    g = path.grid.copy()
    g[PathCol.VREF_MPS] = geom.lane_speed_mps[vidx]
    g[PathCol.HALF_WIDTH_M] = 0.5 * geom.lane_width_m[vidx]
    return ReferencePath(path.ds_m, g, closed, dict(path.info)), lane_idx


def edge_at(geom: RouteGeometry, lane_index_per_point: np.ndarray, k: int) -> str:
    lid = geom.lanes_in_order[int(lane_index_per_point[k])]
    return lid.rsplit("_", 1)[0]


def heading_change_rad(path: ReferencePath) -> float:
    return float(path.col(PathCol.PSI_RAD)[-1] - path.col(PathCol.PSI_RAD)[0])


def total_turning_check(path: ReferencePath) -> float:
    """|integral kappa ds - (psi_end - psi_start)| [rad]: curvature consistent with heading."""
    k = path.col(PathCol.KAPPA_1PM)
    integ = float(np.trapz(k, dx=path.ds_m)) if hasattr(np, "trapz") else float(np.trapezoid(k, dx=path.ds_m))
    return abs(integ - heading_change_rad(path))


__all__ = [
    "NETWORKS_DIR", "RouteSpec", "NetworkEntry", "catalogue", "resolve_network", "read_net",
    "resolve_route", "route_geometry", "reference_path_from_route",
]
