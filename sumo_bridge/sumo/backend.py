"""SumoBackend: the ego and its traffic inside a running SUMO (libsumo or TraCI)."""

from __future__ import annotations

import math
import time

import numpy as np

from vehiclemodel.path import PathCol

from ..sim.loop import DRIFT_FAULT_M, TrafficContext, one_line
from ..sim.traffic import place_traffic
from .demand import SumoFiles, sumo_command_extra
from .ego import KEEP_ROUTE_HINTED, KEEP_ROUTE_ON_ROUTE, bumper_to_cog, from_sumo_angle_deg, push_ego
from .curvespeed import apply_curve_speeds
from .lanemap import LaneMap
from .outputs import end_ego_trip, run_outputs, settle_log
from .rules import TrafficRules
from .session import GuiOptions, sumo_command, sumo_session
from .warmup import Warmup, config_step_s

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
    outputs = None  # sumo.outputs.SumoOutputs of the run (its folder's SUMO outputs and sumo.log), or None
    note = None  # called with each note line (an overridden option of the user's configuration) at start
    should_stop = None  # () -> bool: the run's stop flag (Ctrl-C, SIGTERM), read between warm-up chunks
    warmup_progress = None  # sumo.warmup.Progress: the warm-up's progress line, or None

    def __init__(self, api_name: str = "libsumo", gui: "bool | GuiOptions" = False, leader_range_m: float = 200.0,
                 subscriptions: bool | None = None):
        self.api_name = api_name
        self.gui = gui
        self.gui_opts = gui if isinstance(gui, GuiOptions) else (GuiOptions() if gui else None)
        self.leader_range_m = leader_range_m
        # TraCI only: subscriptions deliver the per-step reads with the step's reply, saving 5 socket round
        # trips a step (about 0.4 ms with 50 vehicles). Through libsumo they gain nothing measurable, and
        # its simulationStep raises once a subscribed ego is gone, so libsumo always reads directly.
        if subscriptions and api_name != "traci":
            raise ValueError("subscriptions are used with the TraCI backend only")
        self.subscriptions = (api_name == "traci") if subscriptions is None else bool(subscriptions)
        self.api = None
        self._session = None
        self._decel: dict[str, float] = {}
        self.leader_ids: set[str] = set()  # every vehicle that led the ego during the run

    # ------------------------------------------------------------------ set-up
    def start(self, setup, pose0) -> None:
        sc = setup.scenario
        road = setup.road
        # the user's own scenario (a .sumocfg, route and additional files): its demand runs from SUMO's
        # begin; the ego enters at ego_depart_s (or the begin) and the run's time starts there
        t_insert = max(road.begin_s, road.begin_s if sc.ego_depart_s is None else sc.ego_depart_s)
        files = SumoFiles(routes=road.route_files, additional=road.additional_files, config=road.sumo_config,
                          begin_s=road.begin_s)
        cmd = sumo_command(setup.net_file, sc.sumo_step_s, sc.seed, gui=self.gui_opts or False,
                           lateral_resolution_m=sc.sumo_lateral_resolution_m,
                           extra=sumo_command_extra(files, t_insert + sc.duration_s + 60.0))
        # issue 25: the demand's time before the ego departs, fast and interruptible (sumo/warmup.py)
        self.warmup = Warmup(cmd, road.begin_s, t_insert, sc.sumo_step_s,
                             sc.warmup_step_s or config_step_s(road.sumo_config), road.sumo_config,
                             self.warmup_progress, self.should_stop)
        cmd = cmd + run_outputs(self, road, cmd) + self.warmup.load_options()  # the run's folder: outputs, sumo.log
        self._session = sumo_session(cmd, self.api_name,
                                     keep_gui_open=self.gui_opts is not None and not self.gui_opts.close)
        api = self.api = self._session.__enter__()
        self.setup = setup
        self.warmup.finish(api)  # (the rest) up to t_insert at the run's step, in chunks
        self.d_bumper = setup.vehicle.cog_to_bumper_m
        edges = list(setup.route_edges)
        api.route.add(ROUTE, edges)
        api.vehicletype.copy("DEFAULT_VEHTYPE", EGO_TYPE)
        api.vehicletype.setLength(EGO_TYPE, setup.vehicle.length_m)
        api.vehicletype.setWidth(EGO_TYPE, setup.vehicle.width_m)
        api.vehicletype.setColor(EGO_TYPE, (255, 40, 40, 255))
        add_traffic_type(api, sc)
        vclass = setup.path.info.get("vclass", "passenger")  # issue 6: race tracks allow only vip
        for vt in (EGO_TYPE, BG_TYPE):  # (a user's vType file may have redefined DEFAULT_VEHTYPE)
            if api.vehicletype.getVehicleClass(vt) != vclass:
                api.vehicletype.setVehicleClass(vt, vclass)
        self.ego_min_gap_m = api.vehicletype.getMinGap(EGO_TYPE)
        if sc.mu is not None:
            for lid in setup.lane_ids:
                api.lane.setFriction(lid, float(sc.mu))
        for lid, fr in setup.road.lane_friction.items():  # the network's friction profile sc.mu_profile
            api.lane.setFriction(lid, float(fr))
        self.vclass = vclass
        self.match_m = self._match_distance(setup)
        self.lanes = LaneMap.build(setup.path, setup.lane_ids, setup.lane_idx, api.lane.getShape, api.lane.getLength)
        if sc.traffic_speed == "feasible":  # traffic that respects curves (curvespeed.py)
            apply_curve_speeds(api, setup, self.lanes, BG_TYPE)
        self._add_traffic(setup, edges)
        self.refill = TrafficRefill.for_scenario(api, sc, edges, vclass)
        # issue 19: with no other vehicle loaded and none to come (no refill) the ego stays alone in SUMO
        # and has no leader: its leader query (a search along its lanes, 3-5 us a step) is skipped and its
        # route horizon needs no leader range (_horizon_end, _coupling)
        self.alone = self.refill is None and api.simulation.getMinExpectedNumber() == 0
        api.vehicle.add(EGO, ROUTE, typeID=EGO_TYPE, depart="now", departPos="0", departSpeed="0",
                        departLane=str(lane_index(setup.lane_ids[0]) if setup.lane_ids else 0))
        api.vehicle.setSpeedMode(EGO, 0)
        api.vehicle.setLaneChangeMode(EGO, 0)
        # issue 25: signals and right of way (sumo/rules.py); the links it reads must be on the ego's SUMO route
        self.rules = TrafficRules(api, EGO, setup, self.d_bumper, obey=not sc.ignore_traffic_rules)
        self.alone = self.alone and not self.rules.active
        x, y, psi = pose0
        self._lat = 0.0  # the ego's lateral offset from its SUMO lane centre after the last step [m]
        self._write(x, y, psi, setup.path.at(setup.start_s_m, PathCol.VREF_MPS), setup.start_s_m)
        api.simulationStep()
        self.t0 = api.simulation.getTime()
        if self.subscriptions:
            import traci.constants as tc

            api.vehicle.subscribe(EGO, [tc.VAR_POSITION, tc.VAR_LANE_ID, tc.VAR_LANEPOSITION,
                                        tc.VAR_LANEPOSITION_LAT, tc.VAR_ANGLE])
            if not self.alone:
                api.vehicle.subscribeLeader(EGO, self.leader_range_m)
            api.simulation.subscribe([tc.VAR_TIME, tc.VAR_TELEPORT_STARTING_VEHICLES_IDS,
                                      tc.VAR_COLLIDING_VEHICLES_NUMBER, tc.VAR_ARRIVED_VEHICLES_IDS])
            self._tc = tc
        # the ego's SUMO route is kept to a horizon ahead of it: moveToXY's route-bound map matching
        # (keepRoute 3, at lane joints) scans the route, so a full 3 km route costs 1.5-2x per step (measured)
        self.edges = edges
        self.edge_len = [api.lane.getLength(f"{e}_0") for e in edges]
        self._cum_len = np.concatenate([[0.0], np.cumsum(self.edge_len)])
        self.route_pos = -1
        self.route_end = 0
        self._trusted_prev = True  # the leader is trusted only after a step the coupling check accepted
        self._reset_route = False
        self._n_routes = 0
        self._trim_route(api.vehicle.getRoadID(EGO))
        if self.gui_opts is not None:
            self._gui_follow(x, y)

    def _gui_follow(self, x: float, y: float) -> None:
        """sumo-gui: the view around the ego (GuiOptions.view_m across), then following it."""
        api, h = self.api, 0.5 * self.gui_opts.view_m
        view = api.gui.DEFAULT_VIEW
        api.gui.setBoundary(view, x - h, y - h, x + h, y + h)
        api.gui.trackVehicle(view, EGO)

    ROUTE_HORIZON_M = 500.0
    """The ego's SUMO route spans at least this far from the start of its current edge [m]."""
    LEADER_MARGIN_M = 50.0
    """... and at least the leader range plus this beyond the current edge's end [m], so the leader search
    (which follows the route) sees the whole range from anywhere on the current edge."""

    def _horizon_end(self, i: int) -> int:
        """End (exclusive) of the ego's SUMO route horizon from route edge ``i``: the current edge, the next
        one, then on until ROUTE_HORIZON_M from the current edge's start and leader_range_m +
        LEADER_MARGIN_M beyond its end (or the route's end).

        The next edge is always included: with the current edge alone, moveToXY (keepRoute 3) cannot
        match the ego once it passes the edge's end, and SUMO keeps it on the old edge with an invalid lane
        position (issue 17: any edge longer than the horizon)."""
        n, length, ahead = len(self.edges), self.edge_len[i], 0.0
        if self.alone:
            # issue 19: no leader to search for, so only what moveToXY's matching needs (it scans every lane
            # of the route): the current and the next edge; -11 % CPU a SUMO step without traffic
            return min(i + 2, n)
        ahead_m = self.leader_range_m + self.LEADER_MARGIN_M
        j = i + 1
        while j < n and (j < i + 2 or length < self.ROUTE_HORIZON_M or ahead < ahead_m):
            length += self.edge_len[j]
            ahead += self.edge_len[j]
            j += 1
        return j

    def _trim_route(self, cur: str) -> None:
        """The ego's SUMO route: the horizon from its edge ``cur`` (:meth:`_horizon_end`), set when it changed
        edge (or after a step the coupling check did not accept)."""
        api = self.api
        same = 0 <= self.route_pos < len(self.edges) and self.edges[self.route_pos] == cur
        if not cur or cur.startswith(":") or (same and not self._reset_route):
            return
        self._reset_route = False
        try:
            i = self.route_pos if same else self.edges.index(cur, max(self.route_pos, 0))
        except ValueError:
            try:  # mapped back onto an edge passed before (after an off-route step)
                i = self.edges.index(cur)
            except ValueError:
                return
        j = self._horizon_end(i)
        # a route by id, not setRoute: setRoute keeps the edges already passed in the vehicle's route, so on a
        # circuit an edge appears once per lap and moveToXY puts the ego back to its first occurrence (a lap
        # earlier: off the network for a step at the seam, measured); keepRoute 3 also scans every passed edge
        self._n_routes += 1
        rid = f"{ROUTE}_{self._n_routes}"
        try:
            api.route.add(rid, self.edges[i:j])
            api.vehicle.setRouteID(EGO, rid)
        except Exception:  # SUMO has the ego elsewhere (off its route): try again next step
            self._reset_route = True
            return
        self.route_pos, self.route_end = i, j

    LANE_POS_EPS_M = 0.1

    ANGLE_TOL_RAD = 0.01
    """Largest difference [rad] between SUMO's angle of the ego and its yaw the coupling check accepts."""

    MATCH_MARGIN_M = 2.0

    def _match_distance(self, setup) -> float:
        """moveToXY's match distance [m]: lanes farther from the front bumper are not candidates (fewer to
        weigh: cheaper). The widest route lane's half width, plus the "left the road" bound (or a lane
        width) and MATCH_MARGIN_M: the ego's own lane is always within it while the run goes on."""
        half = float(np.max(setup.path.col(PathCol.HALF_WIDTH_M))) if setup.path.n else 1.75
        e_max = setup.scenario.max_e_y_m or 2.0 * half
        return half + e_max + self.MATCH_MARGIN_M

    def _write(self, x: float, y: float, psi: float, vx_mps: float, s_m: float) -> int:
        """Write the ego's pose: moveToXY with the lane the path is on at the front bumper as the hint
        (``ego.push_ego``). Returns that lane's index in the lane map."""
        s_b = s_m + self.d_bumper
        k = self.lanes.locate(s_b)
        edge, lane = self.lanes.hint(k)
        kr = KEEP_ROUTE_ON_ROUTE if self.lanes.route_bound(s_b, self._lat) else KEEP_ROUTE_HINTED
        push_ego(self.api, EGO, x, y, psi, vx_mps, self.d_bumper, edge, lane, kr, self.match_m)
        return k

    def _mapping(self, k: int, lane_id: str, lane_pos_m: float, lat_m: float, s_m: float, angle_deg: float,
                 psi: float, drift_m: float) -> str:
        """Why SUMO does not have the ego where it is ("" when it does): its lane and lane position against
        the path's (:meth:`LaneMap.check`; moveToXY matching another point of a lane that comes near
        itself, or holding the ego on a lane it has left), its angle against the yaw (ANGLE_TOL_RAD) and its
        x/y against the model's (the loop's DRIFT_FAULT_M)."""
        why = self.lanes.check(k, lane_id, lane_pos_m, s_m + self.d_bumper, lat_m)
        if why:
            return why
        d = from_sumo_angle_deg(angle_deg) - psi
        d = abs(math.atan2(math.sin(d), math.cos(d)))
        if not d <= self.ANGLE_TOL_RAD:
            return f"ego's SUMO angle {d:.3g} rad off its yaw"
        if not drift_m <= DRIFT_FAULT_M:
            return f"ego's SUMO x/y {drift_m:.3g} m off the model's"
        return ""

    def _coupling(self, road: str, lane_pos_m: float) -> str:
        """Why SUMO no longer holds the ego on its route ("" while it does): the ego must be on a lane
        (its road id not empty) at a valid lane position, on the current edge of its route or a junction
        lane, and its SUMO route must reach the leader range ahead of it (the leader search follows it).
        SUMO marks a vehicle it could not map with the lane position -2^30 (INVALID_DOUBLE)."""
        if not road:
            return "ego on no SUMO lane"
        if not lane_pos_m >= -self.LANE_POS_EPS_M:  # NaN included
            return f"ego's SUMO lane position invalid ({lane_pos_m:.6g} m on edge {road})"
        i = self.route_pos
        if not road.startswith(":"):
            if not (0 <= i < len(self.edges)) or self.edges[i] != road:
                return f"ego on SUMO edge {road}, not on its route"
            ahead = self.edge_len[i] - lane_pos_m
        else:
            ahead = 0.0
        ahead += float(self._cum_len[self.route_end] - self._cum_len[i + 1])
        if self.route_end < len(self.edges) and ahead < self.leader_range_m and not self.alone:
            return f"ego's SUMO route ends {ahead:.0f} m ahead, short of the {self.leader_range_m:g} m leader range"
        return ""

    def _add_traffic(self, setup, edges) -> None:
        add_traffic(self.api, setup.scenario.traffic, setup.scenario.seed, edges, setup.start_s_m, self.vclass,
                    setup.road.lap_edges, setup.scenario.traffic_speed_factor)


    # ------------------------------------------------------------------ per step
    def step(self, t_s, pose, vx_mps, s_m) -> TrafficContext:
        api = self.api
        x, y, psi = pose
        try:
            k = self._write(x, y, psi, vx_mps, s_m)
        except Exception as exc:  # the ego is gone (removed, arrived) or SUMO refused the pose
            return TrafficContext(sumo_time_s=api.simulation.getTime() - self.t0,
                                  fault=f"ego could not be moved: {one_line(exc)}", fatal=True)
        api.simulationStep()
        got = self._read_after_step()
        if got[1] is None:
            return TrafficContext(sumo_time_s=got[0] - self.t0, fault="ego removed by SUMO", fatal=True)
        t_sumo, (bx, by), lane_id, lane_pos, lat, angle, teleported, lead, n_colliding, arrived = got
        road = lane_id.rpartition("_")[0]
        self._lat = lat if lat == lat and abs(lat) < 1e6 else 0.0
        if self.refill is not None:
            self.refill(arrived)
        self._trim_route(road)
        sx, sy = bumper_to_cog(bx, by, psi, self.d_bumper)
        drift = math.hypot(sx - x, sy - y)
        off_route = (self._coupling(road, lane_pos)
                     or self._mapping(k, lane_id, lane_pos, lat, s_m, angle, psi, drift))
        self._reset_route = bool(off_route)  # SUMO may have replaced the route: set the horizon again
        trusted = self._trust(not off_route)
        fault, fatal = ("ego teleported by SUMO", True) if EGO in teleported else ("", False)
        v_cap, gap, v_lead = self._follow_cap(lead if trusted else None, vx_mps)
        n = self._ego_collisions() if (trusted and n_colliding > 0) else 0
        if n:
            fault = fault or "collision with traffic"
        bumper_gap, ttc = self._safety(gap, v_lead, vx_mps)
        ctx = TrafficContext(sumo_time_s=t_sumo - self.t0, sumo_x_m=sx, sumo_y_m=sy,
                             sumo_drift_m=drift, v_cap_mps=v_cap, gap_front_m=gap,
                             collisions=n, sumo_lane_pos_m=lane_pos, off_route=off_route, fault=fault,
                             fatal=fatal, leader_gap_m=bumper_gap, ttc_s=ttc,
                             n_vehicles=float(api.vehicle.getIDCount()))
        return self.rules.apply(ctx, s_m, vx_mps)  # issue 25: the signals' and junctions' cap, the check

    def _trust(self, accepted: bool) -> bool:
        """Whether this step's traffic view (leader, gap, TTC, collisions) is the ego's: only when the
        coupling check accepted this step and the one before (SUMO's leader and collisions after the step
        that puts the ego back are still computed from where it wrongly was)."""
        trusted = accepted and self._trusted_prev
        self._trusted_prev = accepted
        return trusted

    def _safety(self, gap_m: float, v_lead_mps: float, vx_mps: float) -> tuple[float, float]:
        """(bumper-to-bumper gap to the leader [m], time to collision [s]) after a step.

        SUMO's leader gap is measured from the ego's front bumper *plus its minGap*, so the physical gap is
        g = gap + minGap; the time to collision at constant speeds is TTC = g / (v_ego - v_leader) while
        the ego is faster (closing in), NaN otherwise (and both NaN without a leader). This is the TTC of
        SUMO's SSM device for a leader on the same lane (checked in tests/sumo/test_own_scenario.py)."""
        if gap_m != gap_m:
            return math.nan, math.nan
        g = gap_m + self.ego_min_gap_m
        dv = vx_mps - v_lead_mps
        return g, (max(g, 0.0) / dv if dv > 0.0 else math.nan)

    def _follow_cap(self, lead, vx_mps: float) -> tuple[float, float, float]:
        """(speed cap [m/s], gap [m], leader speed [m/s]) behind the leader: SUMO's follow speed where it is
        below the ego's speed (inf otherwise), the gap and the leader's speed (NaN without a leader)."""
        if not (lead and lead[0]):
            return math.inf, math.nan, math.nan
        api = self.api
        lid, gap = lead
        self.leader_ids.add(lid)
        v_lead = math.nan
        try:
            decel = self._decel.get(lid)
            if decel is None:  # a vehicle type's decel does not change during a run
                decel = self._decel[lid] = api.vehicle.getDecel(lid)
            v_lead = api.vehicle.getSpeed(lid)
            v_follow = api.vehicle.getFollowSpeed(EGO, vx_mps, max(gap, 0.0), v_lead, decel, lid)
        except Exception:
            v_follow = math.inf
        # SUMO's follow speed is also bounded by the ego type's acceleration over one step; only its
        # braking part is a constraint for the ego (our own profile sets how fast it accelerates)
        # (<=: a stopped ego behind a stopped leader, follow speed 0, is held at rest, issue 25)
        return (v_follow if v_follow <= vx_mps else math.inf), gap, v_lead

    def _ego_collisions(self) -> int:
        return sum(1 for c in self.api.simulation.getCollisions() if EGO in (c.collider, c.victim))

    def _read_after_step(self):
        """(time, ego front-bumper position or None if the ego is gone, ego lane id, lane position, lateral
        lane position, angle [deg], ids starting a teleport, (leader id, gap) or None, number of colliding vehicles, ids that arrived);
        arrivals are read only when the traffic is refilled."""
        api = self.api
        refill = self.refill is not None
        if self.subscriptions:
            tc = self._tc
            sim = api.simulation.getSubscriptionResults()
            t = sim[tc.VAR_TIME]
            ego = api.vehicle.getSubscriptionResults(EGO)  # empty once the ego is gone
            if not ego or tc.VAR_POSITION not in ego:
                return t, None, "", math.nan, math.nan, math.nan, (), None, 0, ()
            return (t, ego[tc.VAR_POSITION], ego[tc.VAR_LANE_ID], ego[tc.VAR_LANEPOSITION],
                    ego[tc.VAR_LANEPOSITION_LAT], ego[tc.VAR_ANGLE],
                    sim[tc.VAR_TELEPORT_STARTING_VEHICLES_IDS],
                    ego.get(tc.VAR_LEADER), sim[tc.VAR_COLLIDING_VEHICLES_NUMBER],
                    sim[tc.VAR_ARRIVED_VEHICLES_IDS] if refill else ())
        t = api.simulation.getTime()
        try:
            pos = api.vehicle.getPosition(EGO)
        except Exception:
            return t, None, "", math.nan, math.nan, math.nan, (), None, 0, ()
        v = api.vehicle
        return (t, pos, v.getLaneID(EGO), v.getLanePosition(EGO), v.getLateralLanePosition(EGO), v.getAngle(EGO),
                api.simulation.getStartingTeleportIDList(),
                None if self.alone else api.vehicle.getLeader(EGO, self.leader_range_m),
                api.simulation.getCollidingVehiclesNumber(),
                api.simulation.getArrivedIDList() if refill else ())

    def close(self) -> None:
        if self._session is not None:
            try:
                end_ego_trip(self)  # the ego's arrival in SUMO's tripinfo output, whatever the end
                self._session.__exit__(None, None, None)
            finally:
                self._session = None
                settle_log(getattr(self, "outputs", None), getattr(self, "t0", None) is not None)


