"""Discrete LQR on the lateral error states with curvature feed-forward (Rajamani, *Vehicle Dynamics and
Control*, 2nd ed., sec. 2.5 and 3.2; as in Apollo's ``lat_controller``). Not in the paper: a baseline.

Error states x = [e_y, e_y_dot, e_psi, e_psi_dot] of the linear single-track model (axle stiffnesses):

    x_dot = A(v) x + B delta + B2 psi_des_dot                              (Rajamani 2.45)
    A = [[0, 1, 0, 0],
         [0, -(Cf+Cr)/(m v), (Cf+Cr)/m, (lr Cr - lf Cf)/(m v)],
         [0, 0, 0, 1],
         [0, (lr Cr - lf Cf)/(Iz v), (lf Cf - lr Cr)/Iz, -(lf^2 Cf + lr^2 Cr)/(Iz v)]]
    B = [0, Cf/m, 0, lf Cf/Iz]

discretised with a zero-order hold at the control period Ts; K(v) from the discrete Riccati equation
(``scipy.linalg.solve_discrete_are``) with Q_d = Q Ts, R_d = R Ts, tabulated every 1 m/s over 1..60 m/s
and interpolated in v (gain scheduling). The command is

    delta = -K(v) x + delta_ff,
    delta_ff = kappa (L + k_v v^2) - K_3 (l_r kappa - l_f m v^2 kappa / (C_r L))      (Rajamani 3.13)
    k_v = l_r m / (C_f L) - l_f m / (C_r L)                  (understeer gradient, axle stiffnesses)

which cancels the steady-state heading and lateral errors of the linear model on a constant curvature.
The gain table is built in ``init_memory`` (Python, scipy) and lives in the law's memory, so the compiled
step only interpolates. Diagnostics: ``Diag.AUX`` holds delta_ff [rad].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .base import ControllerSpec, Diag, Nom, Obs, gain_index
from .blocks import understeer_gradient

V_MIN_MPS, V_MAX_MPS, DV_MPS = 1.0, 60.0, 1.0
N_V = int(round((V_MAX_MPS - V_MIN_MPS) / DV_MPS)) + 1


@dataclass(frozen=True, slots=True)
class LQRGains:
    """Weights: Apollo's lateral controller defaults (matrix_q = [0.05, 0, 1, 0], matrix_r = 1). A harder
    e_y weight (q_ey = 1) follows the paper track to millimetres but, blind to the 0.7 rad/s steering-rate
    limit, goes unstable recovering from a 1 m offset at 20 m/s in the ``realistic`` configuration."""

    q_ey: float = 0.05  # weight on e_y [1/m^2]
    q_ey_dot: float = 0.0  # weight on e_y_dot [s^2/m^2]
    q_epsi: float = 1.0  # weight on e_psi [1/rad^2]
    q_epsi_dot: float = 0.0  # weight on e_psi_dot [s^2/rad^2]
    r_delta: float = 1.0  # weight on delta [1/rad^2]
    feedforward: float = 1.0  # 1: add the curvature feed-forward


G = gain_index(LQRGains)


def error_model(nom: np.ndarray, v_mps: float) -> tuple[np.ndarray, np.ndarray]:
    """Continuous (A, B) of the error dynamics at speed v (Rajamani 2.45, axle stiffnesses)."""
    m, iz, lf, lr, cf, cr = (nom[Nom.MASS_KG], nom[Nom.IZ_KGM2], nom[Nom.LF_M], nom[Nom.LR_M],
                             nom[Nom.CF_N_PER_RAD], nom[Nom.CR_N_PER_RAD])
    v = v_mps
    a = np.array([
        [0.0, 1.0, 0.0, 0.0],
        [0.0, -(cf + cr) / (m * v), (cf + cr) / m, (lr * cr - lf * cf) / (m * v)],
        [0.0, 0.0, 0.0, 1.0],
        [0.0, (lr * cr - lf * cf) / (iz * v), (lf * cf - lr * cr) / iz, -(lf * lf * cf + lr * lr * cr) / (iz * v)],
    ])
    b = np.array([[0.0], [cf / m], [0.0], [lf * cf / iz]])
    return a, b


def discretise(a: np.ndarray, b: np.ndarray, ts_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation via the augmented matrix exponential."""
    from scipy.linalg import expm  # here, not at import: scipy.linalg costs 0.2-0.4 s of every start-up

    n = a.shape[0]
    mtx = np.zeros((n + 1, n + 1))
    mtx[:n, :n] = a * ts_s
    mtx[:n, n:] = b * ts_s
    e = expm(mtx)
    return e[:n, :n], e[:n, n:]


