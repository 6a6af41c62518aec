"""The compiled hot path: plant + controller + observer between two SUMO steps.

:func:`_build_advance` holds the kernel for one controller law (:mod:`.kernel_cache` compiles it once per
code version for the registry's laws and keeps it on disk); the kernel runs ``n_ctrl`` control periods of
``dt_s``. In each it builds the observation, calls the law (a closure constant, so a new law
needs no change here), applies the steering command and integrates the plant with ``n_sub`` RK4
sub-steps (the steering lag in closed form over each when the plant array says so, ``P.ACT_EXACT``:
:mod:`vehiclemodel.stepping`). It updates running statistics at the control rate (so maxima and RMS are honest at 10
microseconds, not sampled at SUMO's rate) and stops at the first failure, returning its code. It allocates nothing.

Every array is indexed through its layout enum (``X``, ``P``, ``Obs``, ``Nom``, ``Diag``, ``PathCol``,
``St``, ``Lim``, ``Col``): numba folds the members to constants, so naming them costs nothing.

Pure numerics: this module imports neither SUMO nor any package that does.
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np
from numba import njit

from controllers.base import N_DIAG, Diag, Nom, Obs
from controllers.blocks import feedforward_steer_rad
from vehiclemodel.dynamics import N_X, P, X, disturbance_mps, low_speed_weight, rk4_step, speed_rate
from vehiclemodel.path import PathCol, interp_index, path_interp, path_pose
from vehiclemodel.stepping import rk4_step_exact_actuator

from .results import Col


class Status(IntEnum):
    OK = 0
    NONFINITE_STATE = 1
    LEFT_ROAD = 2
    SPIN = 3
    END_OF_PATH = 4
    NONFINITE_COMMAND = 5


FAILURE_REASONS = {
    Status.NONFINITE_STATE: "state not finite (numerical divergence)",
    Status.LEFT_ROAD: "left the road (|e_y| beyond the lane)",
    Status.SPIN: "spin (|beta| beyond the limit)",
    Status.END_OF_PATH: "reached the end of the route",
    Status.NONFINITE_COMMAND: "controller output not finite",
}


class St(IntEnum):
    """Running-statistics layout, updated once per control period."""

    N = 0
    SUM_EY2 = 1
    MAX_EY = 2
    SUM_YL2 = 3
    MAX_YL = 4
    SUM_D2 = 5
    SUM_DR2 = 6
    TV_D = 7
    MAX_D = 8
    MAX_AY = 9
    SUM_EPSI2 = 10
    LAST_D = 11
    N_SAT = 12
    MAX_BETA = 13  # max |v_y| / v_x (= tan of the largest |side-slip|)
    LAST_CMD = 14  # last unclipped steering command [rad]
    SUM_FB2 = 15  # sum of (delta - delta_ff)^2: the steering the feedback adds to the road's feed-forward
    SUM_FBR2 = 16  # sum of (d/dt (delta - delta_ff))^2
    LAST_FB = 17  # delta - delta_ff of the previous period (NaN before the first)
    N_REV = 18  # reversals of the applied command's direction (chattering switches)
    LAST_DIR = 19  # sign of the previous non-zero change of the applied command
    LAST_APPLIED = 20  # the previous applied (clipped) command [rad] (NaN before the first)
    STEP_MIN = 21  # min / max of the applied command over the current SUMO step [rad]
    STEP_MAX = 22
    SUM_P2P = 23  # sum over SUMO steps of that peak-to-peak [rad]
    N_STEPS = 24  # SUMO steps (kernel calls) summed in SUM_P2P
    HIST_POS = 25  # write position in the measurement-delay ring buffer
    N_RATE = 26  # control periods whose command asks the rate-limited actuator for its limit rate or more


N_ST = len(St)


class Lim(IntEnum):
    """Failure limits."""

    EY_MAX_M = 0  # <= 0: the path's half lane width
    BETA_MAX_RAD = 1
    S_END_M = 2  # open paths: stop here (<= 0: no limit)


N_LIM = len(Lim)


def new_stats() -> np.ndarray:
    st = np.zeros(N_ST)
    st[St.LAST_D] = np.nan
    st[St.LAST_FB] = np.nan
    st[St.LAST_APPLIED] = np.nan
    return st


N_NOISE = 5
"""Measured channels that carry sensor noise, in this order: e_y, e_psi, r, v_y, v_x (``noise`` argument
of the kernel: one row of standard deviations times N(0, 1) draws per control period)."""


@njit(cache=True, error_model="numpy")
def fill_obs(obs, x, t, dt, p, grid, ds, closed, v_cap):
    """Observation (controllers.base.Obs layout) from the plant state: full-state measurement.

    s_dot (P3) and a_x are computed directly (no tyre forces needed), so the observation costs a
    fraction of a right-hand-side evaluation.
    """
    s = x[X.S_M]
    i, j, f = interp_index(ds, grid.shape[1], closed, s)
    kap = grid[PathCol.KAPPA_1PM, i] + f * (grid[PathCol.KAPPA_1PM, j] - grid[PathCol.KAPPA_1PM, i])
    obs[Obs.T_S] = t
    obs[Obs.DT_S] = dt
    obs[Obs.E_Y_M] = x[X.E_Y_M]
    obs[Obs.E_PSI_RAD] = x[X.E_PSI_RAD]
    obs[Obs.KAPPA_1PM] = kap
    obs[Obs.DKAPPA_DS_1PM2] = grid[PathCol.DKAPPA_DS_1PM2, i] + f * (
        grid[PathCol.DKAPPA_DS_1PM2, j] - grid[PathCol.DKAPPA_DS_1PM2, i])
    obs[Obs.VX_MPS] = x[X.VX_MPS]
    obs[Obs.VY_MPS] = x[X.VY_MPS]
    obs[Obs.R_RADPS] = x[X.R_RADPS]
    obs[Obs.DELTA_RAD] = x[X.DELTA_RAD]
    # (P3)
    s_dot = (x[X.VX_MPS] * math.cos(x[X.E_PSI_RAD]) - x[X.VY_MPS] * math.sin(x[X.E_PSI_RAD])) / (
        1.0 - kap * x[X.E_Y_M])
    obs[Obs.AX_MPS2] = speed_rate(x[X.VX_MPS], s_dot, v_cap, p, grid, i, j, f)
    obs[Obs.S_DOT_MPS] = s_dot
    obs[Obs.S_M] = s


@njit(cache=True, error_model="numpy")
def fill_preview(obs, grid, ds, closed, base_m, time_s):
    """Path point l_d = base + time v_x ahead (along the path from the CG projection), in the vehicle
    frame: the geometric input of pure pursuit. From the *measured* pose and speed in ``obs`` (with
    sensor noise on, the preview sees the same pose error as every other law)."""
    ld = base_m + time_s * obs[Obs.VX_MPS]
    s0 = obs[Obs.S_M]
    xc, yc, psi = path_pose(grid, ds, closed, s0, obs[Obs.E_Y_M], obs[Obs.E_PSI_RAD])
    xa, ya, _ = path_pose(grid, ds, closed, s0 + ld, 0.0, 0.0)
    dx = xa - xc
    dy = ya - yc
    c = math.cos(psi)
    s = math.sin(psi)
    obs[Obs.PREVIEW_X_M] = c * dx + s * dy
    obs[Obs.PREVIEW_Y_M] = -s * dx + c * dy
    obs[Obs.PREVIEW_DIST_M] = ld


@njit(cache=True, inline="always", error_model="numpy")
def _measure(obs, noise, k):
    """Add period k's sensor noise to the measured channels (e_y, e_psi, r, v_y, v_x)."""
    obs[Obs.E_Y_M] += noise[k, 0]
    obs[Obs.E_PSI_RAD] += noise[k, 1]
    obs[Obs.R_RADPS] += noise[k, 2]
    obs[Obs.VY_MPS] += noise[k, 3]
    obs[Obs.VX_MPS] += noise[k, 4]


