"""``--route auto``: a connected, drivable route through a network's sharpest curves, or a circuit's lap.

The search, bounded in work (so its result is deterministic and its time bounded: about 1 s per smoothed
candidate, at most AUTO_MAX_SMOOTHED of them, plus reading the network; measured 5-20 s on the wheel's
city and motorway networks of 500-1943 edges):

1. **Seeds.** Every drivable edge (a lane a passenger car or vip may use) is scored by the sharpest
   curve of its own lane centre and of the junction turns out of it, both measured over 16 m chords
   (:func:`vehiclemodel.polyline.polyline_curvature_estimate`, 8 m either side) after removing back-tracking
   spikes: OpenStreetMap's mapping glitches (0.1-0.5 m "corners", zig-zags of a few decimetres) have no
   curvature at that scale, real corners keep theirs. The seeds: the AUTO_SEEDS / 2 sharpest edges, and
   the AUTO_SEEDS / 2 sharpest whose score is still drivable (radius >= the network's minimum).
2. **Candidates.** From each seed: the shortest circuit through it and an open route grown forward (then
   backward) into the sharpest turns and edges, each at least ``min_length_m`` long. On a small network
   (up to AUTO_LAP_MAX_EDGES edges) the longest circuit through its longest edge is found too (bounded
   depth-first search): when it holds at least AUTO_LAP_SHARE of the drivable road length the network
   is a circuit and that is its **lap**.
3. **Ranking.** Every candidate's lane sequence is joined (:func:`.geometry.route_geometry`) and its
   tightest curve estimated over the same chords, a cheap proxy of the smoothed path's tightest radius
   (on the wheel's networks within about 10 % of it from 6 m up). The candidates are smoothed exactly
   like the run's reference path: the lap first, then those whose proxy radius reaches the minimum
   radius, sharpest first, then those just under it (down to AUTO_PROXY_FLOOR x the minimum), most
   promising first; until AUTO_ENOUGH_DRIVABLE are drivable or AUTO_MAX_SMOOTHED have been smoothed.
4. **Choice.** A circuit's lap wins if it is drivable: every smoothed radius at least the steerable
   radius L / (0.8 x 0.5 rad) = 6.75 m of the default vehicle and configurations (a single hairpin just
   under the 8 m open-route minimum does not drop the lap). Otherwise the drivable candidate (smoothed
   radius >= the network's minimum radius, default 8 m) with the tightest radius wins, a circuit
   preferred within 5 % of that radius, then the larger total turning.

The route starts 10 m in, or later where the path is straight (:func:`_with_start`). Its ``note`` says
in one line what was chosen and why.
"""

from __future__ import annotations

import heapq
import math
import time

import numpy as np

from vehiclemodel.params import VehicleParams
from vehiclemodel.path import PathCol
from vehiclemodel.polyline import dedupe_polyline, despike_polyline, polyline_curvature_estimate

from ..errors import UserError
from .geometry import DRIVABLE_VCLASSES, route_geometry, route_path
from .network import FILE_NET_MIN_RADIUS_M, NetworkEntry, RouteSpec

AUTO_MIN_LENGTH_M = 300.0
AUTO_SEEDS = 48
AUTO_MAX_SMOOTHED = 12
AUTO_ENOUGH_DRIVABLE = 4
AUTO_PROXY_FLOOR = 0.85
AUTO_LAP_MAX_EDGES = 300
AUTO_LAP_SHARE = 0.5
AUTO_LAP_MAX_STEPS = 200_000
CHORD_HALF_M = 8.0
LAP_MIN_RADIUS_M = VehicleParams().wheelbase_m / (0.8 * 0.5)
"""A lap is drivable down to this radius [m]: the default vehicle's wheelbase over 80 % of the 0.5 rad
steering limit both configurations have."""

_CACHE: dict = {}


def _drivable(edge) -> bool:
    return edge.getFunction() != "internal" and any(
        ln.allows(vc) for ln in edge.getLanes() for vc in DRIVABLE_VCLASSES)


