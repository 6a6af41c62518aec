"""DOB-based sliding-mode control with the double hyperbolic reaching law: ``asmc-dob`` and ``afsmc-dob``.

Common part (docs/model.md 3.3-3.5)::

    d_hat = p + l1 x1 + l2 x2                                          [m/s]    (2)
    sigma = x2 + c x1 + d_hat                                          [m/s]    (9)
    R(sigma) = k1 tanh(alpha sigma) + k2 |sigma| asinh(eta sgnpow(sigma, q))   [m/s^2]   (6)
    delta = -(1/b1) ( a_hat + b2 rho + c (x2 + d_hat) + R(sigma) )    [rad]    (10), corrected

Typo fixes (docs/model.md 3.7):

- #2, eq. (10): the spurious "+ d_hat" is dropped (it leaves -d_hat uncancelled in sigma_dot, eq. 13; read
  as a lost dot, and Assumption 4 sets d_hat_dot = 0) and the vehicle's b2 rho is added, as in Yang et al.
  u = -b^-1 [a + c (x2 + d_hat) + k sgn sigma].
- #3, eqs. (14)-(15): the closed loop is sigma_dot = (a - a_hat) + (b - b_hat) u + (c + l1) e_d - R(sigma)
  with e_d = d - d_hat (no extra sigma factor on the reaching terms); that is what this law realises.
- #4, eq. (20): printed theta_tilde_dot = +(1/gamma1) sigma xi doubles the sigma theta_tilde' xi term of
  eq. (19) instead of cancelling it; with theta_tilde = theta* - theta_hat (eq. 16) the correct law is
  theta_tilde_dot = -(1/gamma1) sigma xi, i.e. theta_hat_dot = +(1/gamma1) sigma xi.
- (3.3 with l2 = 0) d_hat_dot = l1 e_d, hence the (c + l1) e_d above (docs/model.md 3.7 #5).
- #7: sigma^q is coded as sgnpow(sigma, q) = sign(sigma) |sigma|^q (identical for odd q = 9).
- Remark 2: b_hat = b1 (nominal, constant), so eq. (21) and gamma2 are not used.

``asmc-dob`` (docs/model.md 3.4): a_hat = a_nom (the nominal Table-1 model,
:func:`controllers.blocks.nominal_a_b1_b2`) and the standard DOB (f2 = a_nom + b2 rho). No adaptation
("ASMC" performs none, docs/model.md 3.7 #14).

``afsmc-dob`` (docs/model.md 3.5): the fuzzy correction form

    a_hat = a_nom + theta' xi(z),   theta(0) = 0                                  (3), docs/model.md 3.5
    theta_dot = (1/gamma1) ( sigma xi(z) - kappa theta )                          (20) sign-corrected,
                                                                                  sigma-modification kappa
    optional projection |theta_i| <= theta_max (clip after each step)

- fuzzy inputs z: ``fuzzy_inputs`` = 0: (x1, x2) (seed eq. 3), 1: (beta, r) (docs/model.md 3.5 option B);
  see :mod:`controllers.fuzzy` for the 5 x 5 Gaussian partition.
- observer: ``observer`` = 0: standard DOB (f2 = a_nom + b2 rho), 1: DOB-FS (f2 = a_hat + b2 rho). With
  l2 = 0 both are identical (docs/model.md 3.7 #6); l2 != 0 is supported.
- freeze (anti-windup, docs/model.md 3.5 [A]): with ``freeze_on_saturation`` = 1, theta is not updated in a
  period where |delta_cmd| > delta_max (``Nom.DELTA_MAX_RAD``) and the update would move the command further
  out (the same directional rule as st-smc's z). During saturation sigma_dot is not the designed one, so
  the gradient sigma xi would otherwise integrate the actuator limit into theta.
- With kappa = 0 and no projection/freeze, V = sigma^2/2 + (gamma1/2) |theta* - theta|^2 (eq. 11 without
  the b-part) satisfies V_dot = sigma ((c + l1) e_d + w) - sigma R(sigma) (docs/model.md 3.7 #3-#5), i.e. V
  decreases wherever k1 tanh(alpha |sigma|) > |w + (c + l1) e_d|.

Discrete implementation (docs/model.md 3.6): zero-order hold at the control period Ts = ``obs[Obs.DT_S]``; p and
theta by forward Euler at Ts, *after* computing the command from the values at t_k. The DOB is fed the
command clipped to +-delta_max (the loop applies that clip; the actual road-wheel angle obs[DELTA_RAD] is
the *previous* period's) unless ``dob_u_measured`` = 1. The returned command is not clipped.
The boundary layer of tanh needs k1 alpha Ts (1 + l2) b/b_hat < 2 (Errata E4); :func:`reaching_loop_gain` gives it.

Units: c [1/s], k1, k2 [m/s^2], alpha [s/m], eta [(s/m)^q], q [-], l1 [1/s], l2 [-], gamma1 [s^2]
(V in (m/s)^2, theta in m/s^2), kappa_sigma_s [s], theta_max_mps2 [m/s^2].

Memory layout (float64):

- ``asmc-dob``: mem[0] = p [m/s].
- ``afsmc-dob``: mem[0] = p [m/s]; mem[1:26] = theta [m/s^2] (rule order of :mod:`controllers.fuzzy`);
  mem[26:51] = xi, a scratch segment the step overwrites every call (kept in mem so the step allocates
  nothing; it holds the basis functions of the last call, useful for inspection).

Diagnostics: ``Diag.SIGMA`` = sigma [m/s]; ``Diag.D_HAT`` = d_hat [m/s] (the value used at t_k);
``Diag.THETA_NORM`` = |theta|_2 [m/s^2] after the update (afsmc-dob; NaN for asmc-dob);
``Diag.AUX`` = asmc-dob: the reaching term R(sigma) [m/s^2]; afsmc-dob: the fuzzy correction
theta' xi(z) [m/s^2] used at t_k.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numba import njit

from .base import ControllerSpec, Diag, Nom, Obs, gain_index
from .blocks import lookahead_states, nominal_a_b1_b2, sgnpow
from .fuzzy import N_RULES, fuzzy_basis, fuzzy_inputs, fuzzy_partition
from .observers import dob_estimate, dob_initial_state, dob_update


@dataclass(frozen=True, slots=True)
class ASMCDOBGains:
    """ASMC-DOB: DOB + double hyperbolic reaching law with the nominal model. Defaults: Table 2."""

    c_1ps: float = 5.0  # sliding-surface slope c [1/s]
    k1_mps2: float = 1e4  # tanh gain k1 [m/s^2]
    k2_mps2: float = 1e4  # asinh gain k2 [m/s^2]
    alpha: float = 15.0  # tanh slope alpha [s/m]
    eta: float = 10.0  # asinh scale eta [(s/m)^q]
    q: float = 9.0  # power q [-] (odd integer in the paper)
    l1_1ps: float = 6.0  # DOB gain l1 [1/s]
    l2: float = 0.0  # DOB gain l2 [-] (Table 2: l = [6, 0])
    dob_u_measured: float = 0.0  # 0: DOB uses the clipped command, 1: the measured road-wheel angle


@dataclass(frozen=True, slots=True)
class AFSMCDOBGains(ASMCDOBGains):
    """AFSMC-DOB (proposed controller): ASMC-DOB's gains (the same, first, in the same order) plus those of
    the adaptive fuzzy a_hat. Defaults: Table 2."""

    gamma1: float = 0.05  # adaptation weight gamma1 [s^2] (theta_dot = (1/gamma1) (...))
    kappa_sigma_s: float = 0.0  # sigma-modification kappa [s] (0: off, as in the paper)
    projection: float = 0.0  # 1: clip every theta_i to +-theta_max_mps2
    theta_max_mps2: float = 50.0  # projection bound [m/s^2]
    fuzzy_inputs: float = 0.0  # 0: z = (x1, x2) (seed eq. 3), 1: z = (beta, r) (docs/model.md 3.5 B)
    observer: float = 1.0  # 0: standard DOB (a_nom), 1: DOB-FS (a_hat)
    freeze_on_saturation: float = 1.0  # 1: no adaptation step that drives a saturated command further


G = gain_index(AFSMCDOBGains)
GA = gain_index(ASMCDOBGains)


class M(IntEnum):
    """Memory layout (afsmc-dob uses all of it, asmc-dob only P)."""

    P = 0  # DOB internal state p [m/s]
    THETA = 1  # theta_1 .. theta_25 [m/s^2] at mem[1:26]
    XI = 1 + N_RULES  # xi_1 .. xi_25 scratch at mem[26:51]


ASMC_MEM_LEN = 1
AFSMC_MEM_LEN = 1 + 2 * N_RULES
_XI0 = int(M.XI)  # plain int: the offset argument of fuzzy_basis


@njit(cache=True, error_model="numpy")
def reaching_term(sigma, k1, alpha, k2, eta, q):
    """R(sigma) = k1 tanh(alpha sigma) + k2 |sigma| asinh(eta sgnpow(sigma, q)) [m/s^2], eq. (6)."""
    return k1 * math.tanh(alpha * sigma) + k2 * abs(sigma) * math.asinh(eta * sgnpow(sigma, q))


@njit(cache=True, error_model="numpy")
def _dob_u(delta, obs, dmax, measured):
    """Steering the DOB assumes over the period [rad]."""
    if measured > 0.5:
        return obs[Obs.DELTA_RAD]
    if delta > dmax:
        return dmax
    if delta < -dmax:
        return -dmax
    return delta


@njit(cache=True, inline="always", error_model="numpy")
def _sliding(obs, nom, p, c, l1, l2):
    """(x1, x2, a_nom, b1, b2 rho, d_hat, sigma): the control-oriented states (P6), (2.1), the nominal
    model (C1), the DOB estimate (2) and the sliding variable (9) at this period."""
    x1, x2 = lookahead_states(obs, nom)
    a_nom, b1, b2 = nominal_a_b1_b2(obs, nom)
    d_hat = dob_estimate(p, x1, x2, l1, l2)  # (2)
    return x1, x2, a_nom, b1, b2 * obs[Obs.KAPPA_1PM], d_hat, x2 + c * x1 + d_hat  # (9)


@njit(cache=True, error_model="numpy")
def asmc_dob_step(obs, nom, gains, mem, diag):
    """ASMC-DOB, eqs. (2), (6), (9), (10) corrected: the nominal model and the standard DOB.

        d_hat = p + l1 x1 + l2 x2,   sigma = x2 + c x1 + d_hat                              [m/s]
        delta = -( a_nom + b2 rho + c (x2 + d_hat) + R(sigma) ) / b1                          [rad]
        p <- p + Ts p_dot (the DOB, fed the clipped command)

    with R(sigma) = k1 tanh(alpha sigma) + k2 |sigma| asinh(eta sgnpow(sigma, q)) [m/s^2]
    (:func:`reaching_term`). Arguments: the law interface of :mod:`controllers.base`, gains
    :class:`ASMCDOBGains`, ``mem = [p]``. Returns delta_cmd [rad], unclipped; diagnostics sigma, d_hat and
    R(sigma).
    """
    c, l1, l2 = gains[GA.C_1PS], gains[GA.L1_1PS], gains[GA.L2]
    p = mem[M.P]
    x1, x2, a_nom, b1, b2rho, d_hat, sigma = _sliding(obs, nom, p, c, l1, l2)
    reach = reaching_term(sigma, gains[GA.K1_MPS2], gains[GA.ALPHA], gains[GA.K2_MPS2], gains[GA.ETA],
                          gains[GA.Q])
    delta = -(a_nom + b2rho + c * (x2 + d_hat) + reach) / b1  # (10) corrected, 3.7 #2
    u = _dob_u(delta, obs, nom[Nom.DELTA_MAX_RAD], gains[GA.DOB_U_MEASURED])
    mem[M.P] = dob_update(p, x1, x2, a_nom + b2rho, b1, u, l1, l2, obs[Obs.DT_S])  # (2), forward Euler
    diag[Diag.SIGMA] = sigma
    diag[Diag.D_HAT] = d_hat
    diag[Diag.AUX] = reach
    return delta


@njit(cache=True, error_model="numpy")
def afsmc_dob_step(obs, nom, gains, mem, diag):
    """AFSMC-DOB, eqs. (2), (3), (6), (9), (10), (20) corrected: the fuzzy-corrected model and DOB-FS.

        a_hat = a_nom + theta' xi(z)                                                          [m/s^2]
        delta = -( a_hat + b2 rho + c (x2 + d_hat) + R(sigma) ) / b1                          [rad]
        theta <- theta + (Ts / gamma1) ( sigma xi(z) - kappa theta )    (frozen while saturating)

    sigma, d_hat and R(sigma) as in :func:`asmc_dob_step`; the DOB uses a_hat (``observer`` = 1) or a_nom.
    Arguments: the law interface of :mod:`controllers.base`, gains :class:`AFSMCDOBGains`, memory
    ``[p, theta (25), xi scratch (25)]``. Returns delta_cmd [rad], unclipped; diagnostics sigma, d_hat,
    |theta| and theta' xi.
    """
    c, l1, l2 = gains[G.C_1PS], gains[G.L1_1PS], gains[G.L2]
    dt = obs[Obs.DT_S]
    p = mem[M.P]
    x1, x2, a_nom, b1, b2rho, d_hat, sigma = _sliding(obs, nom, p, c, l1, l2)
    # fuzzy correction theta' xi(z), eq. (3); xi goes into the scratch segment of mem
    option = 1 if gains[G.FUZZY_INPUTS] > 0.5 else 0
    z1, z2 = fuzzy_inputs(option, x1, x2, obs)
    r1, w1, r2, w2 = fuzzy_partition(option)
    fuzzy_basis(z1, z2, r1, w1, r2, w2, mem, _XI0)
    a_fz = 0.0
    for i in range(N_RULES):
        a_fz += mem[M.THETA + i] * mem[M.XI + i]
    a_hat = a_nom + a_fz  # docs/model.md 3.5
    reach = reaching_term(sigma, gains[G.K1_MPS2], gains[G.ALPHA], gains[G.K2_MPS2], gains[G.ETA], gains[G.Q])
    delta = -(a_hat + b2rho + c * (x2 + d_hat) + reach) / b1  # (10) corrected, 3.7 #2
    dmax = nom[Nom.DELTA_MAX_RAD]
    # observer: DOB (a_nom) or DOB-FS (a_hat), forward Euler
    u = _dob_u(delta, obs, dmax, gains[G.DOB_U_MEASURED])
    a_obs = a_hat if gains[G.OBSERVER] > 0.5 else a_nom
    mem[M.P] = dob_update(p, x1, x2, a_obs + b2rho, b1, u, l1, l2, dt)
    # adaptive law (20), sign-corrected (3.7 #4), with sigma-modification
    rate = dt / gains[G.GAMMA1]
    kappa = gains[G.KAPPA_SIGMA_S]
    d_afz = 0.0  # change of theta' xi this update would cause [m/s^2]
    for i in range(N_RULES):
        d_afz += rate * (sigma * mem[M.XI + i] - kappa * mem[M.THETA + i]) * mem[M.XI + i]
    # delta = -(... + theta' xi ...)/b1: d_afz > 0 moves delta down
    frozen = gains[G.FREEZE_ON_SATURATION] > 0.5 and abs(delta) > dmax and (-d_afz) * delta > 0.0
    proj = gains[G.PROJECTION] > 0.5
    tmax = gains[G.THETA_MAX_MPS2]
    nrm2 = 0.0
    for i in range(N_RULES):
        th = mem[M.THETA + i]
        if not frozen:
            th += rate * (sigma * mem[M.XI + i] - kappa * th)
            if proj:
                if th > tmax:
                    th = tmax
                elif th < -tmax:
                    th = -tmax
            mem[M.THETA + i] = th
        nrm2 += th * th
    diag[Diag.SIGMA] = sigma
    diag[Diag.D_HAT] = d_hat
    diag[Diag.THETA_NORM] = math.sqrt(nrm2)
    diag[Diag.AUX] = a_fz
    return delta


def _dob_memory(gains_arr, nom, obs0, n: int) -> np.ndarray:
    """Zero memory of length n with p(0) = -(l1 x1(0) + l2 x2(0)), so d_hat(0) = 0 (Errata E8)."""
    x1, x2 = lookahead_states(np.asarray(obs0, dtype=np.float64), np.asarray(nom, dtype=np.float64))
    mem = np.zeros(n)
    mem[M.P] = dob_initial_state(x1, x2, gains_arr[GA.L1_1PS], gains_arr[GA.L2])
    return mem


def asmc_dob_init(gains_arr, nom, obs0):
    """mem = [p(0)] (see :func:`_dob_memory`)."""
    return _dob_memory(gains_arr, nom, obs0, ASMC_MEM_LEN)


def afsmc_dob_init(gains_arr, nom, obs0):
    """mem = [p(0), theta(0) = 0 (25), xi scratch (25)], p(0) as for asmc-dob (l1, l2 sit at the same
    places in both gain layouts)."""
    return _dob_memory(gains_arr, nom, obs0, AFSMC_MEM_LEN)


def reaching_loop_gain(gains, dt_s: float, b1_plant: float = 1.0, b1_nominal: float = 1.0) -> float:
    """k1 alpha Ts (1 + l2) b/b_hat: the linearised boundary-layer loop gain; stable below 2 (Errata E4).

    sigma = x2 + c x1 + d_hat carries (1 + l2) x2 (d_hat = p + l1 x1 + l2 x2), so sigma_dot sees the
    steering through (1 + l2) b; the controller divides by its nominal b_hat. The one place this bound is
    computed: the run's stability warning and the reproduction table both call it.

    Parameters
    ----------
    gains : ASMCDOBGains | AFSMCDOBGains
    dt_s : float
        Control period Ts [s].
    b1_plant, b1_nominal : float
        The plant's true b1 and the controller's nominal b1 [(m/s^2)/rad] (:func:`controllers.blocks.input_gain_b1`).
    """
    return gains.k1_mps2 * gains.alpha * dt_s * ((1.0 + gains.l2) * b1_plant / b1_nominal)


# docs/model.md 3.6 (ii)
_REALISTIC_COMMON = dict(
    c_1ps=5.0, k1_mps2=15.0, k2_mps2=5.0, alpha=15.0, eta=10.0, q=9.0, l1_1ps=6.0, l2=0.0
)

SPEC_ASMC = ControllerSpec("asmc-dob", "DOB + double hyperbolic reaching law, nominal model (eqs. 2, 6, 9, 10 "
                           "corrected)", asmc_dob_step,
                           {"paper": ASMCDOBGains(), "realistic": ASMCDOBGains(**_REALISTIC_COMMON)},
                           init_memory=asmc_dob_init, loop_gain=reaching_loop_gain)

# realistic: sigma-modification on (Errata E8), projection, fuzzy inputs (beta, r), DOB-FS, freeze
_AFSMC_REALISTIC = AFSMCDOBGains(**_REALISTIC_COMMON, gamma1=0.05, kappa_sigma_s=0.01, projection=1.0,
                                 theta_max_mps2=50.0, fuzzy_inputs=1.0, observer=1.0, freeze_on_saturation=1.0)
SPEC_AFSMC = ControllerSpec("afsmc-dob", "adaptive fuzzy SMC + DOB-FS, double hyperbolic reaching law (eqs. 2-10, "
                            "20 corrected)", afsmc_dob_step, {"paper": AFSMCDOBGains(), "realistic": _AFSMC_REALISTIC},
                            init_memory=afsmc_dob_init, loop_gain=reaching_loop_gain)

SPECS = (SPEC_ASMC, SPEC_AFSMC)
