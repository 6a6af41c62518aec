"""Pure pursuit (Coulter, CMU-RI-TR-92-01, 1992; as in Autoware's ``pure_pursuit``). Not in the paper.

The target is the path point at arc distance l_d = l_0 + t_la v_x ahead of the CG's projection (the kernel
fills ``Obs.PREVIEW_X_M/Y_M`` with it in the vehicle frame). Pure pursuit steers the rear axle on the arc
through that point:

    (x_r, y_r) = (x_p + l_r, y_p)                 target relative to the rear axle [m]
    kappa_cmd  = 2 y_r / (x_r^2 + y_r^2)                                          [1/m]
    delta      = atan(L kappa_cmd)                                                [rad]

A purely geometric law: on a curve it cuts inside by roughly l_d^2 / (2 R) minus the tyres' side-slip,
which is why the look-ahead is speed-scheduled. Diagnostics: ``Diag.AUX`` holds l_d [m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from .base import ControllerSpec, Diag, Nom, Obs


@dataclass(frozen=True, slots=True)
class PurePursuitGains:
    """Look-ahead l_d = l_0 + t_la v_x. Autoware schedules l_d with speed (lookahead ratio times v, with a
    minimum); t_la = 0.8 s, l_0 = 4 m keep l_d within 15-40 m over 50-155 km/h."""

    lookahead_base_m: float = 4.0  # look-ahead distance at standstill l_0 [m]
    lookahead_time_s: float = 0.8  # look-ahead time t_la of l_d = l_0 + t_la v_x [s]


@njit(cache=True, error_model="numpy")
def pure_pursuit_step(obs, nom, gains, mem, diag):
    """Pure pursuit: steer the rear axle on the arc through the preview point.

        (x_r, y_r) = (x_p + l_r, y_p),   kappa_cmd = 2 y_r / (x_r^2 + y_r^2)               [1/m]
        delta = atan(L kappa_cmd)                                                          [rad]

    (x_p, y_p): ``Obs.PREVIEW_X_M/Y_M``, the path point l_d = l_0 + t_la v_x ahead in the vehicle frame.
    Arguments: the law interface of :mod:`controllers.base`, no gain read here, no memory. Returns
    delta_cmd [rad]; diagnostic l_d [m] in ``Diag.AUX``.
    """
    xr = obs[Obs.PREVIEW_X_M] + nom[Nom.LR_M]
    yr = obs[Obs.PREVIEW_Y_M]
    d2 = xr * xr + yr * yr
    kap = 2.0 * yr / d2 if d2 > 1e-9 else 0.0
    delta = math.atan((nom[Nom.LF_M] + nom[Nom.LR_M]) * kap)
    diag[Diag.AUX] = obs[Obs.PREVIEW_DIST_M]
    return delta


SPEC = ControllerSpec("pure-pursuit", "pure pursuit on the reference path, speed-scheduled look-ahead",
                      pure_pursuit_step, PurePursuitGains(), in_paper=False,
                      preview=lambda g: (g.lookahead_base_m, g.lookahead_time_s))
