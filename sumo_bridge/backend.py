"""SumoBackend: the ego and its traffic inside a running SUMO (libsumo or TraCI)."""

from __future__ import annotations

import math

import numpy as np

from .ego import bumper_to_cog, push_ego
from .session import sumo_command

EGO = "ego"
EGO_TYPE = "ego_type"
BG_TYPE = "bg_type"
ROUTE = "ego_route"


class SumoBackend:
    """Implements the loop's TrafficBackend with a real SUMO.

    ``start`` launches SUMO (one per process), adds the ego on the route and ``traffic`` seeded background
    vehicles on the route's roads; ``step`` writes the ego pose, steps SUMO, reads the pose back and the
    car-following speed behind the ego's leader.
    """

    name = "sumo"

    def __init__(self, api_name: str = "libsumo", gui: bool = False, leader_range_m: float = 200.0):
        self.api_name = api_name
        self.gui = gui
        self.leader_range_m = leader_range_m
        self.api = None
        self._session = None

    # ------------------------------------------------------------------ set-up
    def start(self, setup, pose0) -> None:
        from .session import sumo_session

        sc = setup.scenario
        cmd = sumo_command(setup.net_file, sc.sumo_step_s, sc.seed, gui=self.gui)
        self._session = sumo_session(cmd, self.api_name)
        api = self.api = self._session.__enter__()
        self.setup = setup
        self.d_bumper = setup.vehicle.cog_to_bumper_m
        edges = list(setup.route_edges)
        api.route.add(ROUTE, edges)
        api.vehicletype.copy("DEFAULT_VEHTYPE", EGO_TYPE)
        api.vehicletype.setLength(EGO_TYPE, setup.vehicle.length_m)
        api.vehicletype.setWidth(EGO_TYPE, setup.vehicle.width_m)
        api.vehicletype.setColor(EGO_TYPE, (255, 40, 40, 255))
        api.vehicletype.copy("DEFAULT_VEHTYPE", BG_TYPE)
        vclass = setup.path.info.get("vclass", "passenger")  # issue 6: race tracks allow only vip
        if vclass != "passenger":
            api.vehicletype.setVehicleClass(EGO_TYPE, vclass)
            api.vehicletype.setVehicleClass(BG_TYPE, vclass)
        if sc.mu is not None:
            for lid in setup.lane_ids:
                api.lane.setFriction(lid, float(sc.mu))
        for lid, fr in setup.info.get("lane_friction", {}).items():  # sc.mu_profile (loop.prepare)
            api.lane.setFriction(lid, float(fr))
        # the lane and edge of every path grid point, for moveToXY's edge hint
        self.edge_of = [lid.rsplit("_", 1)[0] for lid in setup.lane_ids]
        self._add_traffic(setup, edges)
        api.vehicle.add(EGO, ROUTE, typeID=EGO_TYPE, depart="now", departPos="0", departSpeed="0",
                        departLane="0")
        api.vehicle.setSpeedMode(EGO, 0)
        api.vehicle.setLaneChangeMode(EGO, 0)
        x, y, psi = pose0
        push_ego(api, EGO, x, y, psi, setup.path.at(setup.start_s_m, 6), self.d_bumper, "")
        api.simulationStep()
        self.t0 = api.simulation.getTime()
        # the ego's SUMO route is kept to a horizon ahead of it: moveToXY's route-bound map matching
        # (keepRoute bit 0) scans the route, so a full 3 km route costs 1.5-2x per step (measured)
        self.edges = edges
        self.edge_len = [api.lane.getLength(f"{e}_0") for e in edges]
        self.route_pos = -1
        self._trim_route()

    ROUTE_HORIZON_M = 500.0

    def _trim_route(self) -> None:
        """setRoute(ego, the route from its current edge to ROUTE_HORIZON_M ahead) when it changed edge."""
        api = self.api
        cur = api.vehicle.getRoadID(EGO)
        if not cur or cur.startswith(":") or (0 <= self.route_pos < len(self.edges) and self.edges[self.route_pos] == cur):
            return
        try:
            i = self.edges.index(cur, max(self.route_pos, 0))
        except ValueError:
            return
        j, length = i + 1, self.edge_len[i]
        while j < len(self.edges) and length < self.ROUTE_HORIZON_M:
            length += self.edge_len[j]
            j += 1
        api.vehicle.setRoute(EGO, self.edges[i:j])
        self.route_pos = i

    def _add_traffic(self, setup, edges) -> None:
        add_traffic(self.api, setup.scenario.traffic, setup.scenario.seed, edges, setup.start_s_m)


    # ------------------------------------------------------------------ per step
    def step(self, t_s, pose, vx_mps, s_m):
        api = self.api
        x, y, psi = pose
        try:
            push_ego(api, EGO, x, y, psi, vx_mps, self.d_bumper, "")
        except Exception as exc:  # the ego is gone (removed, arrived) or SUMO refused the pose
            return {"sumo_time_s": api.simulation.getTime() - self.t0, "collisions": 0, "sumo_x_m": math.nan,
                    "sumo_y_m": math.nan, "drift_m": math.nan, "v_cap_mps": math.inf, "gap_m": math.nan,
                    "fault": f"ego could not be moved: {str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__}",
                    "fatal": True}
        api.simulationStep()
        fault = ""
        fatal = False
        out = {"sumo_time_s": api.simulation.getTime() - self.t0, "collisions": 0}
        try:
            bx, by = api.vehicle.getPosition(EGO)
        except Exception:
            out.update(sumo_x_m=math.nan, sumo_y_m=math.nan, drift_m=math.nan, v_cap_mps=math.inf,
                       gap_m=math.nan, fault="ego removed by SUMO", fatal=True)
            return out
        self._trim_route()
        if EGO in api.simulation.getStartingTeleportIDList():
            fault, fatal = "ego teleported by SUMO", True
        sx, sy = bumper_to_cog(bx, by, psi, self.d_bumper)
        out["sumo_x_m"], out["sumo_y_m"] = sx, sy
        out["drift_m"] = math.hypot(sx - x, sy - y)
        v_cap = math.inf
        gap = math.nan
        lead = api.vehicle.getLeader(EGO, self.leader_range_m)
        if lead and lead[0]:
            lid, gap = lead
            try:
                v_follow = api.vehicle.getFollowSpeed(EGO, vx_mps, max(gap, 0.0), api.vehicle.getSpeed(lid),
                                                      api.vehicle.getDecel(lid), lid)
            except Exception:
                v_follow = math.inf
            # SUMO's follow speed is also bounded by the ego type's acceleration over one step; only its
            # braking part is a constraint for the ego (our own profile sets how fast it accelerates)
            if v_follow < vx_mps:
                v_cap = v_follow
        out["v_cap_mps"] = v_cap
        out["gap_m"] = gap
        if api.simulation.getCollidingVehiclesNumber() > 0:
            n = 0
            for c in api.simulation.getCollisions():
                if EGO in (c.collider, c.victim):
                    n += 1
            out["collisions"] = n
            if n:
                fault = fault or "collision with traffic"
        out["fault"] = fault
        out["fatal"] = fatal
        return out

    def close(self) -> None:
        if self._session is not None:
            try:
                self._session.__exit__(None, None, None)
            finally:
                self._session = None