@njit(cache=True, inline="always", error_model="numpy")
def _count_applied(stats, cmd_c):
    """Chattering statistics of the applied command: direction reversals and the per-step envelope."""
    last = stats[St.LAST_APPLIED]
    if last == last:
        dc = cmd_c - last
        if abs(dc) > 1e-12:
            s = 1.0 if dc > 0.0 else -1.0
            if s * stats[St.LAST_DIR] < 0.0:
                stats[St.N_REV] += 1.0
            stats[St.LAST_DIR] = s
    stats[St.LAST_APPLIED] = cmd_c
    stats[St.STEP_MIN] = min(stats[St.STEP_MIN], cmd_c)
    stats[St.STEP_MAX] = max(stats[St.STEP_MAX], cmd_c)


@njit(cache=True, inline="always", error_model="numpy")
def _update_stats(stats, x, ls, dt, dff):
    """Running statistics of the state the controller sees at this period (the control rate); ``dff``
    is the feed-forward steering at this period [rad]."""
    ey = x[X.E_Y_M]
    yl = ey + ls * math.sin(x[X.E_PSI_RAD])
    d = x[X.DELTA_RAD]
    stats[St.N] += 1.0
    stats[St.SUM_EY2] += ey * ey
    stats[St.MAX_EY] = max(stats[St.MAX_EY], abs(ey))
    stats[St.SUM_YL2] += yl * yl
    stats[St.MAX_YL] = max(stats[St.MAX_YL], abs(yl))
    stats[St.SUM_D2] += d * d
    if stats[St.LAST_D] == stats[St.LAST_D]:  # not NaN: a previous period exists
        dd = d - stats[St.LAST_D]
        stats[St.SUM_DR2] += (dd / dt) ** 2
        stats[St.TV_D] += abs(dd)
    stats[St.LAST_D] = d
    stats[St.MAX_D] = max(stats[St.MAX_D], abs(d))
    stats[St.SUM_EPSI2] += x[X.E_PSI_RAD] * x[X.E_PSI_RAD]
    fb = d - dff
    stats[St.SUM_FB2] += fb * fb
    if stats[St.LAST_FB] == stats[St.LAST_FB]:
        stats[St.SUM_FBR2] += ((fb - stats[St.LAST_FB]) / dt) ** 2
    stats[St.LAST_FB] = fb