def _successors(edge) -> list:
    out = []
    for to, conns in edge.getOutgoing().items():
        if _drivable(to) and any(c.getDirection() != "t" for c in conns):
            out.append(to)
    return out


def _sharpness(xy: np.ndarray) -> float:
    """Tightest curvature of a polyline over 16 m chords, spikes removed [1/m] (0 if too short)."""
    pts = dedupe_polyline(np.asarray(xy, float), 0.1)
    if len(pts) < 2:
        return 0.0
    pts, _ = despike_polyline(pts)
    if len(pts) < 3 or np.hypot(*np.diff(pts, axis=0).T).sum() < 2 * CHORD_HALF_M + 1.0:
        return 0.0
    k = polyline_curvature_estimate(pts, CHORD_HALF_M)
    return float(np.abs(k).max()) if k.size else 0.0


def _shape(lane) -> np.ndarray:
    return np.array([p[:2] for p in lane.getShape()], float)


def _turn_sharpness(net, edge, to) -> float:
    """The sharpest curve of the turn edge -> to: the last 12 m of the lane, the junction lanes, the first
    12 m of the next lane (the first connection a car may use)."""
    for ln in edge.getLanes():
        for c in ln.getOutgoing():
            if c.getTo() is to and c.getDirection() != "t":
                a, b = _shape(c.getFromLane()), _shape(c.getToLane())
                via = [_shape(net.getLane(c.getViaLaneID()))] if c.getViaLaneID() else []
                ua = np.r_[0.0, np.cumsum(np.hypot(*np.diff(a, axis=0).T))]
                ub = np.r_[0.0, np.cumsum(np.hypot(*np.diff(b, axis=0).T))]
                pa = a[ua >= ua[-1] - 12.0] if len(a) > 2 else a
                pb = b[ub <= 12.0] if len(b) > 2 else b
                return _sharpness(np.vstack([pa, *via, pb]))
    return 0.0


def _shortest_cycle(start, max_len: float):
    """Shortest (by length) cycle through ``start``: Dijkstra from its successors back to it."""
    dist = {}
    prev = {}
    heap = []
    for s in _successors(start):
        d = start.getLength() + s.getLength()
        if s == start:
            return [start]
        if d < dist.get(s, math.inf):
            dist[s] = d
            prev[s] = None
            heapq.heappush(heap, (d, s.getID(), s))
    while heap:
        d, _, e = heapq.heappop(heap)
        if d > dist.get(e, math.inf) or d > max_len:
            continue
        for s in _successors(e):
            if s == start:
                seq = [e]
                while prev[seq[-1]] is not None:
                    seq.append(prev[seq[-1]])
                return [start] + seq[::-1]
            nd = d + s.getLength()
            if nd < dist.get(s, math.inf):
                dist[s] = nd
                prev[s] = e
                heapq.heappush(heap, (nd, s.getID(), s))
    return None


def _longest_cycle(start, max_steps: int):
    """The longest simple cycle through ``start`` found by a depth-first search of at most ``max_steps``
    steps (exact on a small circuit network)."""
    best, best_len = None, 0.0
    stack = [(start, iter(sorted(_successors(start), key=lambda e: e.getID())))]
    path, on_path, length, steps = [start], {start}, start.getLength(), 0
    while stack and steps < max_steps:
        node, it = stack[-1]
        nxt = next(it, None)
        steps += 1
        if nxt is None:
            stack.pop()
            on_path.discard(path.pop())
            length -= node.getLength()
            continue
        if nxt is start:
            if length > best_len:
                best, best_len = list(path), length
            continue
        if nxt in on_path:
            continue
        path.append(nxt)
        on_path.add(nxt)
        length += nxt.getLength()
        stack.append((nxt, iter(sorted(_successors(nxt), key=lambda e: e.getID()))))
    return best


