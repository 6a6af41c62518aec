"""Pure lateral tyre-force laws (docs/model.md 1.3). Slip angle alpha [rad] -> lateral force [N].

Positive alpha gives positive force. All laws have initial slope C (the axle cornering stiffness).
"""

from __future__ import annotations

import math

from numba import njit

from .pacejka import pacejka_force_n

LINEAR, LINEAR_MU, DUGOFF, PACEJKA = 0, 1, 2, 3


@njit(cache=True, inline="always", error_model="numpy")
def dugoff_force_n(alpha_rad, c_n_per_rad, fz_n, mu):
    """Dugoff, pure lateral slip (docs/model.md 1.3):

        t = tan(alpha); lambda = mu F_z / (2 C |t|); f = lambda (2 - lambda) if lambda < 1 else 1;
        F_y = C t f

    Linear up to F = mu F_z / 2, then saturates monotonically toward mu F_z (no post-peak drop).
    """
    t = math.tan(alpha_rad)
    at = abs(t)
    if at < 1e-300:
        return c_n_per_rad * t
    lam = mu * fz_n / (2.0 * c_n_per_rad * at)
    f = lam * (2.0 - lam) if lam < 1.0 else 1.0
    return c_n_per_rad * t * f


@njit(cache=True, inline="always", error_model="numpy")
def tyre_force_n(model, alpha_rad, c_n_per_rad, fz_n, mu):
    """Dispatch on the tyre model code: LINEAR (C alpha), LINEAR_MU (mu C alpha), DUGOFF, PACEJKA."""
    if model == DUGOFF:
        return dugoff_force_n(alpha_rad, c_n_per_rad, fz_n, mu)
    if model == PACEJKA:
        return pacejka_force_n(alpha_rad, c_n_per_rad, fz_n, mu)
    if model == LINEAR_MU:
        return mu * c_n_per_rad * alpha_rad
    return c_n_per_rad * alpha_rad
