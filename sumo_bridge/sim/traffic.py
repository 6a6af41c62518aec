"""Where the background traffic starts: a pure, seeded placement along the route (no SUMO here).

:func:`place_traffic` is used by ``sumo_bridge.sumo.backend`` to insert the vehicles; keeping it pure lets
its guarantees (count, spacing, clearance to the ego) be tested over many seeds without SUMO.
"""

from __future__ import annotations

import numpy as np

from ..errors import UserError

EGO_CLEARANCE_M = 25.0
"""No background vehicle starts closer than this to the ego, along the route, on any lane."""


def traffic_lanes(net_lengths, lanes, s_ego: float) -> list[list[tuple[float, float]]]:
    """For each lane index k, the route intervals [s0, s1] where background vehicles may start on lane
    k: the edges that have that lane, 1 m clear of each edge's ends, EGO_CLEARANCE_M clear of the ego,
    the route's last 20 m left out."""
    cum = np.concatenate([[0.0], np.cumsum(net_lengths)])
    end = cum[-1] - 20.0
    out: list[list[tuple[float, float]]] = [[] for _ in range(max(lanes))]
    for j, (length, nl) in enumerate(zip(net_lengths, lanes)):
        a, b = cum[j] + 1.0, min(cum[j] + length - 1.0, end)
        pieces = [(a, min(b, s_ego - EGO_CLEARANCE_M)), (max(a, s_ego + EGO_CLEARANCE_M), b)]
        for k in range(nl):
            out[k].extend((p, q) for p, q in pieces if q > p)
    return out


def place_traffic(n: int, seed: int, net_lengths, lanes, s_ego: float, space_m: float):
    """Seeded start points of ``n`` background vehicles: [(s along the route [m], lane index)].

    Each lane index gets its share (one at a time to the lane with the most room per vehicle); its usable
    length is cut into equal slots, and each vehicle starts at a random point of its slot that leaves at
    least ``space_m`` to the next one, so every vehicle can be inserted at once. Raises UserError when
    ``n`` does not fit."""
    ivs = traffic_lanes(net_lengths, lanes, s_ego)
    usable = [sum(q - p for p, q in iv) for iv in ivs]
    cap = sum(int(u // space_m) for u in usable)
    if n > cap:
        raise UserError(f"traffic {n} does not fit on the route: at most {cap} vehicles "
                        f"({space_m:.1f} m each on {sum(usable):.0f} m of lanes)")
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
