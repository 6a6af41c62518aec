"""Route geometry: a route's lane sequence, its joined lane-centre polyline, and its reference path.

The reference path of a route is the concatenation of the chosen lane of every route edge and the
internal junction ("via") lanes between them (sumolib ``withInternal=True``), along one lane sequence
(:func:`lane_sequence`), smoothed by :func:`vehiclemodel.smoother.build_path`. Lengths in metres, speeds
in m/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vehiclemodel.path import PathCol, ReferencePath
from vehiclemodel.polyline import arc_length_of_points, polyline_curvature_estimate
from vehiclemodel.smoother import build_path

from ..errors import UserError
from .network import NetworkEntry, RouteSpec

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
    also connects its last edge back to the lane it started on.

    Parameters
    ----------
    net : sumolib.net.Net
        Read with internal lanes.
    edges : sequence of str
        Route edge ids in driving order.
    closed : bool
        A circuit.
    vclass : str
        SUMO vehicle class.
    prefer_lane : int
        Lane index the sequence should start on if it costs nothing else.

    Returns
    -------
    list of LaneStep or None
        One step per edge, or None if no sequence exists.
    """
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
    polyline closes on itself.

    Parameters
    ----------
    net : sumolib.net.Net
        Read with internal lanes.
    route : RouteSpec
        The route.

    Returns
    -------
    RouteGeometry
        The joined lane-centre polyline [m] with, per vertex, its lane, lane speed [m/s] and width [m].

    Raises
    ------
    UserError
        An edge that does not exist or is internal, a route that does not connect (or close), or no
        lane sequence a car may drive.
    """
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
    """The SUMO vehicle class the ego drives as on ``lanes``.

    Parameters
    ----------
    lanes : sequence of sumolib lanes
        The route's lanes (internal ones are not checked).

    Returns
    -------
    str
        The first of DRIVABLE_VCLASSES every lane allows.

    Raises
    ------
    UserError
        If none is allowed everywhere.
    """
    allowed = [ln.getPermissions() for ln in lanes if not ln.getID().startswith(":")]
    for vc in DRIVABLE_VCLASSES:
        if all(vc in a for a in allowed):
            return vc
    bad = next((ln.getID() for ln in lanes if not ln.getID().startswith(":")
                and not (set(DRIVABLE_VCLASSES) & ln.getPermissions())), "?")
    raise UserError(f"route is not drivable by a car: lane {bad!r} allows neither "
                    f"{' nor '.join(DRIVABLE_VCLASSES)}")


def lane_lookup(path: ReferencePath, geom: RouteGeometry, laps: int = 1):
    """The SUMO lane of every grid point of ``path`` (the raw vertex at or before it by arc length, the
    path's arc length scaled to the polyline's).

    Parameters
    ----------
    path : ReferencePath
        The route's reference path.
    geom : RouteGeometry
        Its raw geometry.
    laps : int
        Laps the path holds (its arc length is taken modulo one lap).

    Returns
    -------
    lane_idx : numpy.ndarray of int, shape (n,)
        Index into ``geom.lanes_in_order`` per grid point.
    vertex_idx : numpy.ndarray of int, shape (n,)
        Index of the raw vertex per grid point.
    """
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
    over 10 m chords, see :func:`vehiclemodel.polyline.polyline_curvature_estimate`) [m].

    Parameters
    ----------
    geom : RouteGeometry
        The route's raw geometry.
    tol_m : float
        Smoothing tolerance to the lane centre [m].
    ds_m : float
        Grid spacing [m].
    closed : bool, optional
        A circuit; None: as the route.
    min_radius_m, max_tol_m : float, optional
        Relax the tolerance up to ``max_tol_m`` while the tightest radius is under ``min_radius_m`` [m]
        (:func:`vehiclemodel.smoother.build_path`).

    Returns
    -------
    path : ReferencePath
        With the lane speed limits (``VREF_MPS``) [m/s] and half widths [m].
    lane_idx : numpy.ndarray of int
        Index into ``geom.lanes_in_order`` per grid point.

    Raises
    ------
    UserError
        Fewer than two shape points, or a path that cannot be built.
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
    """Geometry and reference path of a route with the network's tolerance policy.

    Parameters
    ----------
    entry : NetworkEntry
        The network (its ``path_tol_m``, ``min_radius_m``, ``max_tol_m``).
    net : sumolib.net.Net
        Its net, read with internal lanes.
    rspec : RouteSpec
        The route.
    tol_m : float, optional
        A binding smoothing tolerance [m]; None: the entry's, relaxed as the entry allows.
    ds_m : float
        Grid spacing [m].

    Returns
    -------
    (RouteGeometry, ReferencePath, numpy.ndarray)
        The raw geometry, the reference path and the lane index of every grid point.
    """
    geom = route_geometry(net, rspec)
    if tol_m is None:
        path, idx = reference_path_from_route(geom, entry.path_tol_m, ds_m, min_radius_m=entry.min_radius_m,
                                              max_tol_m=entry.max_tol_m)
    else:
        path, idx = reference_path_from_route(geom, tol_m, ds_m)
    return geom, path, idx


def sumo_route_edges(rspec: RouteSpec, path: ReferencePath, start_s_m: float, duration_s: float) -> tuple[str, ...]:
    """The edge list SUMO gets: a closed route repeated for its laps, and at least for as many laps
    as the run can cover at the profile's top speed (plus one), so SUMO never reaches the route's end.

    Parameters
    ----------
    rspec : RouteSpec
        The route.
    path : ReferencePath
        Its reference path (one lap; the speed profile ``VREF_MPS`` [m/s]).
    start_s_m : float
        Where the ego starts [m].
    duration_s : float
        Run duration [s].

    Returns
    -------
    tuple of str
        Edge ids.
    """
    if not rspec.closed:
        return tuple(rspec.edges)
    vmax = float(np.max(path.col(PathCol.VREF_MPS))) if path.n else 0.0
    reach = (start_s_m + duration_s * max(vmax, 1.0)) / max(path.length_m, 1.0)
    n = max(int(rspec.laps), int(math.ceil(reach))) + 1
    return tuple(rspec.edges) * n


__all__ = [
    "RouteGeometry", "route_geometry", "lane_sequence", "reference_path_from_route", "route_path",
    "sumo_route_edges", "route_vclass", "lane_lookup", "DRIVABLE_VCLASSES",
]
