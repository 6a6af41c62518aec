"""RK4 with the steering actuator integrated exactly: the plant step of the ``realistic`` configuration.

The rate-limited steering lag (docs/model.md 4.1, errata E6)

    delta_dot = clip((delta_cmd - delta) / tau, -R, R)                                            (A1)

is decoupled from the other six states: it reads only delta and the command, which the loop holds over
the control period (zero-order hold). Over a step it therefore has a closed-form solution
(:func:`steer_lag_exact`): with u = delta_cmd - delta(0) and the band b = R tau,

    |u| <= b:  delta(t) = delta_cmd - u exp(-t / tau)                                             (A2)
    |u| >  b:  delta(t) = delta(0) + sign(u) R t                     for t <= t_s = (|u| - b) / R
               delta(t) = delta_cmd - sign(u) b exp(-(t - t_s) / tau)   after

(a ramp at the rate limit until the error enters the band, then the lag's exponential). Classical RK4
integrates (A1) poorly where the clip switches (a kink in the right-hand side, so a local error of order
h^2 rather than h^5), and such switching is what a law near the grip limit does: on the catalogue's
OpenStreetMap junction turns it is the largest source of the plant's integration error (docs/model.md
3.6, the plant step, gives the figures and the commands). :func:`rk4_step_exact_actuator` evaluates the other
states' right-hand side (:func:`~vehiclemodel.dynamics.rhs_scalars`) at the RK4 stages with the exact
delta of (A2) at the stage times (t, t + h/2, t + h), and sets delta(t + h) from (A2): the same ODE, the
same converged solution.

Pure numerics: no SUMO, no allocation in the compiled functions.
"""

from __future__ import annotations

import math

from numba import njit

from .dynamics import N_X, P, X, rhs_scalars, settle_low_speed


@njit(cache=True, inline="always", error_model="numpy")
def steer_lag_exact(delta0, delta_cmd, t, tau_s, rate_max_radps):
    """delta(t) [rad] of the rate-limited lag (A1) from delta(0) = ``delta0`` with the command held: (A2)."""
    u = delta_cmd - delta0
    band = rate_max_radps * tau_s
    if abs(u) <= band:
        return delta_cmd - u * math.exp(-t / tau_s)
    sg = 1.0 if u > 0.0 else -1.0
    t_s = (abs(u) - band) / rate_max_radps  # end of the ramp at the rate limit
    if t <= t_s:
        return delta0 + sg * rate_max_radps * t
    return delta_cmd - sg * band * math.exp(-(t - t_s) / tau_s)


@njit(cache=True, error_model="numpy")
def rk4_step_exact_actuator(x, t, h, delta_cmd, v_cap, p, grid, ds, closed, k1):
    """One RK4 step of the plant, in place on x, with the steering angle from (A2) (the command held).

    The six other states use the classical RK4 stages of :func:`~vehiclemodel.dynamics.rk4_step`, with
    delta at each stage's time from (A2) instead of delta's own RK4 stage; delta(t + h) is (A2) too.
    ``k1`` (length N_X) receives f(x) at the start of the step, as from ``rk4_step`` (delta's entry is
    the clipped rate (A1) at the start). Only for the rate-limited actuator (``P.ACT_RATE`` = 1).
    """
    s, ey, ep, vy, r, vx, dl = (x[X.S_M], x[X.E_Y_M], x[X.E_PSI_RAD], x[X.VY_MPS], x[X.R_RADPS],
                                x[X.VX_MPS], x[X.DELTA_RAD])
    hh = 0.5 * h
    tau = p[P.TAU_S]
    rmax = p[P.RATE_MAX_RADPS]
    d_mid = steer_lag_exact(dl, delta_cmd, hh, tau, rmax)
    d_end = steer_lag_exact(dl, delta_cmd, h, tau, rmax)
    a = rhs_scalars(s, ey, ep, vy, r, vx, dl, t, delta_cmd, v_cap, p, grid, ds, closed)
    b = rhs_scalars(s + hh * a[0], ey + hh * a[1], ep + hh * a[2], vy + hh * a[3], r + hh * a[4],
                    vx + hh * a[5], d_mid, t + hh, delta_cmd, v_cap, p, grid, ds, closed)
    c = rhs_scalars(s + hh * b[0], ey + hh * b[1], ep + hh * b[2], vy + hh * b[3], r + hh * b[4],
                    vx + hh * b[5], d_mid, t + hh, delta_cmd, v_cap, p, grid, ds, closed)
    e = rhs_scalars(s + h * c[0], ey + h * c[1], ep + h * c[2], vy + h * c[3], r + h * c[4],
                    vx + h * c[5], d_end, t + h, delta_cmd, v_cap, p, grid, ds, closed)
    w = h / 6.0
    for k in range(N_X):
        k1[k] = a[k]
    x[X.S_M] = s + w * (a[0] + 2.0 * b[0] + 2.0 * c[0] + e[0])
    x[X.E_Y_M] = ey + w * (a[1] + 2.0 * b[1] + 2.0 * c[1] + e[1])
    x[X.E_PSI_RAD] = ep + w * (a[2] + 2.0 * b[2] + 2.0 * c[2] + e[2])
    x[X.VY_MPS] = vy + w * (a[3] + 2.0 * b[3] + 2.0 * c[3] + e[3])
    x[X.R_RADPS] = r + w * (a[4] + 2.0 * b[4] + 2.0 * c[4] + e[4])
    x[X.VX_MPS] = vx + w * (a[5] + 2.0 * b[5] + 2.0 * c[5] + e[5])
    x[X.DELTA_RAD] = d_end
    settle_low_speed(x, p)  # as every integrator: never reversing, kinematic at the lowest speeds


__all__ = ["steer_lag_exact", "rk4_step_exact_actuator"]
