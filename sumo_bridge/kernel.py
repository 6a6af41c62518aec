"""The compiled hot path: plant + controller + observer between two SUMO steps.

:func:`advance` runs ``n_ctrl`` control periods of ``dt_s``; in each it builds the observation, calls the
controller's compiled law (passed in as a first-class numba function, so a new law needs no change
here), applies the steering command and integrates the plant with ``n_sub`` RK4 sub-steps. It updates
running statistics at the control rate (so maxima and RMS are honest at 10 microseconds, not sampled at
SUMO's rate) and stops at the first failure, returning its code. It allocates nothing.

Pure numerics: this module imports neither SUMO nor any package that does.
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np
from numba import njit

from controllers.base import Nom
from vehiclemodel.dynamics import N_X, P, plant_rhs, rk4_step
from vehiclemodel.path import path_interp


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
    MAX_BETA = 13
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


@njit(cache=True)
def fill_obs(obs, x, t, dt, p, grid, ds, closed, v_cap, scratch):
    """Observation (controllers.base.Obs layout) from the plant state: full-state measurement."""
    s = x[0]
    obs[0] = t
    obs[1] = dt
    obs[2] = x[1]
    obs[3] = x[2]
    kap = path_interp(grid, ds, closed, s, 3)
    obs[4] = kap
    obs[5] = path_interp(grid, ds, closed, s, 4)
    obs[6] = x[5]
    obs[8] = x[3]
    obs[9] = x[4]
    obs[10] = x[6]
    # s_dot and a_x from the plant RHS at the current state
    plant_rhs(x, t, x[6], v_cap, p, grid, ds, closed, scratch)
    obs[7] = scratch[5]
    obs[11] = scratch[0]
    obs[12] = s


@njit(cache=True)
def advance(x, t0, n_ctrl, n_sub, dt, v_cap, p, grid, ds, closed,
            ctrl_step, nom, gains, mem, diag, obs, stats, lim, work):
    """Run ``n_ctrl`` control periods from time ``t0``. Returns (status, periods_done).

    ``work`` is a (6, N_X) scratch array. ``x``, ``mem``, ``diag``, ``stats`` are updated in place.
    """
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    xt = work[4]
    scr = work[5]
    h = dt / n_sub
    dmax = p[P.DELTA_MAX_RAD]
    ls = nom[Nom.LOOKAHEAD_M]
    ey_lim = lim[0]
    for k in range(n_ctrl):
        t = t0 + k * dt
        fill_obs(obs, x, t, dt, p, grid, ds, closed, v_cap, scr)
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
        ay = scr[3] + x[5] * x[4]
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
        stats[9] = max(stats[9], abs(ay))
        stats[10] += x[2] * x[2]
        for j in range(n_sub):
            rk4_step(x, t + j * h, h, cmd_c, v_cap, p, grid, ds, closed, k1, k2, k3, k4, xt)
        for i in range(N_X):
            if not math.isfinite(x[i]):
                return 1, k + 1
        lim_ey = ey_lim if ey_lim > 0.0 else path_interp(grid, ds, closed, x[0], 8)
        if abs(x[1]) > lim_ey:
            return 2, k + 1
        beta = math.atan2(x[3], max(x[5], 0.1))
        stats[13] = max(stats[13], abs(beta))
        if abs(beta) > lim[1]:
            return 3, k + 1
        if (not closed) and lim[2] > 0.0 and x[0] >= lim[2]:
            return 4, k + 1
    return 0, n_ctrl
