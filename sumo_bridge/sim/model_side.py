"""The model side of one run (:class:`ModelSide`): the state arrays, the compiled kernel's calls over a SUMO
step (split where a trace, the MPC's planner or a stage needs it), the offline stretches and the time-series
rows. :mod:`.loop` drives it."""

from __future__ import annotations

import math

import numpy as np

from controllers.base import N_DIAG, N_OBS, Nom
from vehiclemodel.dynamics import N_X, X
from vehiclemodel.path import PathCol, path_pose

from ..errors import UserError
from .bounds import running_lower_bounds
from .context import NO_TRAFFIC, TrafficContext
from .kernel import N_LIM, N_NOISE, Lim, St, Status, fill_obs, fill_preview, new_stats, record_row
from .kernel_cache import make_advance
from .planning import RunPlanner
from .results import TIMESERIES_COLUMNS, TRAFFIC_COLUMNS, Col
from .setup import RunSetup
from .stage import StagePoint, seen_obs

NOISE_STREAM = 0x5E2501
"""Second seed word of the sensor-noise generator (its own stream: the traffic's draws are unchanged)."""


class ModelSide:
    """The model side of one run: state arrays, the compiled kernel, the time-series rows."""

    def __init__(self, setup: RunSetup):
        sc = setup.scenario
        self.setup = setup
        self.dt = sc.resolved_dt_control_s
        self.n_ctrl = int(round(sc.sumo_step_s / self.dt))
        self.n_sub = sc.resolved_plant_substeps
        self.n_steps = int(round(sc.duration_s / sc.sumo_step_s))
        path = setup.path
        self.grid, self.ds, self.closed = path.grid, path.ds_m, path.closed
        x = self.x = np.zeros(N_X)
        x[X.S_M] = setup.start_s_m
        x[X.E_Y_M] = sc.e_y0_m
        x[X.VX_MPS] = path.at(setup.start_s_m, PathCol.VREF_MPS)
        if sc.start_state == "steady":
            self._steady_start(x)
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
        self.n_periods_max = self.n_steps * self.n_ctrl
        self.t_max_s = self.n_steps * sc.sumo_step_s
        # a law that plans in Python between kernel calls (the MPC): its planner (sim/planning.py)
        self.planner = RunPlanner(setup, self.dt) if setup.spec.planner is not None else None
        self.stage_obs = np.zeros(N_OBS)
        self.ctx = NO_TRAFFIC  # the last SUMO step's context, for a stage (the step API)

    def _steady_start(self, x: np.ndarray) -> None:
        """The plant's steady cornering at the start (:func:`vehiclemodel.steady.steady_cornering`)."""
        from vehiclemodel.steady import steady_cornering

        try:
            vy, r, delta, epsi = steady_cornering(self.setup.plant, self.grid, self.ds, self.closed, x[X.S_M],
                                                  x[X.VX_MPS], x[X.E_Y_M])
        except ValueError as exc:
            raise UserError(f"start_state = steady: {exc}; start straight instead (start_state = straight)") from None
        x[X.VY_MPS], x[X.R_RADPS], x[X.DELTA_RAD], x[X.E_PSI_RAD] = vy, r, delta, epsi

    def prime(self, compiled: bool) -> None:
        """Compile or load the kernel, the row writer and (``compiled``) the offline loop now, on scratch
        copies (zero control periods, no steps), so that none of it happens inside the run's timed loop."""
        su = self.setup
        c = np.copy
        episode_args = None
        if compiled:
            episode_args = (1, 0, su.scenario.sumo_step_s, self.n_ctrl, c(self.x), self.n_sub, self.dt, su.plant,
                            self.grid, self.ds, self.closed, su.nom, su.gains_arr, c(self.mem), c(self.diag),
                            c(self.obs), c(self.stats), self.lim, c(self.work), np.zeros((self.n_ctrl, N_NOISE)),
                            c(self.hist), np.full((2, len(TIMESERIES_COLUMNS)), np.nan), su.scenario.lookahead_m)
        self.advance.first_call((c(self.x), 0.0, 0, self.n_sub, self.dt, math.inf, su.plant, self.grid, self.ds,
                                 self.closed, su.nom, su.gains_arr, c(self.mem), c(self.diag), c(self.obs),
                                 c(self.stats), self.lim, c(self.work), self.no_noise, c(self.hist)), episode_args)
        record_row(np.full(len(TIMESERIES_COLUMNS), np.nan), self.x, 0.0, self.grid, self.ds, self.closed,
                   su.scenario.lookahead_m, su.plant, c(self.diag), c(self.stats), su.nom)

    def noise_rows(self, n_steps: int) -> np.ndarray:
        """The sensor noise of the next ``n_steps`` SUMO steps (n_ctrl rows each), drawn in one call: the
        same numbers as ``n_steps`` draws of one step each (the generator fills rows in order)."""
        if self.noise_rng is None:
            return self.no_noise
        return self.noise_rng.standard_normal((n_steps * self.n_ctrl, N_NOISE)) * self.noise_std

    def run_steps(self, i0: int, i1: int, noise: np.ndarray) -> tuple[Status, int, float]:
        """SUMO steps i0..i1 offline in one compiled call (:mod:`.episode`): (status, last step, time)."""
        su = self.setup
        code, i, t = self.advance.episode(i0, i1, su.scenario.sumo_step_s, self.n_ctrl, self.x, self.n_sub, self.dt,
                                          su.plant, self.grid, self.ds, self.closed, su.nom, su.gains_arr, self.mem,
                                          self.diag, self.obs, self.stats, self.lim, self.work, noise, self.hist,
                                          self.rows, su.scenario.lookahead_m)
        return Status(code), int(i), float(t)

    def lower_bounds(self) -> dict[str, float]:
        """Lower bounds of the bounded summary metrics now (:func:`~sumo_bridge.sim.bounds.running_lower_bounds`)."""
        return running_lower_bounds(self.stats, self.n_periods_max, self.t_max_s)

    def pose(self) -> tuple[float, float, float]:
        x = self.x
        return path_pose(self.grid, self.ds, self.closed, x[X.S_M], x[X.E_Y_M], x[X.E_PSI_RAD])

    def segment(self, i: int, v_cap: float, stage_period: int = 0):
        """Advance the model over SUMO step i (control periods from t = (i-1) sumo_step_s); returns the
        kernel's status and the time reached. A generator: with ``stage_period`` > 0 it yields a
        :class:`~.stage.StagePoint` at every control period k with k % stage_period == 0 (the caller writes
        the law's memory, then resumes it); without, it never yields."""
        su, t0 = self.setup, (i - 1) * self.setup.scenario.sumo_step_s
        noise = self.no_noise
        if self.noise_rng is not None:
            noise = self.noise_rng.standard_normal((self.n_ctrl, N_NOISE)) * self.noise_std
        traced = self.trace is not None and self.trace_t0 <= t0 + su.scenario.sumo_step_s and t0 < self.trace_t1
        if traced or stage_period or self.planner is not None:
            return (yield from self._chunked_segment(i, t0, v_cap, noise, stage_period, traced))
        code, k_done = self._advance(t0, self.n_ctrl, v_cap, noise)
        return Status(code), t0 + k_done * self.dt

    def _advance(self, t0: float, n: int, v_cap: float, noise: np.ndarray):
        su = self.setup
        return self.advance(self.x, t0, n, self.n_sub, self.dt, v_cap, su.plant, self.grid, self.ds, self.closed,
                            su.nom, su.gains_arr, self.mem, self.diag, self.obs, self.stats, self.lim, self.work,
                            noise, self.hist)

    def _chunked_segment(self, i: int, t0: float, v_cap: float, noise: np.ndarray, stage_period: int,
                         traced: bool):
        """The same SUMO step in several kernel calls (the per-step envelope and statistics as for one
        call): one control period at a time while tracing (recording the applied command and the
        road-wheel angle at the control rate), split where the planner plans (sim/planning.py), and a stop
        at every stage point (yielding it)."""
        st, pl = self.stats, self.planner
        p2p, n_steps = st[St.SUM_P2P], st[St.N_STEPS]
        lo, hi = np.inf, -np.inf
        code, j = Status.OK, 0
        k0 = (i - 1) * self.n_ctrl  # the control period of the step's first
        while j < self.n_ctrl:
            t = t0 + j * self.dt  # the kernel's own t0 + k dt for a single period: the same floating-point times
            n = 1 if traced else self.n_ctrl - j
            if pl is not None:
                pl.plan_if_due(self, t, v_cap, noise, j)
                n = min(n, pl.periods_until_plan())
            if stage_period:
                k = k0 + j
                if k % stage_period == 0:
                    yield self.stage_point(k, t, v_cap, noise[j] if noise.shape[0] else None)
                n = min(n, stage_period - k % stage_period)
            code, done = self._advance(t, n, v_cap, noise[j:j + n] if noise.shape[0] else noise)
            lo, hi = min(lo, st[St.STEP_MIN]), max(hi, st[St.STEP_MAX])
            if traced and done and self.trace_t0 <= t < self.trace_t1:
                self.trace.append((t, st[St.LAST_APPLIED], self.x[X.DELTA_RAD]))
            j += done
            if pl is not None:
                pl.advanced(done)
            if code != Status.OK or done < n:
                break
        st[St.STEP_MIN], st[St.STEP_MAX] = lo, hi
        st[St.SUM_P2P], st[St.N_STEPS] = p2p + (hi - lo if hi >= lo else 0.0), n_steps + (1 if hi >= lo else 0)
        return Status(code), t0 + j * self.dt

    def stage_point(self, k: int, t: float, v_cap: float, noise_row) -> StagePoint:
        """The stage's view of control period k at time t: the observation the law is about to see."""
        su = self.setup
        obs = seen_obs(self.stage_obs, self.x, t, self.dt, su.plant, self.grid, self.ds, self.closed, v_cap,
                       su.nom, noise_row, self.hist, self.stats)
        return StagePoint(k, t, obs, self.mem, v_cap, self.ctx)

    def record_state(self, i: int, t: float):
        """Row i from the model state; the SUMO columns are filled by :meth:`record_traffic`."""
        return record_row(self.rows[i], self.x, t, self.grid, self.ds, self.closed,
                          self.setup.scenario.lookahead_m, self.setup.plant, self.diag, self.stats, self.setup.nom)

    def record_traffic(self, i: int, ctx: TrafficContext) -> None:
        r = self.rows[i]
        for c, name in self._traffic_cols:
            r[c] = getattr(ctx, name)
        r[Col.V_CAP_MPS] = ctx.v_cap_mps if math.isfinite(ctx.v_cap_mps) else math.nan

    def record_no_traffic(self, i0: int, i1: int) -> None:
        """Rows i0..i1 get :data:`NO_TRAFFIC`'s columns, as :meth:`record_traffic` writes them."""
        for c, name in self._traffic_cols:
            self.rows[i0:i1 + 1, c] = getattr(NO_TRAFFIC, name)
        self.rows[i0:i1 + 1, Col.V_CAP_MPS] = math.nan
