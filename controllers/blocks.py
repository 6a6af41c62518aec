"""Shared pure pieces of the sliding-mode family (numba-compiled, scalar in, scalar out).

Control-oriented model (docs/model.md section 2; the paper's eq. 1 with g2 = [1, 0]'):

    x1 = y_L = e_y + L_s sin(e_psi)                                              (P6)
    x2 = v_x sin(e_psi) + v_y cos(e_psi) + L_s cos(e_psi) (r - rho s_dot)        (2.1)
    x1_dot = x2 + d,   x2_dot = a(x) + b1 delta + b2 rho                         (C1)
    a_nom = a11 v_y + a12 r  [+ v_x_dot (e_psi - L_s rho) - L_s v_x rho_dot]
    b1 = C_f/m + L_s l_f C_f / I_z,   b2 = -v_x^2
"""

from __future__ import annotations

import math

from numba import njit

from .base import Nom, Obs


@njit(cache=True, inline="always", error_model="numpy")
def sign(z):
    """sign with sign(0) = 0 (docs/model.md 3.0)."""
    if z > 0.0:
        return 1.0
    if z < 0.0:
        return -1.0
    return 0.0


@njit(cache=True, inline="always", error_model="numpy")
def sat(z):
    """sat(z) = clip(z, -1, 1)."""
    if z > 1.0:
        return 1.0
    if z < -1.0:
        return -1.0
    return z


@njit(cache=True, inline="always", error_model="numpy")
def clip(z, lo, hi):
    """z limited to [lo, hi] (same unit as z)."""
    if z > hi:
        return hi
    if z < lo:
        return lo
    return z


@njit(cache=True, inline="always", error_model="numpy")
def sgnpow(z, q):
    """sign(z) |z|^q: identical to z^q for odd integer q, safe for any q (docs/model.md 3.4).

    Integer q up to 32 is computed by repeated squaring (exact to rounding, and far cheaper than pow on
    the 10-microsecond hot path); other q use pow."""
    a = abs(z)
    n = int(q)
    if n == q and 0 <= n <= 32:
        out = 1.0
        base = a
        while n > 0:
            if n & 1:
                out *= base
            base *= base
            n >>= 1
        return sign(z) * out
    return sign(z) * a ** q


@njit(cache=True, error_model="numpy")
def lookahead_states(obs, nom):
    """(x1, x2) of the control-oriented model, eqs. (P6) and (2.1). x1 [m], x2 [m/s]."""
    ls = nom[Nom.LOOKAHEAD_M]
    epsi = obs[Obs.E_PSI_RAD]
    x1 = obs[Obs.E_Y_M] + ls * math.sin(epsi)
    x2 = (
        obs[Obs.VX_MPS] * math.sin(epsi)
        + obs[Obs.VY_MPS] * math.cos(epsi)
        + ls * math.cos(epsi) * (obs[Obs.R_RADPS] - obs[Obs.KAPPA_1PM] * obs[Obs.S_DOT_MPS])
    )
    return x1, x2


@njit(cache=True, inline="always", error_model="numpy")
def input_gain_b1(m, iz, lf, cf, ls):
    """b1 = C_f/m + L_s l_f C_f / I_z [(m/s^2)/rad] of (C1): how the road-wheel angle enters x2_dot.

    The one formula for b1: the laws (through :func:`nominal_a_b1_b2`) and the E4 stability bound
    (with the plant's perturbed values) both call it."""
    return cf / m + ls * lf * cf / iz


@njit(cache=True, inline="always", error_model="numpy")
def understeer_gradient(m, lf, lr, cf, cr):
    """K_v = l_r m/(C_f L) - l_f m/(C_r L) [rad s^2/m] of the linear single-track model with axle
    stiffnesses (Rajamani, *Vehicle Dynamics and Control*, eq. 3.15); > 0 understeers."""
    wb = lf + lr
    return lr * m / (cf * wb) - lf * m / (cr * wb)


@njit(cache=True, inline="always", error_model="numpy")
def feedforward_steer_rad(kappa, vx, nom):
    """delta_ff = kappa (L + K_v v_x^2) [rad]: the steady-state road-wheel angle the curvature kappa
    [1/m] demands of the nominal vehicle at speed vx [m/s] (Rajamani eq. 3.15). The steering a controller
    adds beyond the road's demand is delta - delta_ff (the effort measure of a fair comparison)."""
    kv = understeer_gradient(nom[Nom.MASS_KG], nom[Nom.LF_M], nom[Nom.LR_M], nom[Nom.CF_N_PER_RAD],
                             nom[Nom.CR_N_PER_RAD])
    return kappa * (nom[Nom.LF_M] + nom[Nom.LR_M] + kv * vx * vx)


@njit(cache=True, error_model="numpy")
def nominal_a_b1_b2(obs, nom):
    """a_nom [m/s^2], b1 [(m/s^2)/rad], b2 [m^2/s^2] of (C1) from the nominal Table-1 model."""
    m = nom[Nom.MASS_KG]
    iz = nom[Nom.IZ_KGM2]
    lf = nom[Nom.LF_M]
    lr = nom[Nom.LR_M]
    cf = nom[Nom.CF_N_PER_RAD]
    cr = nom[Nom.CR_N_PER_RAD]
    ls = nom[Nom.LOOKAHEAD_M]
    vx = max(obs[Obs.VX_MPS], 1.0)
    a11 = -(cf + cr) / (m * vx) + ls * (lr * cr - lf * cf) / (iz * vx)
    a12 = (lr * cr - lf * cf) / (m * vx) - ls * (lf * lf * cf + lr * lr * cr) / (iz * vx)
    a = a11 * obs[Obs.VY_MPS] + a12 * obs[Obs.R_RADPS]
    if nom[Nom.USE_BRACKET] > 0.5:
        rho = obs[Obs.KAPPA_1PM]
        rho_dot = obs[Obs.DKAPPA_DS_1PM2] * obs[Obs.S_DOT_MPS]
        a += obs[Obs.AX_MPS2] * (obs[Obs.E_PSI_RAD] - ls * rho) - ls * vx * rho_dot
    b1 = input_gain_b1(m, iz, lf, cf, ls)
    b2 = -vx * vx
    return a, b1, b2
