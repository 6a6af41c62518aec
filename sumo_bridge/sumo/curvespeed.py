"""Traffic that respects curves (``traffic_speed = "feasible"``): the SUMO speed limits of the route's lanes,
capped where the curvature allows less.

SUMO does not slow its vehicles for curvature inside an edge (only for junction turns, and only by
netconvert's turn-speed option): on a circuit hairpin its cars keep the lane limit (31.8 m/s, about 10 g,
measured on a race circuit). Here each lane of the route's edges (and of its junction edges) gets

    v_lane = min over the lane of sqrt(a mu g / |kappa_i|) / f_max,    kappa_i = kappa / (1 - d_i kappa)

with ``a`` the scenario's friction margin (the ego's own profile uses the same), ``mu`` the lane's friction,
``kappa`` the reference path's curvature on the route lane, ``d_i`` the lateral offset of lane i from the
route lane (left positive: a lane on the inside of a curve is tighter) and ``f_max`` the largest speed
factor a background car draws (its type's mean times 1 + 3 deviations), since SUMO's drivers drive the lane
limit times their speed factor. A lane keeps its own limit where that is lower.
"""

from __future__ import annotations

import math

import numpy as np

from vehiclemodel.params import G_MPS2
from vehiclemodel.path import PathCol

from .lanemap import LaneMap

SPEED_FACTOR_SIGMAS = 3.0
"""A background car's speed factor is taken to be at most its type's mean x (1 + this x the deviation)."""


def lane_curve_speeds(path, lanes: LaneMap, lane_width_m, friction_margin: float) -> dict[str, dict[int, float]]:
    """{edge id: {lane index: speed [m/s]}}: the curvature speed (before the speed-factor division) of each
    lane of every edge the route's lanes lie on, from the path stretch of the route lane on that edge.
    ``lane_width_m(edge, index)`` gives a lane's width [m]."""
    k = np.abs(path.col(PathCol.KAPPA_1PM))
    kap = path.col(PathCol.KAPPA_1PM)
    mu = path.col(PathCol.MU)
    out: dict[str, dict[int, float]] = {}
    gl = lanes.grid_lane
    for j, (edge, r) in enumerate(lanes.edges):
        sel = np.flatnonzero(gl == j) if gl is not None else np.array([], dtype=np.int64)
        if sel.size == 0 or not np.any(k[sel] > 1e-9):
            continue
        widths = lane_width_m(edge)
        speeds = out.setdefault(edge, {})
        for i, w_i in enumerate(widths):
            # lane i's centre lies d to the left of the route lane r's (SUMO numbers lanes from the right)
            if i > r:
                d = 0.5 * widths[r] + sum(widths[r + 1:i]) + 0.5 * w_i
            elif i < r:
                d = -(0.5 * widths[r] + sum(widths[i + 1:r]) + 0.5 * w_i)
            else:
                d = 0.0
            ki = np.abs(kap[sel] / np.maximum(1.0 - d * kap[sel], 1e-3))
            v = np.sqrt(friction_margin * mu[sel] * G_MPS2 / np.maximum(ki, 1e-12))
            speeds[i] = min(speeds.get(i, math.inf), float(v.min()))
    return out


def apply_curve_speeds(api, setup, lanes: LaneMap, bg_type: str) -> int:
    """Cap the SUMO speed limit of every lane of the route's edges (``lane_curve_speeds``) for the
    background type's largest speed factor; returns the number of lanes lowered."""
    mean = float(api.vehicletype.getSpeedFactor(bg_type))
    dev = float(api.vehicletype.getSpeedDeviation(bg_type))
    f_max = max(mean * (1.0 + SPEED_FACTOR_SIGMAS * dev), 1e-3)

    def widths(edge: str) -> list[float]:
        return [api.lane.getWidth(f"{edge}_{i}") for i in range(api.edge.getLaneNumber(edge))]

    caps = lane_curve_speeds(setup.path, lanes, widths, setup.scenario.friction_margin)
    n = 0
    for edge, per_lane in caps.items():
        for i, v in per_lane.items():
            lid = f"{edge}_{i}"
            v_cap = v / f_max
            if v_cap < api.lane.getMaxSpeed(lid):
                api.lane.setMaxSpeed(lid, v_cap)
                n += 1
    return n


__all__ = ["lane_curve_speeds", "apply_curve_speeds", "SPEED_FACTOR_SIGMAS"]
