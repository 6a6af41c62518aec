"""Linear time-varying model-predictive path tracker (MPC), solved with OSQP. Not in the paper: the
industry's baseline (MATLAB's Automated Driving Toolbox, PythonRobotics and CommonRoad's planners ship
one).

The prediction model, cost, constraints and QP are in :mod:`controllers.mpc_qp`: the linear single-track
error model (e_y, e_psi, v_y, r) with the steering angle delta as a state and its rate as the input, time
varying along the horizon with the road's curvature and speed profile, the steady state of the road as
the reference (road feed-forward), the configuration's steering angle and rate limits as constraints,
and the estimate of a disturbance observer on e_y (the paper's DOB with l2 = 0, docs/model.md 3.3) held
over the horizon (offset-free MPC).

**Two rates.** OSQP cannot run inside the compiled kernel, so the law has two halves:

- the **planner** (:class:`MPCPlanner`, Python): every ``dt_mpc_s`` the loop hands it the observation the
  law would see (with sensor noise and delay) and it solves the QP, warm-started from the last plan, and
  writes the plan (N + 1 steering angles, ``dt_pred_s`` apart, from the current one) into the law's
  memory. A failed solve (max iterations, infeasible) leaves the last feasible plan in memory, is counted
  and never stops the run;
- the **law** :func:`mpc_step` (compiled, at the control rate like every other law) reads the planned
  steering angle at its time from that memory (linear between plan points: the plan's rate is constant
  over a step), ``lead_s`` ahead to make up the actuator's lag, and returns it as the command.

The solve is treated as instantaneous (the plan applies from the period it was solved in). Memory layout
:class:`M`. Diagnostics: ``Diag.D_HAT`` the disturbance estimate [m/s], ``Diag.AUX`` the plan's age [s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numba import njit

from .base import ControllerSpec, Diag, Nom, Obs, PlannerActuator, gain_index
from .observers import dob_estimate, dob_initial_state, dob_update

MAX_HORIZON = 200


@dataclass(frozen=True, slots=True)
class MPCGains:
    """Weights of the cost (:mod:`controllers.mpc_qp`), horizon and rates. Defaults: a horizon of 1.25 s
    (25 steps of 50 ms, 37 m at 30 m/s), re-solved every 50 ms (the prediction step: measured on the paper track, solving every 20 ms
    instead changed rms y_L by 0.6 % and cost 2.5 times the solves); the cost on the look-ahead error y_L, the
    output every law of the paper controls (weighting e_y and e_psi instead holds the CG on the path but
    leaves test 3 at 15 s instead of 44 s, docs/model.md 3.8); weights chosen by hand on the paper track."""

    q_ey: float = 0.0  # weight on e_y^2 [1/m^2]
    q_epsi: float = 0.0  # weight on (e_psi - e_psi_ref)^2, e_psi_ref the road's steady heading [1/rad^2]
    r_delta: float = 1.0  # weight on (delta - delta_ref)^2, delta_ref the road's steady steering [1/rad^2]
    r_rate: float = 1.0  # weight on the steering rate (d delta/dt)^2 [s^2/rad^2]
    q_yl: float = 100.0  # weight on the look-ahead error (e_y + L_s e_psi)^2, L_s = lookahead_m [1/m^2]
    horizon: float = 25.0  # prediction steps N [-] (a whole number, 1 to 200)
    dt_pred_s: float = 0.05  # prediction step [s]
    dt_mpc_s: float = 0.05  # solve period: a new plan every dt_mpc_s, applied at the control rate between [s]
    l_dob_1ps: float = 6.0  # observer gain l1 of the disturbance on e_y (docs/model.md 3.3; 0: off) [1/s]

    def __post_init__(self) -> None:
        for name in ("q_ey", "q_epsi", "r_delta", "q_yl", "l_dob_1ps"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"mpc gain {name} must be >= 0, got {getattr(self, name)!r}")
        if not (math.isfinite(self.r_rate) and self.r_rate > 0):
            raise ValueError(f"mpc gain r_rate must be > 0 (the QP needs it), got {self.r_rate!r}")
        if not (self.horizon == int(self.horizon) and 1 <= self.horizon <= MAX_HORIZON):
            raise ValueError(f"mpc gain horizon must be a whole number in [1, {MAX_HORIZON}], "
                             f"got {self.horizon!r}")
        for name in ("dt_pred_s", "dt_mpc_s"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ValueError(f"mpc gain {name} must be > 0, got {getattr(self, name)!r}")


G = gain_index(MPCGains)


class M(IntEnum):
    """Memory layout: the plan, written by :class:`MPCPlanner`, read by :func:`mpc_step`."""

    T0_S = 0  # time of the plan's first point [s]
    DT_S = 1  # time between plan points [s]
    N = 2  # plan steps (N + 1 points; 0: no plan yet)
    LEAD_S = 3  # the law reads the plan this far ahead (the actuator's lag) [s]
    P_DOB = 4  # the disturbance observer's state p [m/s] (d_hat = p + l1 e_y)
    PLAN = 5  # first of the N + 1 planned steering angles [rad]


def mpc_init(gains_arr, nom, obs0):
    """Memory with room for the plan of the horizon, no plan yet (the law holds the steering angle until
    the planner's first solve, which the loop makes before the first control period)."""
    mem = np.zeros(M.PLAN + int(gains_arr[G.HORIZON]) + 1)
    mem[M.DT_S] = gains_arr[G.DT_PRED_S]
    mem[M.P_DOB] = dob_initial_state(obs0[Obs.E_Y_M], 0.0, gains_arr[G.L_DOB_1PS], 0.0)  # d_hat(0) = 0
    return mem


@njit(cache=True, inline="always", error_model="numpy")
def ey_rate_free(obs):
    """The disturbance-free e_y rate v_x sin(e_psi) + v_y cos(e_psi) of (P4) [m/s]."""
    return obs[Obs.VX_MPS] * math.sin(obs[Obs.E_PSI_RAD]) + obs[Obs.VY_MPS] * math.cos(obs[Obs.E_PSI_RAD])


@njit(cache=True, error_model="numpy")
def disturbance_estimate(obs, gains, mem):
    """d_hat = p + l1 e_y [m/s]: the observer of docs/model.md 3.3 on x1 = e_y (x1_dot = x2 + d exactly
    under (P4)), with l2 = 0."""
    return dob_estimate(mem[M.P_DOB], obs[Obs.E_Y_M], 0.0, gains[G.L_DOB_1PS], 0.0)


@njit(cache=True, error_model="numpy")
def mpc_step(obs, nom, gains, mem, diag):
    """delta = plan(t + lead) [rad]: the planned steering angle at the period's time plus the actuator's
    lag, linear between the plan's points (k dt_pred after its start; before it the first, after it the
    last held; no plan yet: the measured delta). The disturbance observer advances one period
    (d_hat = p + l1 e_y, forward Euler, docs/model.md 3.3)."""
    l1 = gains[G.L_DOB_1PS]
    diag[Diag.D_HAT] = disturbance_estimate(obs, gains, mem)
    mem[M.P_DOB] = dob_update(mem[M.P_DOB], obs[Obs.E_Y_M], ey_rate_free(obs), 0.0, 0.0, 0.0, l1, 0.0,
                              obs[Obs.DT_S])
    n = int(mem[M.N])
    if n <= 0:
        return obs[Obs.DELTA_RAD]
    age = obs[Obs.T_S] - mem[M.T0_S]
    diag[Diag.AUX] = age
    u = (age + mem[M.LEAD_S]) / mem[M.DT_S]
    if u <= 0.0:
        return mem[M.PLAN]
    i = int(u)
    if i >= n:
        return mem[M.PLAN + n]
    f = u - i
    return mem[M.PLAN + i] + f * (mem[M.PLAN + i + 1] - mem[M.PLAN + i])


class MPCPlanner:
    """The Python side of the MPC of one run (see the module docstring).

    ``road(s) -> (kappa, v_ref)`` gives the path's curvature [1/m] and speed profile [m/s] at arc lengths
    ``s`` [m] (an array). ``period_s`` is how often the loop must call :meth:`plan`; ``stats`` counts the
    solves, failures and solve times."""

    def __init__(self, gains_arr: np.ndarray, nom: np.ndarray, actuator: PlannerActuator, road):
        # here, not at import: the QP's module (and OSQP, scipy) load only for a run of this law
        from .mpc_qp import LTVProblem, PlanStats, Vehicle, Weights

        g = self.gains = np.asarray(gains_arr, float)
        self.weights = Weights(q_ey=g[G.Q_EY], q_epsi=g[G.Q_EPSI], r_delta=g[G.R_DELTA], r_rate=g[G.R_RATE],
                               n=int(g[G.HORIZON]), dt_s=g[G.DT_PRED_S], q_yl=g[G.Q_YL],
                               ls_m=nom[Nom.LOOKAHEAD_M])
        veh = Vehicle(nom[Nom.MASS_KG], nom[Nom.IZ_KGM2], nom[Nom.LF_M], nom[Nom.LR_M], nom[Nom.CF_N_PER_RAD],
                      nom[Nom.CR_N_PER_RAD])
        self.problem = LTVProblem(veh, self.weights, min(actuator.delta_max_rad, nom[Nom.DELTA_MAX_RAD]),
                                  actuator.rate_max_radps, road)
        self.period_s = float(g[G.DT_MPC_S])
        self.lead_s = float(actuator.lag_s)
        self.stats = PlanStats()

    def plan(self, obs: np.ndarray, mem: np.ndarray) -> bool:
        """Solve at the observation ``obs`` (layout :class:`~controllers.base.Obs`) and write the plan into
        ``mem``; False (and ``mem`` unchanged) on a failed solve."""
        from .mpc_qp import DELTA, EPSI, EY, NX, R, VY, timed

        x0 = np.zeros(NX)
        x0[EY], x0[EPSI] = obs[Obs.E_Y_M], obs[Obs.E_PSI_RAD]
        x0[VY], x0[R], x0[DELTA] = obs[Obs.VY_MPS], obs[Obs.R_RADPS], obs[Obs.DELTA_RAD]
        d_hat = float(disturbance_estimate(obs, self.gains, mem))
        ok, _u, delta = timed(self.problem.solve, self.stats, x0, float(obs[Obs.S_M]), float(obs[Obs.VX_MPS]),
                              float(obs[Obs.T_S]), d_hat)
        if ok:
            n = self.weights.n
            mem[M.T0_S] = obs[Obs.T_S]
            mem[M.DT_S] = self.weights.dt_s
            mem[M.LEAD_S] = self.lead_s
            mem[M.PLAN:M.PLAN + n + 1] = delta
            mem[M.N] = n
        return ok


def make_planner(gains_arr, nom, actuator: PlannerActuator, road) -> MPCPlanner:
    """The planner of one run (``ControllerSpec.planner``)."""
    return MPCPlanner(gains_arr, nom, actuator, road)


SPEC = ControllerSpec(
    name="mpc",
    summary="linear time-varying MPC on (e_y, e_psi, v_y, r, delta), OSQP every dt_mpc_s, road feed-forward",
    step=mpc_step,
    init_memory=mpc_init,
    gains=MPCGains(),
    in_paper=False,
    planner=make_planner,
)
