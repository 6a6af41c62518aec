"""The compiled hot path: plant + controller + observer between two SUMO steps.

:func:`make_advance` builds the kernel for one controller law; the kernel runs ``n_ctrl`` control
periods of ``dt_s``. In each it builds the observation, calls the law (a closure constant, so a new law
needs no change here), applies the steering command and integrates the plant with ``n_sub`` RK4
sub-steps. It updates running statistics at the control rate (so maxima and RMS are honest at 10
microseconds, not sampled at SUMO's rate) and stops at the first failure, returning its code. It allocates nothing.

Pure numerics: this module imports neither SUMO nor any package that does.
"""

from __future__ import annotations

import functools
import math
from enum import IntEnum

import numpy as np
from numba import njit

from controllers.base import Nom
from vehiclemodel.dynamics import N_X, P, disturbance_mps, rk4_step, speed_rate
from vehiclemodel.path import interp_index, path_interp, path_pose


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
    return st


@njit(cache=True, error_model="numpy")
def fill_obs(obs, x, t, dt, p, grid, ds, closed, v_cap):
    """Observation (controllers.base.Obs layout) from the plant state: full-state measurement.

    s_dot (P3) and a_x are computed directly (no tyre forces needed), so the observation costs a
    fraction of a right-hand-side evaluation.
    """
    s = x[0]
    i, j, f = interp_index(ds, grid.shape[1], closed, s)
    kap = grid[3, i] + f * (grid[3, j] - grid[3, i])
    obs[0] = t
    obs[1] = dt
    obs[2] = x[1]
    obs[3] = x[2]
    obs[4] = kap
    obs[5] = grid[4, i] + f * (grid[4, j] - grid[4, i])
    obs[6] = x[5]
    obs[8] = x[3]
    obs[9] = x[4]
    obs[10] = x[6]
    s_dot = (x[5] * math.cos(x[2]) - x[3] * math.sin(x[2])) / (1.0 - kap * x[1])  # (P3)
    obs[7] = speed_rate(x[5], s_dot, v_cap, p, grid, i, j, f)
    obs[11] = s_dot
    obs[12] = s


@njit(cache=True, error_model="numpy")
def fill_preview(obs, x, grid, ds, closed, base_m, time_s):
    """Path point l_d = base + time v_x ahead (along the path from the CG projection), in the vehicle
    frame: the geometric input of pure pursuit."""
    ld = base_m + time_s * x[5]
    xc, yc, psi = path_pose(grid, ds, closed, x[0], x[1], x[2])
    xa, ya, _ = path_pose(grid, ds, closed, x[0] + ld, 0.0, 0.0)
    dx = xa - xc
    dy = ya - yc
    c = math.cos(psi)
    s = math.sin(psi)
    obs[13] = c * dx + s * dy
    obs[14] = -s * dx + c * dy
    obs[15] = ld


@functools.cache
def make_advance(ctrl_step):
    """The kernel specialised to one controller law (a numba dispatcher), memoised per law.

    The law is a closure constant of the compiled kernel, not an argument: passing a numba function as
    an argument makes the dispatcher re-derive its type on every call (about 25 us per SUMO step,
    measured with cProfile), which is a tenth of our whole per-step cost at 1 kHz.
    Not disk-cached: numba keys a closure's cache entry on the pickled closure variables, and a
    dispatcher pickles with a per-process id, so every process would add an entry. Compiling costs
    about a second per controller per process; everything the kernel calls is cached.
    """
    return _build_advance(ctrl_step)


