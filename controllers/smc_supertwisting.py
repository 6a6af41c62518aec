"""Super-twisting sliding-mode control, the paper's eq. (32) with its sign corrected (docs/model.md 3.2, 3.7 #1).

    sigma = x2 + c x1                                                         [m/s]
    delta = -(1/b1) ( a_nom + b2 rho + c x2 + alpha1 |sigma|^(1/2) sign(sigma) + z )
    z_dot = alpha2 sign(sigma),  z(0) = 0                                     (z in m/s^2)

The super-twisting terms sit inside b1^-1, giving Levant's form
sigma_dot = -alpha1 |sigma|^(1/2) sign(sigma) - z + phi(t). Anti-windup: z is frozen while the
unsaturated command exceeds the steering limit and z would push it further (docs/model.md 3.2 [A]).
Diagnostics: ``Diag.AUX`` holds z [m/s^2].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .base import ControllerSpec, Diag, Nom, Obs, gain_index
from .blocks import lookahead_states, nominal_a_b1_b2, sign


@dataclass(frozen=True, slots=True)
class STGains:
    """Super-twisting gains, Table 2 of the paper."""

    c_1ps: float = 5.0  # sliding-surface slope c [1/s]
    alpha1: float = 2.0  # super-twisting gain alpha1 of alpha1 |sigma|^(1/2) sign(sigma) [m^(1/2)/s^(3/2)]
    alpha2: float = 8.0  # integral gain alpha2 of z_dot = alpha2 sign(sigma) [m/s^3]
    anti_windup: float = 1.0  # 1: freeze z while the steering saturates


G = gain_index(STGains)


@njit(cache=True, error_model="numpy")
def st_step(obs, nom, gains, mem, diag):
    """Super-twisting SMC, eq. (32) with its sign corrected.

        sigma = x2 + c x1                                                                 [m/s]
        delta = -( a_nom + b2 rho + c x2 + alpha1 |sigma|^(1/2) sign(sigma) + z ) / b1      [rad]
        z <- z + Ts alpha2 sign(sigma)      (frozen while the command saturates and z drives it out)

    Arguments: the law interface of :mod:`controllers.base`, gains :class:`STGains`, ``mem = [z]``
    [m/s^2]. Returns delta_cmd [rad], unclipped; diagnostics sigma and z.
    """
    c = gains[G.C_1PS]
    alpha1 = gains[G.ALPHA1]
    alpha2 = gains[G.ALPHA2]
    x1, x2 = lookahead_states(obs, nom)
    a, b1, b2 = nominal_a_b1_b2(obs, nom)
    rho = obs[Obs.KAPPA_1PM]
    sigma = x2 + c * x1
    z = mem[0]
    delta = -(a + b2 * rho + c * x2 + alpha1 * math.sqrt(abs(sigma)) * sign(sigma) + z) / b1
    dmax = nom[Nom.DELTA_MAX_RAD]
    dz = alpha2 * sign(sigma)
    saturated = abs(delta) > dmax
    # z enters delta with a minus sign: dz > 0 drives delta down
    if not (gains[G.ANTI_WINDUP] > 0.5 and saturated and (-dz) * delta > 0.0):
        mem[0] = z + dz * obs[Obs.DT_S]
    diag[Diag.SIGMA] = sigma
    diag[Diag.AUX] = z
    return delta


def st_init(gains_arr, nom, obs0):
    """mem = [z(0) = 0] [m/s^2]."""
    return np.zeros(1)


SPEC = ControllerSpec("st-smc", "super-twisting SMC (eq. 32, sign corrected, anti-windup)", st_step, STGains(),
                      init_memory=st_init)