def _greedy_open(seed, score, min_len: float) -> list:
    """A simple path through ``seed``, extended forward (then backward) into the sharpest turn and edge
    (``score(a, b)``: how sharp driving a -> b is)."""
    seq = [seed]
    seen = {seed}
    length = seed.getLength()
    while length < min_len:
        nxt = [s for s in _successors(seq[-1]) if s not in seen]
        if not nxt:
            break
        s = max(nxt, key=lambda e: (score(seq[-1], e), e.getLength(), e.getID()))
        seq.append(s)
        seen.add(s)
        length += s.getLength()
    while length < min_len:
        prv = [e for e in seq[0].getIncoming() if _drivable(e) and e not in seen and seq[0] in _successors(e)]
        if not prv:
            break
        e = max(prv, key=lambda x: (score(x, seq[0]), x.getLength(), x.getID()))
        seq.insert(0, e)
        seen.add(e)
        length += e.getLength()
    return seq


def _canonical_cycle(ids: list[str]) -> tuple[str, ...]:
    k = ids.index(min(ids))
    return tuple(ids[k:] + ids[:k])


def auto_route(net, entry: NetworkEntry, min_length_m: float = AUTO_MIN_LENGTH_M) -> RouteSpec:
    """A connected, drivable route through the network's sharpest curves, or a circuit's lap (module
    docstring). The result is cached per network file and settings within the process.

    Parameters
    ----------
    net : sumolib.net.Net
        The network, read with internal lanes.
    entry : NetworkEntry
        Its catalogue entry (the minimum radius and tolerance policy).
    min_length_m : float
        Shortest route accepted [m].

    Returns
    -------
    RouteSpec
        The route, named ``auto``, with a one-line note on what was chosen and why.

    Raises
    ------
    UserError
        If the network has no drivable road or no drivable route that long.
    """
    key = (str(entry.net_file), entry.net_file.stat().st_mtime_ns if entry.net_file.exists() else 0,
           entry.path_tol_m, entry.min_radius_m, entry.max_tol_m, float(min_length_m))
    if key not in _CACHE:
        _CACHE.clear()
        _CACHE[key] = _search(net, entry, min_length_m)
    return _CACHE[key]


