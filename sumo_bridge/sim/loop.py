"""The one co-simulation loop.

Per SUMO step (``sumo_step_s``): the compiled kernel advances plant + controller over the step's control
periods; the ego's true pose is handed to the traffic backend, which writes it into SUMO (``moveToXY`` at
the front bumper, keepRoute 3) with the true speed, steps SUMO, reads the pose back and returns a
:class:`TrafficContext`; its car-following speed caps the ego's speed target for the next step.

The loop is SUMO-agnostic: it talks to a :class:`TrafficBackend` (``sumo_bridge.sumo.backend.SumoBackend``
or the offline :class:`NullBackend`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

from controllers.base import N_DIAG, N_OBS, Nom
from vehiclemodel.dynamics import N_X, X
from vehiclemodel.path import PathCol, path_pose

from ..errors import UserError
from .kernel import FAILURE_REASONS, N_LIM, N_NOISE, Lim, St, Status, fill_obs, fill_preview, new_stats, record_row
from .kernel_cache import make_advance
from .results import TIMESERIES_COLUMNS, TRAFFIC_COLUMNS, Col, RunSummary
from .setup import RunSetup
from .violations import RuleTally

NOISE_STREAM = 0x5E2501
"""Second seed word of the sensor-noise generator (its own stream: the traffic's draws are unchanged)."""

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


class _Episode:
    """The model side of one run: state arrays, the compiled kernel, the time-series rows."""

    def __init__(self, setup: RunSetup):
        sc = setup.scenario
        self.setup = setup
        self.dt = sc.resolved_dt_control_s
        self.n_ctrl = int(round(sc.sumo_step_s / self.dt))
        self.n_sub = sc.run_config.n_sub
        self.n_steps = int(round(sc.duration_s / sc.sumo_step_s))
        path = setup.path
        self.grid, self.ds, self.closed = path.grid, path.ds_m, path.closed
        x = self.x = np.zeros(N_X)
        x[X.S_M] = setup.start_s_m
        x[X.E_Y_M] = sc.e_y0_m
        x[X.VX_MPS] = path.at(setup.start_s_m, PathCol.VREF_MPS)
        nom = setup.nom
        self.obs = np.zeros(N_OBS)
        fill_obs(self.obs, x, 0.0, self.dt, setup.plant, self.grid, self.ds, self.closed, math.inf)
        if nom[Nom.PREVIEW_BASE_M] > 0 or nom[Nom.PREVIEW_TIME_S] > 0:
            fill_preview(self.obs, self.grid, self.ds, self.closed, nom[Nom.PREVIEW_BASE_M],
                         nom[Nom.PREVIEW_TIME_S])
        self.mem = np.asarray(setup.spec.init_memory(setup.gains_arr, nom, self.obs), dtype=np.float64)
        self.diag = np.full(N_DIAG, np.nan)
        self.stats = new_stats()
        self.lim = np.zeros(N_LIM)
        self.lim[Lim.EY_MAX_M] = sc.max_e_y_m or 0.0
        self.lim[Lim.BETA_MAX_RAD] = sc.beta_max_rad
        self.lim[Lim.S_END_M] = (path.length_m - 1.0) if not self.closed else 0.0
        self.work = np.zeros(N_X)
        self.rows = np.full((self.n_steps + 1, len(TIMESERIES_COLUMNS)), np.nan)
        self.advance = make_advance(setup.spec.step)
        # sensor noise: its own seeded stream, drawn per SUMO step (the same draws whatever the backend)
        self.noise_std = np.array(sc.noise_std)
        self.noise_rng = np.random.default_rng([sc.seed, NOISE_STREAM]) if self.noise_std.any() else None
        self.no_noise = np.zeros((0, N_NOISE))
        # measurement delay: a ring buffer of the last delay_periods + 1 observations, all the first one
        self.hist = np.repeat(self.obs[None, :], sc.delay_periods + 1, axis=0)
        # control-rate trace of the steering over [trace_start_s, trace_start_s + trace_duration_s)
        self.trace: list | None = [] if sc.trace_duration_s > 0 else None
        self.trace_t0, self.trace_t1 = sc.trace_start_s, sc.trace_start_s + sc.trace_duration_s
        self._traffic_cols = [(int(Col[name.upper()]), name) for name in TRAFFIC_COLUMNS]
        self._prime()

    def _prime(self) -> None:
        """Compile or load the kernel and the row writer now, on scratch copies (zero control periods), so
        that neither happens inside the run's timed loop."""
        su = self.setup
        c = np.copy
        self.advance.first_call((c(self.x), 0.0, 0, self.n_sub, self.dt, math.inf, su.plant, self.grid, self.ds,
                                 self.closed, su.nom, su.gains_arr, c(self.mem), c(self.diag), c(self.obs),
                                 c(self.stats), self.lim, c(self.work), self.no_noise, c(self.hist)))
        record_row(np.full(len(TIMESERIES_COLUMNS), np.nan), self.x, 0.0, self.grid, self.ds, self.closed,
                   su.scenario.lookahead_m, su.plant, c(self.diag), c(self.stats), su.nom)

    def pose(self) -> tuple[float, float, float]:
        x = self.x
        return path_pose(self.grid, self.ds, self.closed, x[X.S_M], x[X.E_Y_M], x[X.E_PSI_RAD])

    def segment(self, i: int, v_cap: float) -> tuple[Status, float]:
        """Advance the model over SUMO step i (control periods from t = (i-1) sumo_step_s); returns the
        kernel's status and the time reached."""
        su, t0 = self.setup, (i - 1) * self.setup.scenario.sumo_step_s
        noise = self.no_noise
        if self.noise_rng is not None:
            noise = self.noise_rng.standard_normal((self.n_ctrl, N_NOISE)) * self.noise_std
        if self.trace is not None and self.trace_t0 <= t0 + su.scenario.sumo_step_s and t0 < self.trace_t1:
            return self._traced_segment(t0, v_cap, noise)
        code, k_done = self._advance(t0, self.n_ctrl, v_cap, noise)
        return Status(code), t0 + k_done * self.dt

    def _advance(self, t0: float, n: int, v_cap: float, noise: np.ndarray):
        su = self.setup
        return self.advance(self.x, t0, n, self.n_sub, self.dt, v_cap, su.plant, self.grid, self.ds, self.closed,
                            su.nom, su.gains_arr, self.mem, self.diag, self.obs, self.stats, self.lim, self.work,
                            noise, self.hist)

    def _traced_segment(self, t0: float, v_cap: float, noise: np.ndarray) -> tuple[Status, float]:
        """The same SUMO step one control period at a time, recording the applied command and the
        road-wheel angle at the control rate (the per-step envelope and statistics as for one call)."""
        st = self.stats
        p2p, n_steps = st[St.SUM_P2P], st[St.N_STEPS]
        lo, hi = np.inf, -np.inf
        code, n_done = Status.OK, 0
        for k in range(self.n_ctrl):
            t = t0 + k * self.dt  # the kernel's own t0 + k dt: the same floating-point times
            code, done = self._advance(t, 1, v_cap, noise[k:k + 1] if noise.shape[0] else noise)
            lo, hi = min(lo, st[St.STEP_MIN]), max(hi, st[St.STEP_MAX])
            if done and self.trace_t0 <= t < self.trace_t1:
                self.trace.append((t, st[St.LAST_APPLIED], self.x[X.DELTA_RAD]))
            n_done += done
            if code != Status.OK:
                break
        st[St.STEP_MIN], st[St.STEP_MAX] = lo, hi
        st[St.SUM_P2P], st[St.N_STEPS] = p2p + (hi - lo if hi >= lo else 0.0), n_steps + (1 if hi >= lo else 0)
        return Status(code), t0 + n_done * self.dt

    def record_state(self, i: int, t: float):
        """Row i from the model state; the SUMO columns are filled by :meth:`record_traffic`."""
        return record_row(self.rows[i], self.x, t, self.grid, self.ds, self.closed,
                          self.setup.scenario.lookahead_m, self.setup.plant, self.diag, self.stats, self.setup.nom)

    def record_traffic(self, i: int, ctx: TrafficContext) -> None:
        r = self.rows[i]
        for c, name in self._traffic_cols:
            r[c] = getattr(ctx, name)
        r[Col.V_CAP_MPS] = ctx.v_cap_mps if math.isfinite(ctx.v_cap_mps) else math.nan


@dataclass
class _Coupling:
    """The SUMO side's health over a run: drift, off-route steps, collisions and faults (each kind reported
    once).

    Off route (``TrafficContext.off_route``): SUMO no longer holds the ego on its route, so the traffic
    does not see it (car following, braking and collisions are lost) although its x/y, and so the drift,
    stay exact. Counted like drift; it ends the run only with ``on_sumo_fault = "stop"``."""

    on_fault: str
    max_drift_m: float = 0.0
    n_drift: int = 0
    n_off_route: int = 0
    first_off_route_s: float = math.nan
    collisions: int = 0
    reason: str = ""
    end_reason: str = ""  # results.END_REASONS code of the stop: collision | sumo_fault
    lost: bool = False  # a fatal SUMO fault: the ego is gone, teleported, or SUMO failed

    def __post_init__(self) -> None:
        self.faults: list[str] = []
        self._seen: set[str] = set()

    def take(self, ctx: TrafficContext, t: float) -> bool:
        """Account for one step's context; True if the run must stop."""
        d = ctx.sumo_drift_m
        if d == d:
            self.max_drift_m = max(self.max_drift_m, d)
            if d > DRIFT_FAULT_M:
                self.n_drift += 1
                if self.n_drift == 1:
                    self.faults.append(f"SUMO pose drifted {d:.3g} m from the model's at t = {t:.2f} s")
        self.collisions += ctx.collisions
        if ctx.off_route:
            self.n_off_route += 1
            if self.n_off_route == 1:
                self.first_off_route_s = t
                self.faults.append(f"SUMO lost the ego at t = {t:.2f} s: {ctx.off_route}")
                if self.on_fault == "stop" and not ctx.fault:
                    self.reason = f"SUMO lost the ego: {ctx.off_route}"
                    return True
        if not ctx.fault:
            return False
        # a lasting overlap reports a collision on every step: keep the first of each kind
        if ctx.fault not in self._seen:
            self._seen.add(ctx.fault)
            self.faults.append(f"{ctx.fault} at t = {t:.2f} s")
        self.lost = self.lost or ctx.fatal
        if ctx.fatal or self.on_fault == "stop":
            self.reason = ctx.fault
            self.end_reason = "sumo_fault" if ctx.fatal or not ctx.collisions else "collision"
            return True
        return False


def _start_backend(backend: TrafficBackend, setup: RunSetup, pose0) -> None:
    try:
        backend.start(setup, pose0)
    except UserError:
        backend.close()
        raise
    except Exception as exc:  # libsumo/TraCI refused the set-up (route, vehicle type, insertion)
        backend.close()
        raise UserError(f"SUMO could not set up the run on {setup.net_file}: {one_line(exc)}") from None


TRACE_COLUMNS: tuple[str, ...] = ("t_s", "delta_cmd_applied_rad", "delta_rad")
"""The control-rate trace of a run (``trace_duration_s`` > 0): the applied (clipped) command held over the
period that starts at ``t_s`` and the road-wheel angle at its end."""


def run_episode(setup: RunSetup, backend: TrafficBackend | None = None,
                progress: Callable[[int, int], None] | None = None,
                should_stop: Callable[[], bool] | None = None,
                trace: list | None = None) -> tuple[np.ndarray, RunSummary]:
    """Run one scenario; returns (timeseries rows, summary). Never raises on a diverging run.

    ``should_stop()`` is asked after every SUMO step (the caller's signal handler sets it: Ctrl-C,
    SIGTERM); when it says so, or a KeyboardInterrupt arrives, the run ends and :class:`RunInterrupted`
    carries the rows and summary so far. With ``trace`` (a list) and the scenario's ``trace_duration_s``
    > 0, the list receives the control-rate rows of :data:`TRACE_COLUMNS` over the trace window."""
    sc = setup.scenario
    backend = backend or NullBackend()
    wall0 = time.perf_counter()
    ep = _Episode(setup)
    ep.record_state(0, 0.0)
    ep.record_traffic(0, NO_TRAFFIC)
    try:
        _start_backend(backend, setup, ep.pose())
    except KeyboardInterrupt as exc:  # Ctrl-C while SUMO warms up, before the ego departs (sumo/warmup.py)
        raise _interrupted_at_start(setup, ep, backend, exc, wall0) from None
    ctx = NO_TRAFFIC
    loop0 = time.perf_counter()  # SUMO is up: from here on it is the per-step cost
    status = Status.OK
    i_last = 0
    health = _Coupling(sc.on_sumo_fault)
    rules = RuleTally("none" if backend.name == "null" else ("ignored" if sc.ignore_traffic_rules else "obeyed"))
    failure_time = math.nan
    reason = ""
    interrupted = False
    # Tried and measured: integrating step i+1 on a second thread (nogil kernel) while SUMO executes step
    # i made runs 1.6-1.7x *slower* here (2 vCPUs), so the loop stays sequential.
    try:
        for i in range(1, ep.n_steps + 1):
            status, t = ep.segment(i, ctx.v_cap_mps)
            i_last = i
            pose = ep.record_state(i, t)
            if status != Status.OK:
                ep.record_traffic(i, ctx)
                if status != Status.END_OF_PATH:  # the end of an open route completes the run
                    failure_time, reason = t, FAILURE_REASONS[status]
                break
            try:
                ctx = backend.step(t, pose, ep.x[X.VX_MPS], ep.x[X.S_M])
            except Exception as exc:  # a SUMO-side error mid-run ends the run, it does not lose it
                ctx = TrafficContext(fault=f"SUMO error: {one_line(exc)}", fatal=True)
            ep.record_traffic(i, ctx)
            rules.take(ctx, t)
            if health.take(ctx, t):
                failure_time, reason = t, health.reason
                break
            if progress is not None and i % 100 == 0:
                progress(i, ep.n_steps)
            if should_stop is not None and should_stop():
                interrupted = True
                break
    except KeyboardInterrupt:  # Ctrl-C without the caller's handler: keep the rows so far
        interrupted = True
    except SystemError as exc:  # a KeyboardInterrupt inside the compiled kernel surfaces as this
        if not isinstance(exc.__cause__ or exc.__context__, KeyboardInterrupt):
            raise
        interrupted = True
    finally:
        backend.close()
    if interrupted:  # the signal may land between a step's integration and its row: drop an unfilled row
        while i_last > 0 and ep.rows[i_last, Col.T_S] != ep.rows[i_last, Col.T_S]:
            i_last -= 1
        failure_time, reason = float(ep.rows[i_last, Col.T_S]), INTERRUPTED
    rows = ep.rows[: i_last + 1]
    if trace is not None and ep.trace is not None:
        trace.extend(ep.trace)
    summary = _summary(setup, ep, rows, status, reason, failure_time, health, backend)
    for name, value in rules.summary_fields().items():
        setattr(summary, name, value)
    if interrupted:
        summary.end_reason = "interrupted"
    summary.wall_s = time.perf_counter() - wall0
    summary.wall_loop_s = time.perf_counter() - loop0
    if interrupted:
        raise RunInterrupted(rows, summary)
    return rows, summary


INTERRUPTED = "interrupted (Ctrl-C or SIGTERM)"


def _interrupted_at_start(setup: RunSetup, ep: _Episode, backend: TrafficBackend, exc: BaseException,
                          wall0: float) -> "RunInterrupted":
    """The RunInterrupted of a run stopped while its traffic side started (SUMO's warm-up before the ego's
    departure): the t = 0 row and a summary that says where it stopped."""
    backend.close()
    reason = f"{INTERRUPTED}: {exc}" if str(exc) else INTERRUPTED
    summary = _summary(setup, ep, ep.rows[:1], Status.OK, reason, 0.0, _Coupling(setup.scenario.on_sumo_fault),
                       backend)
    summary.end_reason = "interrupted"
    if backend.name != "null":
        summary.traffic_rules = "ignored" if setup.scenario.ignore_traffic_rules else "obeyed"
    summary.wall_s = summary.wall_loop_s = time.perf_counter() - wall0
    return RunInterrupted(ep.rows[:1], summary)


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by Ctrl-C (or SIGTERM): ``rows`` holds the time series up to then and ``summary`` its
    statistics, with ``completed = false`` and ``end_reason = "interrupted"`` (the :class:`RunSummary` from
    :func:`run_episode`; ``sumo_bridge.runner.run_scenario`` replaces it with the summary record, the dict
    of ``summary.json``).

    A KeyboardInterrupt, so a caller that does not look at it stops as on any Ctrl-C; ``run_to_dir``
    writes the partial results and re-raises it."""

    def __init__(self, rows: np.ndarray, summary: RunSummary):
        super().__init__(f"interrupted at t = {summary.t_end_s:.2f} s")
        self.rows = rows
        self.summary = summary


def _nanmin(col: np.ndarray) -> float:
    """The least finite value of a column (NaN if it has none)."""
    v = col[np.isfinite(col)]
    return float(v.min()) if v.size else math.nan


def _summary(setup: RunSetup, ep: _Episode, rows: np.ndarray, status: Status, reason: str,
             failure_time: float, health: _Coupling, backend: TrafficBackend) -> RunSummary:
    """The run's summary (its wall times are set by the caller), statistics at the control rate."""
    stats = ep.stats
    n = max(stats[St.N], 1.0)
    t_end = float(rows[-1, Col.T_S])
    completed = bool((not reason) and status in (Status.OK, Status.END_OF_PATH))
    if completed:
        end = "route_end" if status == Status.END_OF_PATH else "duration"
    elif status != Status.OK:
        end = status.name.lower()  # left_road, spin, nonfinite_state, nonfinite_command
    else:
        end = health.end_reason or "sumo_fault"
    return RunSummary(
        completed=completed,
        end_reason=end,
        failure_reason=reason,
        failure_time_s=failure_time,
        t_end_s=t_end,
        rms_e_y_m=math.sqrt(stats[St.SUM_EY2] / n),
        max_abs_e_y_m=stats[St.MAX_EY],
        rms_y_l_m=math.sqrt(stats[St.SUM_YL2] / n),
        max_abs_y_l_m=stats[St.MAX_YL],
        rms_e_psi_rad=math.sqrt(stats[St.SUM_EPSI2] / n),
        rms_delta_rad=math.sqrt(stats[St.SUM_D2] / n),
        max_abs_delta_rad=stats[St.MAX_D],
        rms_delta_rate_radps=math.sqrt(stats[St.SUM_DR2] / max(n - 1, 1.0)),
        tv_delta_radps=stats[St.TV_D] / max(t_end, 1e-9),
        saturated_fraction=stats[St.N_SAT] / n,
        rms_delta_fb_rad=math.sqrt(stats[St.SUM_FB2] / n),
        rms_delta_fb_rate_radps=math.sqrt(stats[St.SUM_FBR2] / max(n - 1, 1.0)),
        cmd_reversals_per_s=stats[St.N_REV] / max(t_end, 1e-9),
        mean_cmd_p2p_rad=stats[St.SUM_P2P] / max(stats[St.N_STEPS], 1.0),
        max_abs_ay_mps2=stats[St.MAX_AY],
        max_abs_beta_rad=math.atan(stats[St.MAX_BETA]),
        max_lateral_demand_mps2=setup.max_lateral_demand_mps2,
        feasible=setup.feasible,
        max_sumo_drift_m=health.max_drift_m if backend.name != "null" else math.nan,
        n_drift_over_1cm=health.n_drift,
        n_off_route_steps=health.n_off_route,
        first_off_route_time_s=health.first_off_route_s,
        sumo_coupled=(backend.name != "null" and health.n_off_route == 0 and health.n_drift == 0
                      and not health.lost),
        collisions=health.collisions,
        sumo_faults="; ".join(health.faults),
        min_ttc_s=_nanmin(rows[:, Col.TTC_S]),
        min_leader_gap_m=_nanmin(rows[:, Col.LEADER_GAP_M]),
        n_control_steps=int(stats[St.N]),
        warnings="; ".join(setup.warnings),
    )


__all__ = ["TrafficContext", "TrafficBackend", "NullBackend", "NO_TRAFFIC", "run_episode", "one_line",
           "RunInterrupted", "INTERRUPTED"]
