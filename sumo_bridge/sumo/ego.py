"""Writing the ego's pose into SUMO and reading it back (sumo-coupling.md 3.1, 5.2).

SUMO positions a vehicle by the centre of its front bumper and uses navigational degrees
(0 = north, clockwise); the model uses the CG and ENU yaw (0 = +x, counter-clockwise).
"""

from __future__ import annotations

import math


def to_sumo_angle_deg(psi_rad: float) -> float:
    """ENU yaw [rad] -> SUMO navigational angle [deg], in [0, 360)."""
    return (90.0 - math.degrees(psi_rad)) % 360.0


def from_sumo_angle_deg(angle_deg: float) -> float:
    """SUMO navigational angle [deg] -> ENU yaw [rad], in (-pi, pi]."""
    a = math.radians(90.0 - angle_deg)
    return math.atan2(math.sin(a), math.cos(a))


def cog_to_bumper(x_m: float, y_m: float, psi_rad: float, d_m: float) -> tuple[float, float]:
    """Front-bumper centre of a vehicle whose CG is at (x, y) with yaw psi; d = CG-to-bumper [m]."""
    return x_m + d_m * math.cos(psi_rad), y_m + d_m * math.sin(psi_rad)


def bumper_to_cog(x_m: float, y_m: float, psi_rad: float, d_m: float) -> tuple[float, float]:
    return x_m - d_m * math.cos(psi_rad), y_m - d_m * math.sin(psi_rad)


# moveToXY's keepRoute bits: 1 = map onto the vehicle's route only, 2 = keep the exact position (lateral
# offset included; off the network if no lane is near), 4 = ignore lane permissions. Whatever the bits,
# SUMO keeps the exact x/y and angle written; the bits decide the lane and lane position it maps the ego to.
KEEP_ROUTE_HINTED = 2
"""keepRoute 2 with the lane the ego drives on as the hint: SUMO weighs every lane near the point (distance,
angle, the hint, being on the route) among those the point is perpendicular to, so it follows the ego from
one lane onto the next at their joint and, unlike keepRoute 3, never onto another point of a lane or route
that comes near itself (the paper track's loop). Where no lane is perpendicular to the point (a joint that
turns or does not meet, with the bumper to the side) it would take the ego off the network:
KEEP_ROUTE_ON_ROUTE is used there (``lanemap.LaneMap.route_bound``). Measured on every catalogue network,
README "The loop crosses itself"."""
KEEP_ROUTE_ON_ROUTE = 3
"""keepRoute 3 (the route's lanes only, the nearest wins, exact position) where keepRoute 2 can find no lane
the point is perpendicular to: just before and after a lane joint (it would put the ego off the network for
a step) and at the end of an open route (not the road beyond it)."""
KEEP_ROUTE_FALLBACK = 2
MATCH_FALLBACK_M = 100.0
"""When no lane lies within the match distance (the ego far off its road) the pose is written once more with
keepRoute 2 and SUMO's default 100 m: the ego leaves SUMO's network there (the coupling check says so)
instead of the write-back failing."""


def push_ego(api, ego_id: str, x_m: float, y_m: float, psi_rad: float, vx_mps: float, d_bumper_m: float,
             edge_hint: str = "", lane_hint: int = -1, keep_route: int = KEEP_ROUTE_HINTED,
             match_m: float = MATCH_FALLBACK_M) -> None:
    """moveToXY at the front bumper with SUMO's angle, the lane the ego drives on as the hint (edge id and
    lane index), then setSpeed so followers see the true speed."""
    bx, by = cog_to_bumper(x_m, y_m, psi_rad, d_bumper_m)
    angle = to_sumo_angle_deg(psi_rad)
    try:
        api.vehicle.moveToXY(ego_id, edge_hint, lane_hint, bx, by, angle, keep_route, match_m)
    except Exception as exc:  # no lane within match_m: off the network rather than a failed write-back
        if "Could not map" not in str(exc):
            raise
        api.vehicle.moveToXY(ego_id, "", -1, bx, by, angle, KEEP_ROUTE_FALLBACK, MATCH_FALLBACK_M)
    api.vehicle.setSpeed(ego_id, max(vx_mps, 0.0))
