"""What the traffic side hands the loop: the per-step :class:`TrafficContext`, the :class:`TrafficBackend`
protocol and the offline :class:`NullBackend` (re-exported by :mod:`.loop`, where they are used)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from .setup import RunSetup

DRIFT_FAULT_M = 0.01
"""SUMO's pose farther than this from the model's counts as drift (``n_drift_over_1cm``)."""


@dataclass(frozen=True, slots=True)
class TrafficContext:
    """What the traffic side reports after one SUMO step. Names match the results columns.

    ``v_cap_mps``: SUMO's car-following speed behind the ego's leader when it is below the ego's speed
    (inf: no constraint); ``collisions``: collisions of the ego this step; ``sumo_lane_pos_m``: the ego's
    position on its SUMO lane [m]; ``off_route``: why SUMO no longer holds the ego on its route ("" while
    it does: on a route edge or junction lane at a valid lane position, with the leader range ahead on its
    route), the coupling health check of every step; ``fault``: a SUMO-side fault ("" if none),
    ``fatal``: the run cannot go on (the ego is gone). Safety: ``leader_gap_m`` the bumper-to-bumper gap
    to the leader (``gap_front_m`` is SUMO's, after the ego's minGap), ``ttc_s`` the time to collision
    with it while closing in (NaN otherwise); ``n_vehicles``: vehicles in SUMO's network, the ego included.
    Traffic rules (``sumo_bridge.sumo.rules``): ``next_link_m`` / ``next_link_state`` the next junction link
    that may make the ego stop (distance to its stop line, state code), ``red_light_violation`` /
    ``right_of_way_violation`` what the ego violated on this step ("" if nothing).
    """

    sumo_time_s: float = math.nan
    sumo_x_m: float = math.nan
    sumo_y_m: float = math.nan
    sumo_drift_m: float = math.nan
    v_cap_mps: float = math.inf
    gap_front_m: float = math.nan
    collisions: int = 0
    sumo_lane_pos_m: float = math.nan
    off_route: str = ""
    fault: str = ""
    fatal: bool = False
    leader_gap_m: float = math.nan
    ttc_s: float = math.nan
    n_vehicles: float = math.nan
    next_link_m: float = math.nan
    next_link_state: float = math.nan
    red_light_violation: str = ""
    right_of_way_violation: str = ""


NO_TRAFFIC = TrafficContext()


class TrafficBackend(Protocol):
    """The traffic side of the loop (SUMO, or nothing)."""

    name: str

    def start(self, setup: RunSetup, pose0: tuple[float, float, float]) -> None:
        """Set up the traffic and put the ego at ``pose0`` (CG x [m], y [m], yaw [rad])."""

    def step(self, t_s: float, pose: tuple[float, float, float], vx_mps: float, s_m: float) -> TrafficContext:
        """Write the ego's pose and speed, advance one SUMO step, report back."""

    def close(self) -> None:
        """Release the traffic side (always called)."""


class NullBackend:
    """No traffic, no SUMO: the same loop offline (tests, pure-numerics studies)."""

    name = "null"

    def start(self, setup: RunSetup, pose0) -> None:
        pass

    def step(self, t_s, pose, vx_mps, s_m) -> TrafficContext:
        return NO_TRAFFIC

    def close(self) -> None:
        pass


def one_line(exc: BaseException) -> str:
    """An exception's message folded to one line (its type name if it has none)."""
    text = " ".join(str(exc).split())
    return text or type(exc).__name__
