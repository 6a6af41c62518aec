"""The one co-simulation loop.

Per SUMO step (``sumo_step_s``): the compiled kernel advances plant + controller over the step's control
periods; the ego's true pose is handed to the traffic backend, which writes it into SUMO (``moveToXY`` at
the front bumper, keepRoute 2 with the lane hint: sumo/ego.py) with the true speed, steps SUMO, reads the pose back and returns a
:class:`TrafficContext`; its car-following speed caps the ego's speed target for the next step.

The loop is SUMO-agnostic: it talks to a :class:`TrafficBackend` (``sumo_bridge.sumo.backend.SumoBackend``
or the offline :class:`NullBackend`). Offline, nothing outside the kernel runs between two SUMO steps, so
the loop hands the kernel a stretch of :data:`~sumo_bridge.sim.bounds.CHECK_EVERY_STEPS` steps per call
(:mod:`.episode`; the same rows, bit for bit), unless the run records a control-rate trace or its law
plans in Python between kernel calls (a ``planner``). A caller's cost bound
(:class:`~sumo_bridge.sim.bounds.CostBound`) is checked every :data:`CHECK_EVERY_STEPS` steps on both
paths.

A law with a Python-side planner (``ControllerSpec.planner``: the MPC, whose QP solver cannot run inside
the kernel) is the one exception to "one kernel call per SUMO step": the step's call is split where the
planner plans (every ``dt_mpc_s``), and the planner runs in between (:mod:`.planning`).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from vehiclemodel.dynamics import X

from ..errors import UserError
from .bounds import BOUNDED_METRICS, CHECK_EVERY_STEPS, CostBound
from .context import DRIFT_FAULT_M, NO_TRAFFIC, NullBackend, TrafficBackend, TrafficContext, one_line  # noqa: F401
from .kernel import FAILURE_REASONS, St, Status
from .model_side import ModelSide
from .planning import RunPlanner
from .results import Col, RunSummary
from .setup import RunSetup
from .stage import StagePoint
from .violations import RuleTally

LOOP_ENV = "LATERAL_STUDY_LOOP"
"""``LATERAL_STUDY_LOOP=per-step`` makes an offline run take the per-step loop instead of the compiled
stretches (the rows are the same; ``lateral-study bench`` measures the difference with it)."""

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


@dataclass
class _Outcome:
    """How the stepping ended: the kernel's last status, the last SUMO step with a row, the failure (time,
    reason), an interruption, and the lower bounds at a stop by the cost bound (None: not stopped)."""

    status: Status = Status.OK
    i_last: int = 0
    failure_time: float = math.nan
    reason: str = ""
    interrupted: bool = False
    stopped: dict | None = None
    rules: RuleTally | None = None  # the red-light and right-of-way violations SUMO's link states show


def compiled_path(setup: RunSetup, backend: TrafficBackend, trace: bool, stage_period: int = 0,
                  planner: RunPlanner | None = None) -> bool:
    """Whether a run takes the compiled stretches (:mod:`.episode`): offline (the plain :class:`NullBackend`),
    no control-rate trace, no stage (the step API), not switched off by ``LATERAL_STUDY_LOOP=per-step``,
    and a law without a Python-side planner, or one whose ``planner`` (the run's :class:`RunPlanner`)
    plans on SUMO-step boundaries (its period a whole number of SUMO steps: the stretches then end where
    it plans)."""
    if getattr(setup.spec, "planner", None) is not None and (planner is None or not planner.on_step_boundaries):
        return False
    return (type(backend) is NullBackend and not trace and not stage_period
            and os.environ.get(LOOP_ENV, "") != "per-step")


def run_episode(setup: RunSetup, backend: TrafficBackend | None = None,
                progress: Callable[[int, int], None] | None = None,
                should_stop: Callable[[], bool] | None = None,
                trace: list | None = None, bound: CostBound | None = None,
                stage: "tuple[Callable[[StagePoint], None], int] | None" = None) -> tuple[np.ndarray, RunSummary]:
    """Run one scenario; returns (timeseries rows, summary). Never raises on a diverging run.

    ``should_stop()`` is asked after every SUMO step (the caller's signal handler sets it: Ctrl-C,
    SIGTERM); when it says so, or a KeyboardInterrupt arrives, the run ends and :class:`RunInterrupted`
    carries the rows and summary so far. With ``trace`` (a list) and the scenario's ``trace_duration_s``
    > 0, the list receives the control-rate rows of :data:`TRACE_COLUMNS` over the trace window. ``bound``
    (:class:`~sumo_bridge.sim.bounds.CostBound`): every :data:`CHECK_EVERY_STEPS` SUMO steps the run's
    lower bounds are handed to ``bound.hopeless``, and the run ends (``end_reason = "stopped"``) when it
    says so. Offline runs take the compiled stretches (:func:`compiled_path`); ``should_stop`` and
    ``progress`` are then looked at every :data:`CHECK_EVERY_STEPS` steps. ``stage``: (callback, period):
    ``callback(point)`` runs in Python every ``period`` control periods, before the kernel's law
    (:mod:`.stage`)."""
    fn, period = stage if stage is not None else (None, 0)
    steps = episode(setup, backend, progress, should_stop, trace, bound, period)
    try:
        point = next(steps)
        while True:
            try:
                fn(point)
            except KeyboardInterrupt:  # inside the stage: the loop ends the run as interrupted
                point = steps.throw(KeyboardInterrupt)
                continue
            except BaseException:
                steps.close()  # SUMO is closed by the loop's finally
                raise
            point = steps.send(None)
    except StopIteration as done:
        return done.value


def episode(setup: RunSetup, backend: TrafficBackend | None = None,
            progress: Callable[[int, int], None] | None = None,
            should_stop: Callable[[], bool] | None = None,
            trace: list | None = None, bound: CostBound | None = None, stage_period: int = 0):
    """The one co-simulation loop, as a generator (:func:`run_episode` and the step API,
    ``sumo_bridge.env``, drive it): it yields a :class:`~.stage.StagePoint` every ``stage_period``
    control periods (never with 0) and returns (timeseries rows, summary)."""
    sc = setup.scenario
    backend = backend or NullBackend()
    wall0 = time.perf_counter()
    ep = ModelSide(setup)
    compiled = compiled_path(setup, backend, ep.trace is not None, stage_period, ep.planner)
    ep.prime(compiled)
    ep.record_state(0, 0.0)
    ep.record_traffic(0, NO_TRAFFIC)
    try:
        _start_backend(backend, setup, ep.pose())
    except KeyboardInterrupt as exc:  # Ctrl-C while SUMO warms up, before the ego departs (sumo/warmup.py)
        raise _interrupted_at_start(setup, ep, backend, exc, wall0) from None
    loop0 = time.perf_counter()  # SUMO is up: from here on it is the per-step cost
    health = _Coupling(sc.on_sumo_fault)
    out = _Outcome(rules=RuleTally("none" if backend.name == "null" else
                                   ("ignored" if sc.ignore_traffic_rules else "obeyed")))
    try:
        if compiled:
            _stretches(ep, out, progress, should_stop, bound)
        else:
            yield from _per_step(ep, backend, health, out, progress, should_stop, bound, stage_period)
    except KeyboardInterrupt:  # Ctrl-C without the caller's handler: keep the rows so far
        out.interrupted = True
    except SystemError as exc:  # a KeyboardInterrupt inside the compiled kernel surfaces as this
        if not isinstance(exc.__cause__ or exc.__context__, KeyboardInterrupt):
            raise
        out.interrupted = True
    finally:
        backend.close()
    if out.interrupted:  # the signal may land between a step's integration and its row: drop an unfilled row
        while out.i_last > 0 and ep.rows[out.i_last, Col.T_S] != ep.rows[out.i_last, Col.T_S]:
            out.i_last -= 1
        out.failure_time, out.reason = float(ep.rows[out.i_last, Col.T_S]), INTERRUPTED
    rows = ep.rows[: out.i_last + 1]
    if trace is not None and ep.trace is not None:
        trace.extend(ep.trace)
    summary = _summary(setup, ep, rows, out.status, out.reason, out.failure_time, health, backend)
    for name, value in out.rules.summary_fields().items():
        setattr(summary, name, value)
    if out.interrupted:
        summary.end_reason = "interrupted"
    elif out.stopped is not None:
        _as_stopped(summary, out.stopped)
    summary.wall_s = time.perf_counter() - wall0
    summary.wall_loop_s = time.perf_counter() - loop0
    if out.interrupted:
        raise RunInterrupted(rows, summary)
    return rows, summary


def _check(ep: ModelSide, out: _Outcome, i: int, progress, should_stop, bound) -> bool:
    """After SUMO step i: progress, the cost bound (both every CHECK_EVERY_STEPS steps) and the stop
    request; True if the run ends here."""
    if i % CHECK_EVERY_STEPS == 0:
        if progress is not None:
            progress(i, ep.n_steps)
        if bound is not None:
            lower = ep.lower_bounds()
            if bound.hopeless(lower):
                out.stopped = lower
                out.failure_time, out.reason = float(ep.rows[i, Col.T_S]), STOPPED
                return True
    if should_stop is not None and should_stop():
        out.interrupted = True
        return True
    return False


def _per_step(ep: ModelSide, backend: TrafficBackend, health: _Coupling, out: _Outcome, progress, should_stop,
              bound, stage_period: int = 0):
    """The loop with the traffic backend: one kernel call and one backend step per SUMO step (a generator
    that yields the stage points of :meth:`ModelSide.segment`)."""
    ctx = NO_TRAFFIC
    # Tried and measured: integrating step i+1 on a second thread (nogil kernel) while SUMO executes step
    # i made runs 1.6-1.7x *slower* here (2 vCPUs), so the loop stays sequential.
    for i in range(1, ep.n_steps + 1):
        status, t = yield from ep.segment(i, ctx.v_cap_mps, stage_period)
        out.status, out.i_last = status, i
        pose = ep.record_state(i, t)
        if status != Status.OK:
            ep.record_traffic(i, ctx)
            if status != Status.END_OF_PATH:  # the end of an open route completes the run
                out.failure_time, out.reason = t, FAILURE_REASONS[status]
            return
        try:
            ctx = backend.step(t, pose, ep.x[X.VX_MPS], ep.x[X.S_M])
        except Exception as exc:  # a SUMO-side error mid-run ends the run, it does not lose it
            ctx = TrafficContext(fault=f"SUMO error: {one_line(exc)}", fatal=True)
        ep.record_traffic(i, ctx)
        ep.ctx = ctx
        out.rules.take(ctx, t)
        if health.take(ctx, t):
            out.failure_time, out.reason = t, health.reason
            return
        if _check(ep, out, i, progress, should_stop, bound):
            return


def _stretches(ep: ModelSide, out: _Outcome, progress, should_stop, bound) -> None:
    """The offline loop: CHECK_EVERY_STEPS SUMO steps per compiled call (a planning law's: up to its next
    plan, which is made first), the same steps, rows and checks as :func:`_per_step` with the NullBackend
    (whose context is NO_TRAFFIC on every step)."""
    pl = ep.planner
    i0 = 1
    while i0 <= ep.n_steps:
        i1 = min(i0 + CHECK_EVERY_STEPS - 1 - (i0 - 1) % CHECK_EVERY_STEPS, ep.n_steps)
        if pl is not None:
            i1 = min(i1, i0 - 1 + pl.periods_until_plan() // ep.n_ctrl)
        noise = ep.noise_rows(i1 - i0 + 1)
        if pl is not None:  # as ModelSide's chunked segment does at the step's first period
            pl.plan_if_due(ep, (i0 - 1) * ep.setup.scenario.sumo_step_s, math.inf, noise, 0)
        status, i, t = ep.run_steps(i0, i1, noise)
        if pl is not None:
            pl.advanced((i1 - i0 + 1) * ep.n_ctrl)
        ep.record_no_traffic(i0, i)
        out.status, out.i_last = status, i
        if status != Status.OK:
            if status != Status.END_OF_PATH:
                out.failure_time, out.reason = t, FAILURE_REASONS[status]
            return
        if _check(ep, out, i, progress, should_stop, bound):
            return
        i0 = i1 + 1


STOPPED = "stopped by its cost bound: it can no longer give a result its caller would use"


def _as_stopped(summary: RunSummary, lower: dict) -> None:
    """A stopped run's summary: ``end_reason = "stopped"``, the bounded metrics replaced by their lower
    bounds at the stop, the other statistics NaN (they would describe a run cut short)."""
    summary.end_reason = "stopped"
    for name in ("mean_cmd_p2p_rad",):
        setattr(summary, name, math.nan)
    for name in BOUNDED_METRICS:
        setattr(summary, name, lower[name])


INTERRUPTED = "interrupted (Ctrl-C or SIGTERM)"


def _interrupted_at_start(setup: RunSetup, ep: ModelSide, backend: TrafficBackend, exc: BaseException,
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


def _summary(setup: RunSetup, ep: ModelSide, rows: np.ndarray, status: Status, reason: str,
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
        rate_limited_fraction=stats[St.N_RATE] / n,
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
        **(ep.planner.summary() if ep.planner is not None else {}),
    )


__all__ = ["TrafficContext", "TrafficBackend", "NullBackend", "NO_TRAFFIC", "run_episode", "one_line",
           "RunInterrupted", "INTERRUPTED"]
