"""``--route auto``: a connected, drivable route through a network's sharpest curves."""

from __future__ import annotations

import heapq
import math

import numpy as np

from vehiclemodel.path import PathCol, polyline_curvature_estimate

from ..errors import UserError
from .network import DRIVABLE_VCLASSES, FILE_NET_MIN_RADIUS_M, NetworkEntry, RouteSpec, route_path

AUTO_MIN_LENGTH_M = 300.0
AUTO_MAX_CANDIDATES = 16


def _drivable(edge) -> bool:
    return edge.getFunction() != "internal" and any(
        set(DRIVABLE_VCLASSES) & ln.getPermissions() for ln in edge.getLanes())


def _successors(edge) -> list:
    out = []
    for to, conns in edge.getOutgoing().items():
        if _drivable(to) and any(c.getDirection() != "t" for c in conns):
            out.append(to)
    return out


def _edge_sharpness(edge) -> float:
    xy = np.array([p[:2] for p in edge.getLane(0).getShape()], float)
    if len(xy) < 3 or edge.getLength() < 10.5:
        return 0.0
    k = polyline_curvature_estimate(xy, 5.0)
    return float(np.abs(k).max()) if k.size else 0.0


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


def _greedy_open(seed, sharp: dict, min_len: float) -> list:
    """A simple path through ``seed``, extended forward (then backward) into the sharpest successors."""
    seq = [seed]
    seen = {seed}
    length = seed.getLength()
    while length < min_len:
        nxt = [s for s in _successors(seq[-1]) if s not in seen]
        if not nxt:
            break
        s = max(nxt, key=lambda e: (sharp.get(e, 0.0), e.getLength()))
        seq.append(s)
        seen.add(s)
        length += s.getLength()
    while length < min_len:
        prv = [e for e in seq[0].getIncoming() if _drivable(e) and e not in seen and seq[0] in _successors(e)]
        if not prv:
            break
        e = max(prv, key=lambda x: (sharp.get(x, 0.0), x.getLength()))
        seq.insert(0, e)
        seen.add(e)
        length += e.getLength()
    return seq


def auto_route(net, entry: NetworkEntry, min_length_m: float = AUTO_MIN_LENGTH_M) -> RouteSpec:
    """A connected, drivable route through the network's sharpest curves.

    Drivable: normal edges with a lane a passenger car (or vip) may use, connections that are not
    turn-arounds. Candidates: the shortest circuit through each of the sharpest edges (closed routes) and a
    route grown from each of them into its sharpest neighbours (open routes), each at least
    ``min_length_m`` long. Every candidate is smoothed exactly like the run's reference path and scored on
    the *smoothed* curvature (not raw polyline corners): candidates whose tightest smoothed radius is
    drivable (>= the network's minimum radius, default 8 m) win by their tightest radius, then by total
    turning; circuits are preferred at equal radius (they can be driven for several laps).
    """
    edges = [e for e in net.getEdges(withInternal=False) if _drivable(e)]
    if not edges:
        raise UserError(f"network {entry.name} has no drivable road (no lane allows "
                        f"{' or '.join(DRIVABLE_VCLASSES)})")
    sharp = {e: _edge_sharpness(e) for e in edges}
    seeds = sorted(edges, key=lambda e: (-sharp[e], e.getID()))[:AUTO_MAX_CANDIDATES]
    total = sum(e.getLength() for e in edges)
    cands: dict[tuple, bool] = {}
    for s in seeds:
        cyc = _shortest_cycle(s, max_len=max(20 * min_length_m, total + 1.0))
        if cyc and sum(e.getLength() for e in cyc) >= min_length_m:
            ids = [e.getID() for e in cyc]
            k = ids.index(min(ids))
            cands.setdefault(tuple(ids[k:] + ids[:k]), True)
        seq = _greedy_open(s, sharp, min_length_m)
        if sum(e.getLength() for e in seq) >= min_length_m:
            cands.setdefault(tuple(e.getID() for e in seq), False)
    min_r = entry.min_radius_m or FILE_NET_MIN_RADIUS_M
    best = None
    last_err = ""
    for ids, closed in list(cands.items())[: 2 * AUTO_MAX_CANDIDATES]:
        if closed:  # start the circuit on its longest edge, where the ego can settle before a corner
            k = max(range(len(ids)), key=lambda i: net.getEdge(ids[i]).getLength())
            ids = ids[k:] + ids[:k]
        rs = RouteSpec("auto", ids, start_s_m=10.0, closed=closed)
        try:
            _geom, path, _ = route_path(entry, net, rs)
        except UserError as exc:
            last_err = str(exc)
            continue
        k = np.abs(path.col(PathCol.KAPPA_1PM))
        if not closed:  # the free ends of an open spline are not corners
            s = path.s_m
            k = k[(s > 20.0) & (s < path.length_m - 20.0)]
        if k.size == 0:
            continue
        r_min = 1.0 / max(float(k.max()), 1e-12)
        turning = float(np.sum(k) * path.ds_m)
        drivable = r_min >= min_r * 0.999
        score = (drivable, round(-r_min, 1), closed, turning)
        if best is None or score > best[0]:
            best = (score, rs, r_min, path.length_m)
    if best is None:
        raise UserError(f"network {entry.name} has no drivable route of at least {min_length_m:g} m"
                        + (f" ({last_err})" if last_err else ""))
    (drivable, *_), rs, r_min, length = best
    if not drivable:
        raise UserError(f"network {entry.name} has no drivable route: the best candidate "
                        f"({rs.edges[0]} ... {rs.edges[-1]}) has a {r_min:.1f} m corner, under the "
                        f"{min_r:g} m minimum radius")
    note = (f"auto: {'circuit' if rs.closed else 'open route'} of {len(rs.edges)} edges, "
            f"{length:.0f} m, tightest smoothed radius {r_min:.1f} m")
    return RouteSpec("auto", rs.edges, rs.start_s_m, rs.lane, 1, rs.closed, note)
