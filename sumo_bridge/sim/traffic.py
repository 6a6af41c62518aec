"""Where the background traffic starts: a pure, seeded placement along the route (no SUMO here).

:func:`place_traffic` is used by ``sumo_bridge.sumo.backend`` to insert the vehicles; keeping it pure lets
its guarantees (count, spacing, clearance to the ego) be tested over many seeds without SUMO.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import UserError

EGO_CLEARANCE_M = 25.0
"""No background vehicle starts closer than this to the ego, along the route, on any lane."""
END_CLEARANCE_M = 20.0
"""On an open route the last this many metres are left free (vehicles there would leave at once)."""


def _lane_sets(lanes: Sequence) -> list[tuple[int, ...]]:
    """Per edge, the lane indices vehicles may start on: an int n means lanes 0..n-1, else the indices."""
    return [tuple(range(int(x))) if isinstance(x, (int, np.integer)) else tuple(int(k) for k in x) for x in lanes]


def traffic_lanes(net_lengths, lanes, s_ego: float, lap_m: float | None = None) -> list[list[tuple[float, float]]]:
    """For each lane index k, the route intervals [s0, s1] where background vehicles may start on lane
    k: the edges that have that lane (``lanes``: per edge a lane count, or the usable lane indices, e.g.
    those the vehicle class may use), 1 m clear of each edge's ends, EGO_CLEARANCE_M clear of the ego.

    Open route (``lap_m`` None): the route's last END_CLEARANCE_M are left out. Closed circuit: the edges
    are one lap of ``lap_m`` metres and the clearance to the ego (at ``s_ego`` modulo the lap) is measured
    around the lap, both ways."""
    sets = _lane_sets(lanes)
    cum = np.concatenate([[0.0], np.cumsum(net_lengths)])
    n_lanes = max((max(s) + 1 for s in sets if s), default=0)
    out: list[list[tuple[float, float]]] = [[] for _ in range(n_lanes)]
    if lap_m is None:
        end, egos = cum[-1] - END_CLEARANCE_M, [s_ego]
    else:
        se = float(s_ego) % lap_m
        end, egos = cum[-1], [se - lap_m, se, se + lap_m]
    for j, (length, ks) in enumerate(zip(net_lengths, sets)):
        pieces = [(cum[j] + 1.0, min(cum[j] + length - 1.0, end))]
        for e in egos:  # cut the ego's clearance out of the edge
            nxt = []
            for p, q in pieces:
                nxt += [(p, min(q, e - EGO_CLEARANCE_M)), (max(p, e + EGO_CLEARANCE_M), q)]
            pieces = [(p, q) for p, q in nxt if q > p]
        for k in ks:
            out[k].extend(pieces)
    return out


def place_traffic(n: int, seed: int, net_lengths, lanes, s_ego: float, space_m: float,
                  lap_m: float | None = None) -> list[tuple[float, int]]:
    """Seeded start points of ``n`` background vehicles: [(s along the route [m], lane index)].

    Each lane index gets its share (one at a time to the lane with the most room per vehicle); its usable
    length (:func:`traffic_lanes`) is cut into equal slots, and each vehicle starts at a random point of
    its slot that leaves at least ``space_m`` to the next one, so every vehicle can be inserted at once.
    On a closed circuit (``lap_m``: the lap length, ``net_lengths`` and ``lanes`` of one lap) every start
    is on that one lap, so the spacing and the clearance to the ego hold around it. Raises UserError when
    ``n`` does not fit."""
    ivs = traffic_lanes(net_lengths, lanes, s_ego, lap_m)
    usable = [sum(q - p for p, q in iv) for iv in ivs]
    cap = sum(int(u // space_m) for u in usable)
    if n > cap:
        raise UserError(f"traffic {n} does not fit on the route: at most {cap} vehicles "
                        f"({space_m:.1f} m each on {sum(usable):.0f} m of lanes"
                        + (" of one lap" if lap_m is not None else "") + ")")
    per = [0] * len(ivs)
    for _ in range(n):
        k = max(range(len(ivs)), key=lambda i: (usable[i] / (per[i] + 1), -i))
        per[k] += 1
    rng = np.random.default_rng(seed)
    out = []
    for k, (iv, m) in enumerate(zip(ivs, per)):
        if m == 0:
            continue
        slot = usable[k] / m
        bounds = np.cumsum([q - p for p, q in iv])
        for i in range(m):
            u = i * slot + float(rng.uniform(0.0, slot - space_m))
            r = int(np.searchsorted(bounds, u, side="right"))
            r = min(r, len(iv) - 1)
            before = bounds[r - 1] if r > 0 else 0.0
            out.append((iv[r][0] + (u - before), k))
    return out