class TrafficRefill:
    """Keeps the background count on an open route: each background vehicle that arrives at its route's
    end is replaced by a new one entering at the route's start (seeded random lane, departSpeed "max";
    it waits, as SUMO does with any insertion, while the entry is occupied)."""

    ROUTE = "r_refill"

    @classmethod
    def for_scenario(cls, api, sc, edges, vclass: str = "passenger"):
        """The refill a scenario asks for (traffic > 0 and ``traffic_refill``), else None."""
        return cls(api, sc.seed, edges, vclass) if (sc.traffic > 0 and sc.traffic_refill) else None

    def __init__(self, api, seed: int, edges, vclass: str = "passenger"):
        self.api = api
        self.rng = np.random.default_rng([int(seed), 0x7EF111])  # its own stream: placement is unchanged
        self.lanes = usable_lanes(api, edges[0], vclass)
        api.route.add(self.ROUTE, list(edges))
        self.n = 0

    def __call__(self, arrived) -> None:
        for vid in arrived:
            if vid.startswith("bg"):
                lane = self.lanes[int(self.rng.integers(0, len(self.lanes)))]
                self.api.vehicle.add(f"bgr{self.n:05d}", self.ROUTE, typeID=BG_TYPE, depart="now",
                                     departPos="base", departLane=str(lane), departSpeed="max")
                self.n += 1