def _search(net, entry: NetworkEntry, min_length_m: float) -> RouteSpec:
    t0 = time.perf_counter()
    edges = [e for e in net.getEdges(withInternal=False) if _drivable(e)]
    if not edges:
        raise UserError(f"network {entry.name} has no drivable road (no lane allows "
                        f"{' or '.join(DRIVABLE_VCLASSES)})")
    total = sum(e.getLength() for e in edges)
    edge_sharp = {e: _sharpness(_shape(next(ln for ln in e.getLanes() if any(ln.allows(v) for v in DRIVABLE_VCLASSES))))
                  for e in edges}
    turn_sharp: dict = {}

    def turn(a, b) -> float:
        if (a, b) not in turn_sharp:
            turn_sharp[(a, b)] = _turn_sharpness(net, a, b)
        return turn_sharp[(a, b)]

    def score(a, b) -> float:
        return max(turn(a, b), edge_sharp.get(b, 0.0))

    min_r = entry.min_radius_m or FILE_NET_MIN_RADIUS_M
    lap_min_r = min(min_r, LAP_MIN_RADIUS_M)
    seed_score = {e: max([edge_sharp[e]] + [turn(e, s) for s in _successors(e)]) for e in edges}
    by_score = sorted(edges, key=lambda e: (-seed_score[e], e.getID()))
    # half the seeds the sharpest of all, half the sharpest that are still drivable on their own
    seeds = list(dict.fromkeys(by_score[:AUTO_SEEDS // 2]
                               + [e for e in by_score if seed_score[e] * min_r <= 1.0][:AUTO_SEEDS // 2]))

    cands: dict[tuple, str] = {}  # edge ids -> kind: "lap", "circuit" or "open"
    lap = None
    if len(edges) <= AUTO_LAP_MAX_EDGES:
        longest = max(edges, key=lambda e: (e.getLength(), e.getID()))
        cyc = _longest_cycle(longest, AUTO_LAP_MAX_STEPS)
        if cyc and sum(e.getLength() for e in cyc) >= max(AUTO_LAP_SHARE * total, min_length_m):
            lap = _canonical_cycle([e.getID() for e in cyc])
            cands[lap] = "lap"
    for s in seeds:
        cyc = _shortest_cycle(s, max_len=max(20 * min_length_m, total + 1.0))
        if cyc and sum(e.getLength() for e in cyc) >= min_length_m:
            cands.setdefault(_canonical_cycle([e.getID() for e in cyc]), "circuit")
        seq = _greedy_open(s, score, min_length_m)
        if sum(e.getLength() for e in seq) >= min_length_m:
            cands.setdefault(tuple(e.getID() for e in seq), "open")

    def spec(ids, kind) -> RouteSpec:
        closed = kind != "open"
        if closed:  # start the circuit on its longest edge, where the ego can settle before a corner
            k = max(range(len(ids)), key=lambda i: (net.getEdge(ids[i]).getLength(), -i))
            ids = ids[k:] + ids[:k]
        return RouteSpec("auto", tuple(ids), start_s_m=10.0, closed=closed)

    ranked, last_err = [], ""
    for ids, kind in cands.items():
        rs = spec(ids, kind)
        try:
            geom = route_geometry(net, rs)
        except UserError as exc:  # e.g. no lane sequence a car may use
            last_err = str(exc)
            continue
        proxy = _sharpness(geom.xy) if rs.closed else _open_proxy(geom.xy)
        r_proxy = round(1.0 / max(proxy, 1e-12), 3)
        if kind == "lap":
            order = (0, 0.0)
        elif r_proxy >= min_r:  # drivable by the proxy: the sharpest first
            order = (1, r_proxy)
        elif r_proxy >= AUTO_PROXY_FLOOR * min_r:  # just under: the most promising first
            order = (2, -r_proxy)
        else:  # the smoothing will not make these drivable
            continue
        ranked.append((order, ids, rs, kind))
    ranked.sort(key=lambda c: (c[0], c[1]))
    smoothed, drivable, last_err = _smooth_ranked(entry, net, ranked, min_r, lap_min_r, last_err)
    wall = time.perf_counter() - t0
    search = (f"{len(cands)} candidates from {len(seeds)} seeds, {smoothed} smoothed, {len(drivable)} drivable, "
              f"{wall:.1f} s")
    if not drivable:
        raise UserError(f"network {entry.name} has no drivable route of at least {min_length_m:g} m ({search}"
                        + (f"; last: {last_err}" if last_err else "") + ")")
    return _choose(net, drivable, total, min_r, search)


def _smooth_ranked(entry: NetworkEntry, net, ranked: list, min_r: float, lap_min_r: float,
                   last_err: str) -> tuple[int, list, str]:
    """Smooth the ranked candidates in order, at most AUTO_MAX_SMOOTHED and until AUTO_ENOUGH_DRIVABLE are
    drivable (tightest smoothed radius at least ``min_r``, ``lap_min_r`` for a lap) [m].

    Returns
    -------
    smoothed : int
        Candidates smoothed.
    drivable : list of (RouteSpec, str, float, float, float)
        The drivable ones: route (with its start), kind, tightest radius [m], total turning [rad],
        length [m].
    last_err : str
        Why the last rejected one was rejected (``last_err`` as given if none was).
    """
    smoothed, drivable = 0, []
    for _order, _ids, rs, kind in ranked:
        if smoothed >= AUTO_MAX_SMOOTHED or len(drivable) >= AUTO_ENOUGH_DRIVABLE:
            break
        smoothed += 1
        try:
            _geom, path, _ = route_path(entry, net, rs)
        except UserError as exc:
            last_err = str(exc)
            continue
        k = np.abs(path.col(PathCol.KAPPA_1PM))
        if not rs.closed:  # the free ends of an open spline are not corners
            s = path.s_m
            k = k[(s > 20.0) & (s < path.length_m - 20.0)]
        if k.size == 0:
            continue
        r_min = 1.0 / max(float(k.max()), 1e-12)
        turning = float(np.sum(k) * path.ds_m)
        if r_min >= (lap_min_r if kind == "lap" else min_r) * 0.999:
            drivable.append((_with_start(rs, path), kind, r_min, turning, path.length_m))
        elif kind == "lap":
            last_err = f"the lap's tightest smoothed radius is {r_min:.1f} m, under {lap_min_r:.2f} m"
        else:
            last_err = last_err or f"its tightest smoothed radius is {r_min:.1f} m, under the {min_r:g} m minimum"
    return smoothed, drivable, last_err


def _choose(net, drivable: list, total_m: float, min_r: float, search: str) -> RouteSpec:
    """The route ``auto`` picks among the drivable candidates (:func:`_smooth_ranked`), with its note: the
    circuit's whole lap if there is one, else the sharpest (within 5 % of the smallest radius), circuits
    before open routes, the most turning first. ``total_m``: the network's drivable road length [m]."""
    laps = [d for d in drivable if d[1] == "lap"]
    if laps:
        rs, kind, r_min, _turning, length = laps[0]
        share = 100.0 * sum(net.getEdge(e).getLength() for e in rs.edges) / total_m
        why = f"the circuit's whole lap ({share:.0f} % of the network's roads; laps are preferred)"
    else:
        r_best = min(d[2] for d in drivable)
        near = [d for d in drivable if d[2] <= 1.05 * r_best]
        rs, kind, r_min, _turning, length = min(near, key=lambda d: (d[1] == "open", -d[3], d[2]))
        why = f"the sharpest drivable route (smoothed radius >= {min_r:g} m)"
    what = "circuit" if rs.closed else "open route"
    note = (f"auto: {what} of {len(rs.edges)} edges, {length:.0f} m, tightest smoothed radius {r_min:.1f} m: "
            f"{why}; start at s = {rs.start_s_m:g} m; {search}")
    return RouteSpec("auto", rs.edges, rs.start_s_m, rs.lane, 1, rs.closed, note)


START_STRAIGHT_M = 15.0
START_MAX_KAPPA_1PM = 0.01


def _with_start(rs: RouteSpec, path) -> RouteSpec:
    """The route starting where the ego can settle: the first point from 10 m on (within the first 40 %
    of the route) followed by START_STRAIGHT_M of path with |kappa| <= START_MAX_KAPPA_1PM, else the
    straightest such stretch (the ego starts with its wheels straight: started in a 15 m radius curve at
    11 m/s, a 0.7 rad/s actuator lets it drift 1.3 m out before it has steered in)."""
    k = np.abs(path.col(PathCol.KAPPA_1PM))
    s = path.s_m
    w = max(int(round(START_STRAIGHT_M / path.ds_m)), 1)
    i0, i1 = int(round(10.0 / path.ds_m)), int(0.4 * len(s))
    if i1 <= i0 or len(k) < i0 + w:
        return rs
    # the largest |kappa| over the window ahead of each candidate start
    win = np.lib.stride_tricks.sliding_window_view(k, w)[i0:i1]
    worst = win.max(axis=1)
    ok = np.flatnonzero(worst <= START_MAX_KAPPA_1PM)
    i = int(ok[0]) if ok.size else int(np.argmin(worst))
    start = float(s[i0 + i])
    return RouteSpec(rs.name, rs.edges, round(start, 2), rs.lane, rs.laps, rs.closed, rs.note)


def _open_proxy(xy: np.ndarray) -> float:
    """:func:`_sharpness` of an open route without its first and last 20 m (an open spline's free ends)."""
    pts = dedupe_polyline(np.asarray(xy, float), 0.1)
    u = np.r_[0.0, np.cumsum(np.hypot(*np.diff(pts, axis=0).T))]
    keep = (u >= 20.0 - CHORD_HALF_M) & (u <= u[-1] - 20.0 + CHORD_HALF_M)
    return _sharpness(pts[keep]) if keep.sum() >= 3 else 0.0
