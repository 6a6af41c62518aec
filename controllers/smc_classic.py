"""Conventional sliding-mode control, the paper's eq. (33) (docs/model.md 3.1), and its boundary-layer variant.

    sigma = x2 + c x1                                                             [m/s]   (docs/model.md 3.1)
    delta = -(1/b1) ( a_nom + b2 rho + c x2 + k sign(sigma) )                     [rad]   (33)
    delta = -(1/b1) ( a_nom + b2 rho + c x2 + k sat(sigma / phi) )                [rad]   (33), Fig. 7

- x1 = y_L [m], x2 [m/s], a_nom [m/s^2], b1 [(m/s^2)/rad], b2 rho [m/s^2] from :mod:`controllers.blocks`
  (the nominal Table-1 model; eq. 33 writes a(x), b1(x): the controller can only use the nominal ones).
- The paper states no sliding surface for this law; sigma = x2 + c x1 (no d_hat) is the standard one
  [docs/model.md 3.1, I]. No typo fix applies to eq. (33); sign(0) = 0.
- ``smc`` uses sign (chatters +-k/b1 = +-0.0058 rad at L_s = 5 m); ``smc-sat`` replaces sign(sigma) by
  sat(sigma/phi), sat(z) = clip(z, -1, 1), phi = 0.05 m/s [docs/model.md 3.1, A] (k/phi Ts = 0.06 at 1 kHz).
- Table 2: c = 5 1/s, k = 3 m/s^2 in both configurations (docs/model.md 3.6 (ii) gives no other values).
- Memoryless: ``mem`` has length 0. The returned command is *not* clipped (the loop applies the steering
  limit, as for every law).

Diagnostics: ``Diag.SIGMA`` = sigma [m/s]; ``Diag.AUX`` = the switching term k sign(sigma) or
k sat(sigma/phi) [m/s^2]; ``Diag.D_HAT`` and ``Diag.THETA_NORM`` stay NaN.
"""

from __future__ import annotations

from dataclasses import dataclass

from numba import njit

from .base import ControllerSpec, Diag, Obs, gain_index
from .blocks import lookahead_states, nominal_a_b1_b2, sat, sign


@dataclass(frozen=True, slots=True)
class SMCGains:
    """Conventional SMC with sign, Table 2 of the paper."""

    c_1ps: float = 5.0  # sliding-surface slope c [1/s]
    k_mps2: float = 3.0  # switching gain k [m/s^2]


@dataclass(frozen=True, slots=True)
class SMCSatGains:
    """Conventional SMC with the boundary layer sat(sigma/phi) (Fig. 7); Table 2 plus phi."""

    c_1ps: float = 5.0  # sliding-surface slope c [1/s]
    k_mps2: float = 3.0  # switching gain k [m/s^2]
    phi_mps: float = 0.05  # boundary-layer width phi [m/s] (not in the paper, docs/model.md 3.1 [A])


G = gain_index(SMCGains)
GS = gain_index(SMCSatGains)


@njit(cache=True, error_model="numpy")
def _equivalent_part(obs, nom, c):
    """sigma [m/s] and a_nom + b2 rho + c x2 [m/s^2] and b1 [(m/s^2)/rad]."""
    x1, x2 = lookahead_states(obs, nom)
    a, b1, b2 = nominal_a_b1_b2(obs, nom)
    sigma = x2 + c * x1
    return sigma, a + b2 * obs[Obs.KAPPA_1PM] + c * x2, b1


@njit(cache=True, error_model="numpy")
def smc_step(obs, nom, gains, mem, diag):
    """Conventional SMC, eq. (33) with sign.

        sigma = x2 + c x1                                                   [m/s]
        delta = -( a_nom + b2 rho + c x2 + k sign(sigma) ) / b1             [rad]

    Arguments: the law interface of :mod:`controllers.base`, gains :class:`SMCGains`, no memory. Returns
    delta_cmd [rad], unclipped; diagnostics sigma and k sign(sigma) [m/s^2].
    """
    sigma, eq, b1 = _equivalent_part(obs, nom, gains[G.C_1PS])
    sw = gains[G.K_MPS2] * sign(sigma)  # k sign(sigma)            [m/s^2]
    delta = -(eq + sw) / b1  # (33)
    diag[Diag.SIGMA] = sigma
    diag[Diag.AUX] = sw
    return delta


@njit(cache=True, error_model="numpy")
def smc_sat_step(obs, nom, gains, mem, diag):
    """Conventional SMC with a boundary layer, eq. (33) with sat(sigma/phi) (Fig. 7).

        delta = -( a_nom + b2 rho + c x2 + k sat(sigma / phi) ) / b1,   sat(z) = clip(z, -1, 1)   [rad]

    sigma as in :func:`smc_step`. Arguments: the law interface of :mod:`controllers.base`, gains
    :class:`SMCSatGains`, no memory. Returns delta_cmd [rad], unclipped; diagnostics sigma and the
    switching term [m/s^2].
    """
    sigma, eq, b1 = _equivalent_part(obs, nom, gains[GS.C_1PS])
    sw = gains[GS.K_MPS2] * sat(sigma / gains[GS.PHI_MPS])  # k sat(sigma/phi)   [m/s^2]
    delta = -(eq + sw) / b1  # (33), boundary layer
    diag[Diag.SIGMA] = sigma
    diag[Diag.AUX] = sw
    return delta


SPEC = ControllerSpec("smc", "conventional SMC (eq. 33, sign)", smc_step, SMCGains())


def boundary_layer_loop_gain(gains, dt_s: float, b1_plant: float = 1.0, b1_nominal: float = 1.0) -> float:
    """(k / phi) Ts b/b_hat: inside the boundary layer sigma_dot = -(k/phi)(b/b_hat) sigma, so the forward-Euler
    loop over one control period Ts is stable below 2 (docs/model.md 3.1: k/phi Ts = 0.06 at 1 kHz)."""
    return gains.k_mps2 / gains.phi_mps * dt_s * (b1_plant / b1_nominal)


SPEC_SAT = ControllerSpec("smc-sat", "conventional SMC with boundary layer sat(sigma/phi) (eq. 33, Fig. 7)",
                          smc_sat_step, SMCSatGains(), loop_gain=boundary_layer_loop_gain)

SPECS = (SPEC, SPEC_SAT)
