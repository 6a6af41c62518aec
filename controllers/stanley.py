"""Stanley controller (Hoffmann, Tomlin, Montemerlo, Thrun, ACC 2007; as in PythonRobotics
``stanley_controller.py`` and MATLAB's ``lateralControllerStanley``). Not in the paper: a baseline.

    e_fa  = e_y + l_f sin(e_psi)                     front-axle cross-track error, left positive [m]
    delta = -e_psi - atan(k e_fa / (k_soft + v_x)) + delta_ff                            [rad]
    delta_ff = atan(L kappa)   (kinematic curvature feed-forward; 0 with ``feedforward = 0``)

The speed-dependent gain is k / (k_soft + v_x): the cross-track term's authority falls with speed, the
softening constant keeps it finite at standstill. e_fa is the first-order (in curvature) front-axle
offset; the exact projection differs by O(l_f^2 kappa), below 1 mm at l_f = 1.2 m and kappa <= 0.05.
Diagnostics: ``Diag.SIGMA`` holds e_fa [m] (no sliding variable here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from .base import ControllerSpec, Diag, Nom, Obs, gain_index


@dataclass(frozen=True, slots=True)
class StanleyGains:
    """Defaults: k = 2.5 (MATLAB lateralControllerStanley PositionGainForward), k_soft = 1 m/s
    (Hoffmann et al. 2007 use a softening constant of this order)."""

    k: float = 2.5  # cross-track gain k of atan(k e_fa / (k_soft + v_x)) [1/s]
    k_soft_mps: float = 1.0  # softening constant k_soft [m/s]
    feedforward: float = 1.0  # 1: add atan(L kappa)


G = gain_index(StanleyGains)


@njit(cache=True, error_model="numpy")
def stanley_step(obs, nom, gains, mem, diag):
    """Stanley: the front-axle cross-track error and the heading error.

        e_fa  = e_y + l_f sin(e_psi)                                                   [m]
        delta = -e_psi - atan(k e_fa / (k_soft + v_x)) + atan(L kappa)                 [rad]

    (the feed-forward atan(L kappa) with ``feedforward`` = 1). Arguments: the law interface of
    :mod:`controllers.base`, gains :class:`StanleyGains`, no memory. Returns delta_cmd [rad]; diagnostic
    e_fa in ``Diag.SIGMA``.
    """
    epsi = obs[Obs.E_PSI_RAD]
    e_fa = obs[Obs.E_Y_M] + nom[Nom.LF_M] * math.sin(epsi)
    v = max(obs[Obs.VX_MPS], 0.0)
    delta = -epsi - math.atan(gains[G.K] * e_fa / (gains[G.K_SOFT_MPS] + v))
    if gains[G.FEEDFORWARD] > 0.5:
        delta += math.atan((nom[Nom.LF_M] + nom[Nom.LR_M]) * obs[Obs.KAPPA_1PM])
    diag[Diag.SIGMA] = e_fa
    return delta


SPEC = ControllerSpec("stanley", "Stanley (front-axle cross-track + heading error, softening constant)",
                      stanley_step, StanleyGains(), in_paper=False)