def lqr_gain(nom: np.ndarray, gains_arr: np.ndarray, v_mps: float, ts_s: float):
    """(K, Ad, Bd) of the discrete LQR at speed v and period Ts."""
    from scipy.linalg import solve_discrete_are

    a, b = error_model(nom, v_mps)
    ad, bd = discretise(a, b, ts_s)
    q = np.diag(gains_arr[G.Q_EY:G.Q_EPSI_DOT + 1]) * ts_s
    r = np.array([[gains_arr[G.R_DELTA]]]) * ts_s
    p = solve_discrete_are(ad, bd, q, r)
    k = np.linalg.solve(r + bd.T @ p @ bd, bd.T @ p @ ad)
    return k.ravel(), ad, bd


def lqr_init(gains_arr, nom, obs0):
    """Memory: the gain table K(v), N_V rows of 4, for v = 1, 2, ..., 60 m/s."""
    ts = float(obs0[Obs.DT_S]) if obs0[Obs.DT_S] > 0 else 1e-3
    table = np.zeros((N_V, 4))
    for i in range(N_V):
        table[i] = lqr_gain(nom, gains_arr, V_MIN_MPS + i * DV_MPS, ts)[0]
    return table.ravel()


@njit(cache=True, error_model="numpy")
def lqr_step(obs, nom, gains, mem, diag):
    """Speed-scheduled discrete LQR with curvature feed-forward.

        x = [e_y, e_y_dot, e_psi, e_psi_dot]     e_y_dot = v_x sin(e_psi) + v_y cos(e_psi) [m/s],
                                                 e_psi_dot = r - kappa s_dot [rad/s]
        delta = -K(v_x) x + kappa (L + k_v v_x^2) - K_3 (l_r kappa - l_f m v_x^2 kappa / (C_r L))   [rad]

    K(v_x) interpolated linearly in v_x in the gain table of ``mem`` (:func:`lqr_init`); the feed-forward
    with ``feedforward`` = 1. Arguments: the law interface of :mod:`controllers.base`, gains
    :class:`LQRGains`. Returns delta_cmd [rad]; diagnostic delta_ff [rad] in ``Diag.AUX``.
    """
    v = obs[Obs.VX_MPS]
    u = (min(max(v, V_MIN_MPS), V_MAX_MPS) - V_MIN_MPS) / DV_MPS
    i = min(int(u), N_V - 2)
    f = u - i
    epsi = obs[Obs.E_PSI_RAD]
    kap = obs[Obs.KAPPA_1PM]
    x0 = obs[Obs.E_Y_M]
    x1 = v * math.sin(epsi) + obs[Obs.VY_MPS] * math.cos(epsi)
    x2 = epsi
    x3 = obs[Obs.R_RADPS] - kap * obs[Obs.S_DOT_MPS]
    b0 = 4 * i
    b1 = b0 + 4
    k0 = mem[b0] + f * (mem[b1] - mem[b0])  # gain scheduling: linear in v between table rows
    k1 = mem[b0 + 1] + f * (mem[b1 + 1] - mem[b0 + 1])
    k2 = mem[b0 + 2] + f * (mem[b1 + 2] - mem[b0 + 2])
    k3 = mem[b0 + 3] + f * (mem[b1 + 3] - mem[b0 + 3])
    delta = -(k0 * x0 + k1 * x1 + k2 * x2 + k3 * x3)
    ff = 0.0
    if gains[G.FEEDFORWARD] > 0.5:
        m = nom[Nom.MASS_KG]
        lf = nom[Nom.LF_M]
        lr = nom[Nom.LR_M]
        cr = nom[Nom.CR_N_PER_RAD]
        wb = lf + lr
        kv = understeer_gradient(m, lf, lr, nom[Nom.CF_N_PER_RAD], cr)
        ff = kap * (wb + kv * v * v) - k2 * (lr * kap - lf * m * v * v * kap / (cr * wb))
    diag[Diag.AUX] = ff
    return delta + ff


SPEC = ControllerSpec("lqr", "discrete LQR on (e_y, e_y_dot, e_psi, e_psi_dot), speed-scheduled, curvature "
                      "feed-forward", lqr_step, LQRGains(), init_memory=lqr_init, in_paper=False)