def _build_advance(ctrl_step):
    @njit(cache=False, error_model="numpy")
    def advance(x, t0, n_ctrl, n_sub, dt, v_cap, p, grid, ds, closed,
                nom, gains, mem, diag, obs, stats, lim, work):
        """Run ``n_ctrl`` control periods from time ``t0``. Returns (status, periods_done).

        ``work`` is a length-N_X scratch array (the RHS at the start of each RK4 step, for a_y).
        ``x``, ``mem``, ``diag``, ``stats`` are updated in place.
        """
        k1 = work
        h = dt / n_sub
        dmax = p[P.DELTA_MAX_RAD]
        ls = nom[Nom.LOOKAHEAD_M]
        ey_lim = lim[0]
        want_preview = nom[9] > 0.0 or nom[10] > 0.0
        tan_beta_max = math.tan(lim[1])
        for k in range(n_ctrl):
            t = t0 + k * dt
            fill_obs(obs, x, t, dt, p, grid, ds, closed, v_cap)
            if want_preview:
                fill_preview(obs, x, grid, ds, closed, nom[9], nom[10])
            cmd = ctrl_step(obs, nom, gains, mem, diag)
            stats[14] = cmd
            if not math.isfinite(cmd):
                return 5, k
            if cmd > dmax:
                cmd_c = dmax
                stats[12] += 1.0
            elif cmd < -dmax:
                cmd_c = -dmax
                stats[12] += 1.0
            else:
                cmd_c = cmd
            if p[P.ACT_RATE] < 0.5:
                x[6] = cmd_c
            vx0 = x[5]
            r0 = x[4]
            # statistics at the control rate (the state seen by the controller at this period)
            ey = x[1]
            yl = ey + ls * math.sin(x[2])
            d = x[6]
            stats[0] += 1.0
            stats[1] += ey * ey
            stats[2] = max(stats[2], abs(ey))
            stats[3] += yl * yl
            stats[4] = max(stats[4], abs(yl))
            stats[5] += d * d
            if stats[11] == stats[11]:  # not NaN: a previous period exists
                dd = d - stats[11]
                stats[6] += (dd / dt) ** 2
                stats[7] += abs(dd)
            stats[11] = d
            stats[8] = max(stats[8], abs(d))
            stats[10] += x[2] * x[2]
            for j in range(n_sub):
                rk4_step(x, t + j * h, h, cmd_c, v_cap, p, grid, ds, closed, k1)
                if j == 0:  # k1 = f(x) at the start of the period: lateral acceleration a_y = v_y_dot + v_x r
                    stats[9] = max(stats[9], abs(k1[3] + vx0 * r0))
            for i in range(N_X):
                if not math.isfinite(x[i]):
                    return 1, k + 1
            lim_ey = ey_lim if ey_lim > 0.0 else path_interp(grid, ds, closed, x[0], 8)
            if abs(x[1]) > lim_ey:
                return 2, k + 1
            # |beta| = atan(|v_y| / v_x) is monotone in the ratio: track the ratio, compare with tan(limit)
            ratio = abs(x[3]) / max(x[5], 0.1)
            stats[13] = max(stats[13], ratio)
            if ratio > tan_beta_max:
                return 3, k + 1
            if (not closed) and lim[2] > 0.0 and x[0] >= lim[2]:
                return 4, k + 1
        return 0, n_ctrl

    return advance


@njit(cache=True, error_model="numpy")
def record_row(row, x, t, grid, ds, closed, ls, p, diag, stats, ctx):
    """One time-series row (layout results.TIMESERIES_COLUMNS) from the state; ``ctx`` holds the SUMO
    side: [sumo_time_s, v_cap_mps, sumo_x_m, sumo_y_m, sumo_drift_m, gap_front_m]."""
    s = x[0]
    xp, yp, pp = path_pose(grid, ds, closed, s, x[1], x[2])
    i, j, f = interp_index(ds, grid.shape[1], closed, s)
    row[0] = t
    row[1] = ctx[0]
    row[2] = s
    row[3] = xp
    row[4] = yp
    row[5] = math.atan2(math.sin(pp), math.cos(pp))
    row[6] = x[5]
    row[7] = x[3]
    row[8] = x[4]
    row[9] = x[1]
    row[10] = x[2]
    row[11] = x[1] + ls * math.sin(x[2])
    row[12] = grid[3, i] + f * (grid[3, j] - grid[3, i])
    row[13] = x[6]
    row[14] = stats[14] if stats[0] > 0 else np.nan
    row[15] = diag[0]
    row[16] = disturbance_mps(t, p)
    row[17] = diag[1]
    row[18] = diag[2]
    row[19] = grid[5, i] + f * (grid[5, j] - grid[5, i])
    row[20] = grid[6, i] + f * (grid[6, j] - grid[6, i])
    row[21] = ctx[1] if math.isfinite(ctx[1]) else np.nan
    row[22] = ctx[2]
    row[23] = ctx[3]
    row[24] = ctx[4]
    row[25] = ctx[5]
    return xp, yp, pp
