"""Nonlinear disturbance observer (DOB) of the paper's eq. (2), general gain row l = [l1, l2] (docs/model.md 3.3).

Control-oriented plant (eq. 1, docs/model.md 2.1; g2 = [1, 0]', g1 = [0, b]')::

    x1_dot = x2 + d                         x1 = y_L [m], x2 [m/s], d [m/s] (mismatched)
    x2_dot = a(x) + b u + b2 rho            a [m/s^2], b [(m/s^2)/rad], u = delta [rad]

Observer, eq. (2) with f = [x2, f2]', f2 = a_obs + b2 rho, g1 = [0, b_hat]'::

    p_dot = -l g2 p - l ( g2 (l x) + f(x) + g1(x) u )
          = -l1 p - l1 (l1 x1 + l2 x2) - l1 x2 - l2 (f2 + b_hat u)                    (2)
    d_hat = p + l x = p + l1 x1 + l2 x2                                                (2)

so that (docs/model.md 3.3, derived by substituting eq. 1)::

    d_hat_dot = l1 (d - d_hat) + l2 [ (a - a_obs) + (b - b_hat) u ]

- l2 = 0 (the paper's Table 2, l = [6, 0]): a first-order filter of d at rate l1 [1/s], independent of
  a_obs and b_hat, so the standard DOB and the DOB-FS coincide (docs/model.md 3.7 #6).
- l2 != 0: d_hat -> d + (l2/l1) [(a - a_obs) + (b - b_hat) u]; only then does a better a_obs matter.
- Standard DOB: a_obs = a_nom (nominal Table-1 model). DOB-FS (the paper's "improved" observer):
  a_obs = a_hat = a_nom + theta' xi (the fuzzy estimate of docs/model.md 3.5). The caller chooses f2.
- Initial condition p(0) = -l x(0), so d_hat(0) = 0 (docs/model.md Errata E8: p(0) = 0 instead makes d_hat(0) =
  l1 x1(0) and undershoots y_L by 0.21 m in the reference check).
- Discretisation: forward Euler at the control period Ts (docs/model.md 3.6), p_{k+1} = p_k + Ts p_dot(x_k, u_k),
  where u_k is the command applied over [t_k, t_k+1) (the law passes the clipped command). The loop
  d_hat_{k+1} = (1 - l1 Ts) d_hat_k + ... needs l1 Ts < 2 (l1 Ts = 0.006 at 1 kHz).

Units of the gains: l1 [1/s], l2 [-] (d_hat [m/s] = ... + l2 x2 [m/s]).
All functions are scalar in, scalar out, numba-compiled, and allocate nothing.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, error_model="numpy")
def dob_estimate(p, x1, x2, l1, l2):
    """d_hat = p + l1 x1 + l2 x2 [m/s], eq. (2).

    Parameters
    ----------
    p : float
        Observer internal state [m/s].
    x1, x2 : float
        y_L [m] and its disturbance-free rate [m/s].
    l1, l2 : float
        Observer gains [1/s] and [-].
    """
    return p + l1 * x1 + l2 * x2


@njit(cache=True, error_model="numpy")
def dob_p_dot(p, x1, x2, f2, b_hat, u, l1, l2):
    """dp/dt [m/s^2] of eq. (2).

    Parameters
    ----------
    p : float
        Observer internal state [m/s].
    x1, x2 : float
        y_L [m], x2 [m/s].
    f2 : float
        Second component of f: a_obs + b2 rho [m/s^2] (a_obs = a_nom for the DOB, a_hat for the DOB-FS).
    b_hat : float
        Input gain the observer assumes [(m/s^2)/rad].
    u : float
        Steering applied over the period [rad].
    l1, l2 : float
        Observer gains [1/s] and [-].
    """
    lx = l1 * x1 + l2 * x2  # l x               [m/s]
    # -l g2 p - l [g2 (l x) + f + g1 u];  l g2 = l1,  l f = l1 x2 + l2 f2,  l g1 u = l2 b_hat u
    return -l1 * p - (l1 * lx + l1 * x2 + l2 * (f2 + b_hat * u))


@njit(cache=True, error_model="numpy")
def dob_update(p, x1, x2, f2, b_hat, u, l1, l2, dt):
    """One forward-Euler step of eq. (2): p_{k+1} = p_k + dt p_dot [m/s]; ``dt`` in s."""
    return p + dt * dob_p_dot(p, x1, x2, f2, b_hat, u, l1, l2)


@njit(cache=True, error_model="numpy")
def dob_initial_state(x1, x2, l1, l2):
    """p(0) = -l x(0) [m/s], so that d_hat(0) = 0 (docs/model.md Errata E8)."""
    return -(l1 * x1 + l2 * x2)
