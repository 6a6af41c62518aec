"""The ego obeys the road: traffic signals and right of way, from SUMO's own view of the links ahead.

The ego is moved by ``moveToXY`` with speed mode 0, so SUMO does not stop it anywhere; this module makes its
speed profile do what a SUMO driver does at the links on its route, and checks every SUMO step that it did.

Per SUMO step, while a *watched* link (a junction link that is not an unconditional major link: a signal,
a yield or stop sign, a zipper) lies within :meth:`TrafficRules.window_m` ahead on the route, it reads
``vehicle.getNextLinks`` (each link's state, whether it has priority, whether SUMO's junction model,
``MSLink::opened``, has it open for the ego now, whether foes approach) and the driving distance to each
link's stop line, and decides as ``MSVehicle::planMoveInternal`` / ``processLinkApproaches`` of SUMO 1.28 do:

- **red or yellow** (``r``, ``u``, ``y``, ``Y``): stop before the stop line if the ego can brake for it,
  i.e. if the distance is at least SUMO's brake gap at ``stop_decel = max(min(3, emergency), decel)``
  (``--tls.yellow.min-decel`` is 3 m/s^2); else drive on (a red crossed that way is a violation);
- **no priority** (``g``, ``m``, ``s``, ``w``, ``=``, ``o``) and SUMO reports the link **not open**: stop
  before the line if the ego can brake for it at its ``decel`` (SUMO's ``couldBrakeForMinor``), else it has
  committed and drives on;
- **priority** (``G``, ``M``, ``O``) or open: drive on.

Stopping is SUMO's own: the speed cap is ``vehicle.getStopSpeed`` of the ego's car-following model (the
vType's ``decel``, 4.5 m/s^2 for SUMO's default car) for the gap to SUMO's stopping point (1 m before a
signal's line, ``jmStoplineGap``; 0.1 m before a minor link's), the speed SUMO's driver would have at the
end of the next SUMO step; the plant brakes to it within the step (``vehiclemodel.dynamics.speed_rate``).

The check (every SUMO step, whatever ``ignore_traffic_rules``): when the ego's front bumper passes a link's
stop line during a step, the link's state as SUMO reported it at the start of that step decides: red is a
red-light violation, a link without priority that SUMO reported closed (``isOpen`` false) is a right-of-way
violation. What is modelled and what is not: README, section Traffic.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from vehiclemodel.dynamics import P

RED = frozenset("ru")
"""SUMO link states that are red (``MSLink::haveRed``: red, red-yellow)."""
YELLOW = frozenset("yY")
"""SUMO link states that are yellow (``MSLink::haveYellow``)."""
STOP_SIGN = frozenset("sw")

STATE_CODES = {"priority": 0, "yield": 1, "stop": 2, "yellow": 3, "red": 4}
"""The ``next_link_state`` codes of the time series: 0 priority or green (``G``, ``M``, ``O``), 1 yield (a
link without priority: ``g``, ``m``, ``=``, ``o``), 2 stop sign (``s``, ``w``), 3 yellow, 4 red (``r``,
``u``); NaN when no watched link is within the look-ahead window."""

JM_STOPLINE_GAP_M = 1.0
"""SUMO's stopping point before a red or yellow signal's stop line (``jmStoplineGap``,
``DIST_TO_STOPLINE_EXPECT_PRIORITY``) [m]."""
POSITION_EPS_M = 0.1
"""SUMO's ``POSITION_EPS``: the stopping point before a minor link's stop line [m]."""
TLS_YELLOW_MIN_DECEL_MPS2 = 3.0
"""SUMO's ``--tls.yellow.min-decel`` default: the deceleration a driver accepts to stop at yellow or red
[m/s^2] (the larger of it and the vType's decel is used)."""


def state_code(state: str) -> int:
    """The :data:`STATE_CODES` code of a SUMO link state letter."""
    if state in RED:
        return STATE_CODES["red"]
    if state in YELLOW:
        return STATE_CODES["yellow"]
    if state in STOP_SIGN:
        return STATE_CODES["stop"]
    return STATE_CODES["priority"] if state.isupper() else STATE_CODES["yield"]


def brake_gap_m(v_mps: float, decel_mps2: float, step_s: float) -> float:
    """SUMO's braking distance from ``v`` at ``decel`` with its Euler update (``MSCFModel::brakeGapEuler``,
    headway 0): the speed drops by decel * step each step, g = step (n v - dv n (n + 1) / 2), n = floor(v /
    dv) [m]; v^2 / (2 decel) - v step / 2 to within a step."""
    dv = decel_mps2 * step_s
    if v_mps <= 0.0 or dv <= 0.0:
        return 0.0
    n = int(v_mps / dv)
    return step_s * (n * v_mps - dv * n * (n + 1) / 2.0)


@dataclass(frozen=True)
class WatchedLink:
    """A junction link on the ego's path that may make it stop: ``s_line_m`` the path position of its stop
    line (the end of the approach lane ``from_lane``), ``via`` the junction lane it enters ("" if the
    junction has none) and ``to_lane`` the lane after the junction."""

    s_line_m: float
    from_lane: str
    via: str
    to_lane: str

    @property
    def junction(self) -> str:
        """The junction's id (SUMO names its lanes ``:<junction>_<link>_<lane>``)."""
        return self.via[1:].rsplit("_", 2)[0] if self.via.startswith(":") else self.from_lane


def watched_links(api, lane_ids, lane_idx, ds_m: float) -> tuple[WatchedLink, ...]:
    """The links of the path's lane sequence (``lane_ids`` indexed per grid point by ``lane_idx``, spacing
    ``ds_m``) whose state is not ``M`` (an unconditional major link never makes a driver stop): signals,
    yield and stop signs, zippers."""
    if lane_idx is None or len(lane_ids) < 2:
        return ()
    idx = np.asarray(lane_idx)
    starts = np.concatenate([[0], np.nonzero(np.diff(idx))[0] + 1])
    seq = [(int(idx[i]), i * ds_m) for i in starts]
    out = []
    for k, (li, _s0) in enumerate(seq[:-1]):
        lane = lane_ids[li]
        if lane.startswith(":"):
            continue
        nxt = lane_ids[seq[k + 1][0]]
        s_line = seq[k + 1][1]
        to_lane = nxt
        j = k + 1
        while to_lane.startswith(":") and j + 1 < len(seq):
            j += 1
            to_lane = lane_ids[seq[j][0]]
        via = nxt if nxt.startswith(":") else ""
        for link in api.lane.getLinks(lane):
            approached, _prio, _open, _foe, lvia, state = link[:6]
            if (via and lvia == via) or (not via and approached == nxt):
                if state != "M":
                    out.append(WatchedLink(s_line, lane, via, to_lane))
                break
    return tuple(out)


@dataclass(frozen=True)
class LinkAhead:
    """One link of ``vehicle.getNextLinks`` with the driving distance to its stop line [m]."""

    via: str
    to_lane: str
    state: str
    has_prio: bool
    is_open: bool
    has_foe: bool
    dist_m: float


class TrafficRules:
    """The ego's speed cap from the links ahead and the per-step violation check (module docstring).

    ``obey`` False (``ignore_traffic_rules``): no cap, the check and the columns as always."""

    JUNCTION_WATCH_M = 40.0
    """After entering a junction without priority, the foes inside it are watched for this distance [m]."""
    WINDOW_MARGIN_M = 20.0
    """The look-ahead window is the brake gap at the ego's decel plus 2 s of driving plus this [m]."""

    def __init__(self, api, ego_id: str, setup, d_bumper_m: float, obey: bool = True):
        self.api = api
        self.ego = ego_id
        self.obey = obey
        self.d_bumper = d_bumper_m
        self.step_s = setup.scenario.sumo_step_s
        path = setup.path
        self.closed, self.length = path.closed, path.length_m
        self.links = watched_links(api, setup.lane_ids, setup.lane_idx, path.ds_m)
        # the fraction of a cap's distance from its speed that the plant covers in one SUMO step
        self.reach = 1.0 - math.exp(-setup.plant[P.KV_CAP_1PS] * self.step_s)
        self._s_lines = np.array([w.s_line_m for w in self.links])
        vt = api.vehicle.getTypeID(ego_id)
        self.decel = api.vehicletype.getDecel(vt)
        self.stop_decel = max(min(TLS_YELLOW_MIN_DECEL_MPS2, api.vehicletype.getEmergencyDecel(vt)), self.decel)
        self._prev: tuple[float, tuple[LinkAhead, ...]] | None = None  # (bumper s, links) of the last read
        self._stopping: dict[str, float] = {}  # what the ego brakes for (a link, a foe) -> its stop offset [m]
        self._foes_until_s = -math.inf  # watch the foes inside a junction entered without priority up to here

    @property
    def active(self) -> bool:
        """Whether the route has a watched link at all (else :meth:`apply` costs nothing per step)."""
        return bool(self.links)

    def window_m(self, v_mps: float) -> float:
        """How far ahead links are read [m]: beyond it no driver at speed v would brake for one yet."""
        return v_mps * v_mps / (2.0 * self.decel) + 2.0 * v_mps + self.WINDOW_MARGIN_M

    def _ahead_m(self, s_b: float) -> float:
        """Path distance from the bumper at ``s_b`` to the next watched stop line (inf if none) [m]."""
        d = self._s_lines - s_b
        if self.closed:
            d = np.mod(d, self.length)
        d = d[d > -5.0]  # a line just passed still counts: its crossing is checked on this step
        return float(d.min()) if d.size else math.inf

    def read(self) -> tuple[LinkAhead, ...]:
        """The links ahead as SUMO sees them now, with the driving distance to each stop line."""
        api = self.api
        out = []
        # (approached lane, has priority, open, foe approaching, via, state, direction, length), as
        # lane.getLinks (libsumo and TraCI alike; traci's docstring lists another order)
        for approached, prio, opened, foe, via, state, _dirn, _length in api.vehicle.getNextLinks(self.ego):
            target = via or approached
            edge, _, index = target.rpartition("_")
            try:
                dist = api.vehicle.getDrivingDistance(self.ego, edge, 0.0, int(index))
            except Exception:  # not on the ego's SUMO route (beyond its horizon)
                break
            if not dist > -1e6:  # INVALID_DOUBLE
                break
            out.append(LinkAhead(via, approached, state, bool(prio), bool(opened), bool(foe), float(dist)))
            if dist > 400.0:
                break
        return tuple(out)

    def apply(self, ctx, s_m: float, vx_mps: float):
        """The step's TrafficContext with the rules' speed cap (when obeyed), the next watched link's distance
        and state, and this step's violations; ``s_m`` [m] and ``vx_mps`` are the model's."""
        if not self.links:
            return ctx
        s_b = s_m + self.d_bumper
        prev, self._prev = self._prev, None
        red, row = self._violations(prev, s_b, vx_mps)
        if self._ahead_m(s_b) > self.window_m(vx_mps) and s_b >= self._foes_until_s:
            return dataclasses.replace(ctx, red_light_violation=red, right_of_way_violation=row) if red or row else ctx
        try:
            links = self.read()
        except Exception:  # the ego is not on the road in SUMO's view this step
            links = ()
        self._prev = (s_b, links)
        cap, nxt = self._decide(links, vx_mps, s_b)
        v_cap = ctx.v_cap_mps
        if self.obey and cap <= vx_mps:  # (<=: at rest, a stop speed of 0 holds the ego there)
            v_cap = min(v_cap, cap)
        return dataclasses.replace(ctx, v_cap_mps=v_cap, next_link_m=nxt.dist_m if nxt else math.nan,
                                   next_link_state=float(state_code(nxt.state)) if nxt else math.nan,
                                   red_light_violation=red, right_of_way_violation=row)

    def _decide(self, links, v: float, s_b: float) -> tuple[float, LinkAhead | None]:
        """(speed cap [m/s] (inf: none), the first link that may make the ego stop); ``s_b`` the bumper's
        path position [m]."""
        first = None
        window = self.window_m(v)
        # a driver who has begun to stop for a link stays on its stopping course, to the same point: SUMO's
        # stop speed keeps its brake gap within the distance, and the plant follows it with a lag of decel
        # step^2 / 2 per step (0.2 mm at 0.01 s) that must not turn "can stop" into "cannot stop" near the
        # line, nor move the stopping point
        held, self._stopping = self._stopping, {}
        cap = math.inf
        for ln in links:
            if ln.dist_m > window:
                break
            if ln.state == "M":
                continue
            first = first or ln
            key = ln.via or ln.to_lane
            if ln.state in RED or ln.state in YELLOW:
                gap = brake_gap_m(v, self.stop_decel, self.step_s)
                if key in held or ln.dist_m >= gap:  # SUMO's canBrakeBeforeStopLine: stop JM_STOPLINE_GAP before
                    offset = held.get(key, max(POSITION_EPS_M, min(JM_STOPLINE_GAP_M, ln.dist_m - gap)))
                    cap = self._stop_at(key, v, ln.dist_m, offset, self.stop_decel)
                    break
                continue  # too close to stop: drive on (SUMO's drivers do)
            if not ln.has_prio and not ln.is_open:
                if key in held or ln.dist_m >= brake_gap_m(v, self.decel, self.step_s):  # SUMO's couldBrakeForMinor
                    cap = self._stop_at(key, v, ln.dist_m, POSITION_EPS_M, self.decel)
                    break
                continue  # committed
        if (first is not None and not first.has_prio) or s_b < self._foes_until_s:
            cap = min(cap, self._junction_foes(v, window, held))
        return cap, first

    def _junction_foes(self, v: float, window: float, held: dict) -> float:
        """The cap [m/s] for the foes inside the junction that the ego must yield to (SUMO's
        ``vehicle.getJunctionFoes``, ``egoResponse``) and that have not cleared the conflict area yet: stop
        before the conflict point, as a SUMO driver stops for a junction leader crossing its path. The link's
        ``isOpen`` covers the foes still approaching; once a foe is inside the junction SUMO no longer
        counts it there (measured: open while the foe was still 2.9 m short of the conflict point)."""
        api = self.api
        cap = math.inf
        for foe, ego_d, _foe_d, _ego_exit, foe_exit, _el, _fl, ego_resp, _foe_resp in \
                api.vehicle.getJunctionFoes(self.ego, window):
            if not ego_resp or foe_exit <= 0.0 or ego_d <= 0.0:
                continue
            if not api.vehicle.getRoadID(foe).startswith(":"):
                continue  # still approaching: the link's isOpen decides
            key = f"foe {foe}"
            if key in held or ego_d >= brake_gap_m(v, self.decel, self.step_s):
                cap = min(cap, self._stop_at(key, v, ego_d, POSITION_EPS_M, self.decel))
        return cap

    def _stop_at(self, key: str, v: float, dist_m: float, offset_m: float, decel_mps2: float) -> float:
        """The cap [m/s] that stops the ego ``offset_m`` before a point ``dist_m`` ahead (a stop line, a
        conflict point) on SUMO's stopping course (:meth:`_stop_speed`), remembering the point once the ego
        brakes for it (the stop speed below its speed). While the point itself can be reached braking at
        ``decel_mps2`` (SUMO's brake gap within ``dist_m``), the ego brakes no harder than that."""
        # SUMO's Euler course drives each step at its end speed; the plant approaches a cap exponentially
        # (time constant 1 / KV_CAP_1PS, one SUMO step: vehiclemodel.dynamics.speed_rate) and covers about
        # (v_k - v_k+1) step / 2 more per step, v step / 2 over a stop from v: aim that much short of SUMO's
        # stopping point, and set the cap so that the plant's speed at the step's end is SUMO's stop speed.
        # Aimed at the point itself with the stop speed as the cap, the plant lags and ends with one
        # 7.5 m/s^2 step (measured), above the vType's decel.
        vs = self._stop_speed(v, dist_m - offset_m - 0.5 * v * self.step_s)
        if vs >= v:
            return vs
        # A stop decided with the point barely beyond the brake gap (a foe that entered the junction while the
        # ego drove off, measured: 7.2 m/s^2 for one step) would make the aimed course, offset_m + v step / 2
        # shorter, ask for more than the decel: brake at the decel and give up (part of) the margin instead
        if dist_m >= brake_gap_m(v, decel_mps2, self.step_s):
            vs = max(vs, v - decel_mps2 * self.step_s)
        self._stopping[key] = offset_m
        return max(v + (vs - v) / self.reach, 0.0)

    def _stop_speed(self, v: float, gap_m: float) -> float:
        """SUMO's car-following stop speed of the ego for ``gap_m`` ahead [m/s] (its next-step speed)."""
        return float(self.api.vehicle.getStopSpeed(self.ego, max(v, 0.0), max(gap_m, 0.0)))

    def _violations(self, prev, s_b: float, v: float) -> tuple[str, str]:
        """(red-light, right-of-way) violation of the step that just ended ("" for none): a stop line the
        bumper passed during it, judged by the link's state SUMO reported at its start."""
        if prev is None:
            return "", ""
        s_prev, links = prev
        moved = s_b - s_prev
        red = row = ""
        for ln in links:
            if ln.dist_m < 0.0 or moved < ln.dist_m:
                continue
            at = f"junction {_junction(ln)} at {v:.1f} m/s"
            if not ln.has_prio:  # inside the junction the ego still yields to the foes crossing it
                self._foes_until_s = s_b + self.JUNCTION_WATCH_M
            if ln.state in RED:
                red = red or f"crossed a red stop line ({ln.state}) into {at}"
            elif ln.state not in YELLOW and not ln.has_prio and not ln.is_open:
                row = row or (f"entered {at} on a link without priority ({ln.state}) that SUMO reported closed"
                              + (" with a foe approaching" if ln.has_foe else ""))
        return red, row


def _junction(ln: LinkAhead) -> str:
    via = ln.via or ln.to_lane
    return via[1:].rsplit("_", 2)[0] if via.startswith(":") else via


__all__ = ["TrafficRules", "watched_links", "brake_gap_m", "state_code", "STATE_CODES", "WatchedLink"]
