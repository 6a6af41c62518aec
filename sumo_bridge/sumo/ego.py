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


# keepRoute=3: map onto the ego's own route (bit 0) and keep the exact position, lateral offset
# included (bit 1). Route-bound mapping matters where the route passes near itself.
KEEP_ROUTE = 3


def push_ego(api, ego_id: str, x_m: float, y_m: float, psi_rad: float, vx_mps: float, d_bumper_m: float,
             edge_hint: str = "") -> None:
    """moveToXY at the front bumper with SUMO's angle, then setSpeed so followers see the true speed."""
    bx, by = cog_to_bumper(x_m, y_m, psi_rad, d_bumper_m)
    api.vehicle.moveToXY(ego_id, edge_hint, -1, bx, by, to_sumo_angle_deg(psi_rad), KEEP_ROUTE)
    api.vehicle.setSpeed(ego_id, max(vx_mps, 0.0))