def add_traffic(api, n: int, seed: int, edges, s_ego: float) -> None:
    """``n`` background vehicles at seeded uniform positions along the route (random lane, desired
    speed), each on the rest of the route from its edge, 25 m clear of the ego. Vehicles that cannot be
    inserted at once wait, as SUMO does with any blocked insertion."""
    if n <= 0:
        return
    net_lengths = [api.lane.getLength(f"{e}_0") for e in edges]
    lanes = [api.edge.getLaneNumber(e) for e in edges]
    cum = np.concatenate([[0.0], np.cumsum(net_lengths)])
    total = cum[-1]
    rng = np.random.default_rng(seed)
    lo, hi = 0.0, total - 20.0
    placed = 0
    tries = 0
    while placed < n and tries < 50 * n:
        tries += 1
        s = float(rng.uniform(lo, hi))
        if abs(s - s_ego) < 25.0:
            continue
        j = int(np.searchsorted(cum, s, side="right") - 1)
        j = min(max(j, 0), len(edges) - 1)
        pos = s - cum[j]
        if pos < 1.0 or pos > net_lengths[j] - 1.0:
            continue
        lane = int(rng.integers(0, lanes[j]))
        vid = f"bg{placed:03d}"
        rid = f"r_{vid}"
        api.route.add(rid, edges[j:])
        api.vehicle.add(vid, rid, typeID=BG_TYPE, depart="now", departPos=f"{pos:.2f}",
                        departLane=str(lane), departSpeed="desired")
        placed += 1