def add_traffic_type(api, sc) -> None:
    """The background vehicles' type: SUMO's default car, its mean speed factor set by the scenario."""
    api.vehicletype.copy("DEFAULT_VEHTYPE", BG_TYPE)
    if sc.traffic_speed_factor != 1.0:  # left untouched otherwise: SUMO's own default distribution
        api.vehicletype.setSpeedFactor(BG_TYPE, float(sc.traffic_speed_factor))


def lane_index(lane_id: str) -> int:
    """The index of a lane from its id (``edge_2`` -> 2)."""
    return int(lane_id.rsplit("_", 1)[1])


def usable_lanes(api, edge: str, vclass: str) -> list[int]:
    """Indices of the lanes of ``edge`` that vehicles of ``vclass`` may use (all if none allows it, so
    SUMO's own error names the problem)."""
    n = api.edge.getLaneNumber(edge)
    ok = [k for k in range(n) if vclass in api.lane.getAllowed(f"{edge}_{k}")]
    return ok or list(range(n))


TRAFFIC_LAP_FACTOR = 1.5
"""On a circuit each background vehicle's route runs this many times (times the mean speed factor, at
least 1) as far as the ego's, plus a lap, so even a fast one does not reach its route's end."""


def add_traffic(api, n: int, seed: int, edges, s_ego: float, vclass: str = "passenger", lap_edges: int = 0,
                speed_factor: float = 1.0) -> None:
    """``n`` background vehicles spread along the route (:func:`place_traffic`) on the lanes ``vclass``
    may use, each on the rest of the route from its edge. They are added front to back with departSpeed
    "max" (the highest speed that is safe behind the vehicle ahead, at most the desired speed), so all
    ``n`` are on the road from the first step; at high density they start slower and accelerate.

    On a closed circuit (``lap_edges`` > 0: ``edges`` repeats a lap of that many edges) the vehicles are
    placed on one lap, so the spacing and the 25 m clearance to the ego hold around it, and each drives
    on for TRAFFIC_LAP_FACTOR x the ego's laps."""
    if n <= 0:
        return
    lap = list(edges[:lap_edges]) if lap_edges else list(edges)
    net_lengths = [api.lane.getLength(f"{e}_0") for e in lap]
    lanes = [usable_lanes(api, e, vclass) for e in lap]
    space = api.vehicletype.getLength(BG_TYPE) + api.vehicletype.getMinGap(BG_TYPE) + 1.0
    cum = np.concatenate([[0.0], np.cumsum(net_lengths)])
    lap_m = float(cum[-1]) if lap_edges else None
    starts = sorted(place_traffic(n, seed, net_lengths, lanes, s_ego, space, lap_m), key=lambda p: (-p[0], p[1]))
    route = list(edges)
    if lap_edges:
        laps = len(edges) / lap_edges
        route = lap * (int(math.ceil(laps * TRAFFIC_LAP_FACTOR * max(1.0, speed_factor))) + 1)
    for i, (s, lane) in enumerate(starts):
        j = min(int(np.searchsorted(cum, s, side="right") - 1), len(lap) - 1)
        vid = f"bg{i:03d}"
        rid = f"r_{vid}"
        api.route.add(rid, route[j:])
        api.vehicle.add(vid, rid, typeID=BG_TYPE, depart="now", departPos=f"{s - cum[j]:.2f}",
                        departLane=str(lane), departSpeed="max")