@njit(cache=True, inline="always", error_model="numpy")
def _failure(x, grid, ds, closed, lim, stats, tan_beta_max):
    """Status code of the state after a control period (Status.OK if it may go on)."""
    for i in range(N_X):
        if not math.isfinite(x[i]):
            return Status.NONFINITE_STATE
    ey_lim = lim[Lim.EY_MAX_M]
    lim_ey = ey_lim if ey_lim > 0.0 else path_interp(grid, ds, closed, x[X.S_M], PathCol.HALF_WIDTH_M)
    if abs(x[X.E_Y_M]) > lim_ey:
        return Status.LEFT_ROAD
    # |beta| = atan(|v_y| / v_x) is monotone in the ratio: track the ratio, compare with tan(limit)
    ratio = abs(x[X.VY_MPS]) / max(x[X.VX_MPS], 0.1)
    stats[St.MAX_BETA] = max(stats[St.MAX_BETA], ratio)
    if ratio > tan_beta_max:
        return Status.SPIN
    if (not closed) and lim[Lim.S_END_M] > 0.0 and x[X.S_M] >= lim[Lim.S_END_M]:
        return Status.END_OF_PATH
    return Status.OK


def _build_advance(ctrl_step):
    """The kernel with the law ``ctrl_step`` as a closure constant, compiled in this process.

    The law is a compile-time constant, not a numba function argument: passing a numba function as an
    argument makes the dispatcher re-derive its type on every call (about 25 us per SUMO step, measured
    with cProfile). :mod:`.kernel_cache` generates a module from this function's source for the registry's
    laws (``advance(law, x, ...)``, the law an integer switch), so that numba's file cache applies; the
    line ``cmd = ctrl_step(...)`` and the ``def advance(x, t0,`` line are what it rewrites.
    """

    @njit(cache=False, error_model="numpy")
    def advance(x, t0, n_ctrl, n_sub, dt, v_cap, p, grid, ds, closed,
                nom, gains, mem, diag, obs, stats, lim, work, noise, hist):
        """Run ``n_ctrl`` control periods from time ``t0`` (one SUMO step). Returns (status, periods_done).

        ``work`` is a length-N_X scratch array (the RHS at the start of each RK4 step, for a_y).
        ``x``, ``mem``, ``diag``, ``stats``, ``hist`` are updated in place. ``diag`` is reset to NaN before
        each call of the law, so a law writes only the diagnostics it has. ``noise`` (n_ctrl, N_NOISE) is
        added to the measured channels (0 rows: no noise); ``hist`` (d + 1, N_OBS) is the ring buffer of
        the last measurements, so the law sees the one from d periods ago (d = 0: no delay).
        """
        h = dt / n_sub
        dmax = p[P.DELTA_MAX_RAD]
        ls = nom[Nom.LOOKAHEAD_M]
        want_preview = nom[Nom.PREVIEW_BASE_M] > 0.0 or nom[Nom.PREVIEW_TIME_S] > 0.0
        tan_beta_max = math.tan(lim[Lim.BETA_MAX_RAD])
        exact_lag = p[P.ACT_EXACT] > 0.5 and p[P.ACT_RATE] > 0.5
        noisy = noise.shape[0] > 0
        n_hist = hist.shape[0]
        stats[St.STEP_MIN] = np.inf
        stats[St.STEP_MAX] = -np.inf
        for k in range(n_ctrl):
            t = t0 + k * dt
            fill_obs(obs, x, t, dt, p, grid, ds, closed, v_cap)
            dff = feedforward_steer_rad(obs[Obs.KAPPA_1PM], x[X.VX_MPS], nom)
            if noisy:
                _measure(obs, noise, k)
            if want_preview:
                fill_preview(obs, grid, ds, closed, nom[Nom.PREVIEW_BASE_M], nom[Nom.PREVIEW_TIME_S])
            seen = obs
            if n_hist > 1:  # measurement delay: store this one, hand the law the oldest
                w = int(stats[St.HIST_POS])
                for q in range(obs.shape[0]):
                    hist[w, q] = obs[q]
                w = (w + 1) % n_hist
                stats[St.HIST_POS] = w
                seen = hist[w]
            for q in range(N_DIAG):
                diag[q] = np.nan
            # low speed (issue 25, vehiclemodel.dynamics.low_speed_weight): below 3 m/s the law's integrators,
            # adaptation and observer run at w dt, and its command blends into the path's kinematic steering
            # atan(L kappa), which alone steers below 1 m/s: there the plant is kinematic and a law's model (a
            # steering that moves the car sideways at any speed) no longer holds; a standing car's integrator
            # wound up to 0.37 rad and ST-SMC left the road at the start (measured). Exactly 1 above 3 m/s.
            w_low = low_speed_weight(seen[Obs.VX_MPS])
            seen[Obs.DT_S] = dt * w_low
            cmd = ctrl_step(seen, nom, gains, mem, diag)
            if w_low < 1.0:
                cmd = w_low * cmd + (1.0 - w_low) * math.atan((nom[Nom.LF_M] + nom[Nom.LR_M]) * seen[Obs.KAPPA_1PM])
            stats[St.LAST_CMD] = cmd
            if not math.isfinite(cmd):
                return Status.NONFINITE_COMMAND, k
            if cmd > dmax:
                cmd_c = dmax
                stats[St.N_SAT] += 1.0
            elif cmd < -dmax:
                cmd_c = -dmax
                stats[St.N_SAT] += 1.0
            else:
                cmd_c = cmd
            if p[P.ACT_RATE] < 0.5:
                x[X.DELTA_RAD] = cmd_c
            elif abs(cmd_c - x[X.DELTA_RAD]) >= p[P.RATE_MAX_RADPS] * p[P.TAU_S]:
                stats[St.N_RATE] += 1.0  # (cmd - delta) / tau at or beyond the rate limit: the actuator is at it
            _count_applied(stats, cmd_c)
            vx0 = x[X.VX_MPS]
            r0 = x[X.R_RADPS]
            _update_stats(stats, x, ls, dt, dff)
            for j in range(n_sub):
                if exact_lag:  # the steering lag in closed form over the step (vehiclemodel.stepping)
                    rk4_step_exact_actuator(x, t + j * h, h, cmd_c, v_cap, p, grid, ds, closed, work)
                else:
                    rk4_step(x, t + j * h, h, cmd_c, v_cap, p, grid, ds, closed, work)
                if j == 0:  # work = f(x) at the start of the period: a_y = v_y_dot + v_x r
                    stats[St.MAX_AY] = max(stats[St.MAX_AY], abs(work[X.VY_MPS] + vx0 * r0))
            code = _failure(x, grid, ds, closed, lim, stats, tan_beta_max)
            if code != Status.OK:
                _close_step(stats)
                return code, k + 1
        _close_step(stats)
        return Status.OK, n_ctrl

    return advance


