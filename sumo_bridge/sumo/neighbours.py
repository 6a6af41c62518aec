"""The traffic around the ego, recorded during a run (opt-in): ``neighbours.csv`` in the run's folder, what
``lateral-study animate`` draws around the ego.

SUMO finds the vehicles within a radius of the ego itself (a context subscription on the ego: one spatial
query per SUMO step inside SUMO, delivered with the step's reply over TraCI), and every ``period_s`` the
recorder keeps their body centre, heading, size and speed. SUMO positions a vehicle by its front bumper
with a navigational angle (0 = north, clockwise); the file holds the centre of the body and the ENU yaw, as
the time series does for the ego.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..sim.results import atomic_write_text, csv_text
from .ego import from_sumo_angle_deg

NEIGHBOUR_COLUMNS: tuple[str, ...] = ("t_s", "id", "x_m", "y_m", "psi_rad", "length_m", "width_m", "vx_mps")
"""``neighbours.csv``: one row per vehicle within the radius per recorded step. ``t_s`` the run's time (as
in the time series), ``x_m, y_m`` the centre of the vehicle's body, ``psi_rad`` its ENU yaw, ``vx_mps`` its
speed."""

DEFAULT_PERIOD_S = 0.05
"""Recording period [s]: 20 frames per simulated second, what an animation at real time shows."""

NEIGHBOURS_FILE = "neighbours.csv"


class NeighbourRecorder:
    """A traffic backend (``SumoBackend``) that also records the vehicles within ``radius_m`` of the ego every
    ``period_s`` into ``path`` (written when the run ends, whatever the end). Everything else is the wrapped
    backend's."""

    def __init__(self, inner, radius_m: float, path: Path, period_s: float = DEFAULT_PERIOD_S):
        if not (radius_m > 0 and math.isfinite(radius_m)):
            raise ValueError(f"neighbour radius must be > 0 m, got {radius_m}")
        self.inner = inner
        self.radius_m = float(radius_m)
        self.period_s = float(period_s)
        self.path = Path(path)
        self.rows: list[tuple] = []
        self._next_t = 0.0
        self._vars = None

    def __getattr__(self, name):  # leader_ids, api, setup, ...: the wrapped backend's
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    @property
    def name(self) -> str:
        return self.inner.name

    def start(self, setup, pose0) -> None:
        import traci.constants as tc

        self.inner.start(setup, pose0)
        self._vars = (tc.VAR_POSITION, tc.VAR_ANGLE, tc.VAR_LENGTH, tc.VAR_WIDTH, tc.VAR_SPEED)
        self.ego_id = getattr(self.inner, "ego_id", "ego")
        self.inner.api.vehicle.subscribeContext(self.ego_id, tc.CMD_GET_VEHICLE_VARIABLE, self.radius_m,
                                                list(self._vars))
        self._next_t = 0.0

    def step(self, t_s, pose, vx_mps, s_m):
        ctx = self.inner.step(t_s, pose, vx_mps, s_m)
        if t_s + 1e-9 >= self._next_t and not ctx.fatal:
            self._record(t_s)
            self._next_t = (math.floor(t_s / self.period_s + 1e-6) + 1) * self.period_s
        return ctx

    def _record(self, t_s: float) -> None:
        try:
            got = self.inner.api.vehicle.getContextSubscriptionResults(self.ego_id)
        except Exception:  # the ego is gone: nothing around it
            return
        pos, ang, length, width, speed = self._vars
        for vid in sorted(got):
            if vid == self.ego_id:
                continue
            v = got[vid]
            (bx, by), a, ln = v[pos], v[ang], v[length]
            h = math.radians(a)  # the heading's unit vector in SUMO's angle is (sin a, cos a)
            self.rows.append((t_s, vid, bx - 0.5 * ln * math.sin(h), by - 0.5 * ln * math.cos(h),
                              from_sumo_angle_deg(a), ln, v[width], v[speed]))

    def close(self) -> None:
        try:
            self.inner.close()
        finally:
            atomic_write_text(self.path, csv_text(NEIGHBOUR_COLUMNS, self.rows))


__all__ = ["NeighbourRecorder", "NEIGHBOUR_COLUMNS", "NEIGHBOURS_FILE", "DEFAULT_PERIOD_S"]