def run_sumo_alone(sc, setup, counts: list | None = None) -> float:
    """SUMO alone (the bench's floor): the same network, command line and traffic; the ego is a plain SUMO
    vehicle. Returns the wall time of the stepping loop [s] (start-up excluded).

    ``counts`` (optional) receives the number of vehicles in the network every 100 steps (the ego
    included; refilled vehicles wait while the route's entry is occupied)."""
    import libsumo as api

    api.start(sumo_command(setup.net_file, sc.sumo_step_s, sc.seed, lateral_resolution_m=sc.sumo_lateral_resolution_m))
    try:
        edges = list(setup.route_edges)
        api.route.add(ROUTE, edges)
        api.vehicletype.copy("DEFAULT_VEHTYPE", EGO_TYPE)
        add_traffic_type(api, sc)
        vclass = setup.path.info.get("vclass", "passenger")
        if vclass != "passenger":
            api.vehicletype.setVehicleClass(EGO_TYPE, vclass)
            api.vehicletype.setVehicleClass(BG_TYPE, vclass)
        add_traffic(api, sc.traffic, sc.seed, edges, setup.start_s_m, vclass, setup.road.lap_edges,
                    sc.traffic_speed_factor)
        api.vehicle.add(EGO, ROUTE, typeID=EGO_TYPE, depart="now", departPos=str(setup.start_s_m),
                        departSpeed="desired",
                        departLane=str(lane_index(setup.lane_ids[0]) if setup.lane_ids else 0))
        refill = TrafficRefill.for_scenario(api, sc, edges, vclass)
        api.simulationStep()
        n = int(round(sc.duration_s / sc.sumo_step_s))
        t0 = time.perf_counter()
        for k in range(n):
            api.simulationStep()
            if refill is not None:
                refill(api.simulation.getArrivedIDList())
            if counts is not None and k % 100 == 0:
                counts.append(api.vehicle.getIDCount())
        return time.perf_counter() - t0
    finally:
        api.close()