@njit(cache=True, inline="always", error_model="numpy")
def _close_step(stats):
    if stats[St.STEP_MAX] >= stats[St.STEP_MIN]:
        stats[St.SUM_P2P] += stats[St.STEP_MAX] - stats[St.STEP_MIN]
        stats[St.N_STEPS] += 1.0


@njit(cache=True, error_model="numpy")
def record_row(row, x, t, grid, ds, closed, ls, p, diag, stats, nom):
    """The model's columns of one time-series row (layout :class:`~sumo_bridge.sim.results.Col`); the
    SUMO columns stay as they are (the loop fills them from the step's traffic context)."""
    s = x[X.S_M]
    xp, yp, pp = path_pose(grid, ds, closed, s, x[X.E_Y_M], x[X.E_PSI_RAD])
    i, j, f = interp_index(ds, grid.shape[1], closed, s)
    row[Col.T_S] = t
    row[Col.S_M] = s
    row[Col.X_M] = xp
    row[Col.Y_M] = yp
    row[Col.PSI_RAD] = math.atan2(math.sin(pp), math.cos(pp))
    row[Col.VX_MPS] = x[X.VX_MPS]
    row[Col.VY_MPS] = x[X.VY_MPS]
    row[Col.R_RADPS] = x[X.R_RADPS]
    row[Col.E_Y_M] = x[X.E_Y_M]
    row[Col.E_PSI_RAD] = x[X.E_PSI_RAD]
    row[Col.Y_L_M] = x[X.E_Y_M] + ls * math.sin(x[X.E_PSI_RAD])
    row[Col.KAPPA_1PM] = _lerp(grid, PathCol.KAPPA_1PM, i, j, f)
    row[Col.DELTA_RAD] = x[X.DELTA_RAD]
    row[Col.DELTA_CMD_RAD] = stats[St.LAST_CMD] if stats[St.N] > 0 else np.nan
    stepped = stats[St.STEP_MAX] >= stats[St.STEP_MIN]
    row[Col.DELTA_CMD_MIN_RAD] = stats[St.STEP_MIN] if stepped else np.nan
    row[Col.DELTA_CMD_MAX_RAD] = stats[St.STEP_MAX] if stepped else np.nan
    row[Col.DELTA_FF_RAD] = feedforward_steer_rad(row[Col.KAPPA_1PM], x[X.VX_MPS], nom)
    row[Col.SIGMA] = diag[Diag.SIGMA]
    row[Col.D_TRUE] = disturbance_mps(t, p)
    row[Col.D_HAT] = diag[Diag.D_HAT]
    row[Col.THETA_NORM] = diag[Diag.THETA_NORM]
    row[Col.MU] = _lerp(grid, PathCol.MU, i, j, f)
    row[Col.V_REF_MPS] = _lerp(grid, PathCol.VREF_MPS, i, j, f)
    return xp, yp, pp


@njit(cache=True, inline="always", error_model="numpy")
def _lerp(grid, c, i, j, f):
    return grid[c, i] + f * (grid[c, j] - grid[c, i])
