"""Steady cornering of the plant: the state a run starts in when it starts "in steady state".

At the start's arc length s0 the path has curvature rho and the speed profile v_x; steady cornering there
is the plant state (v_y, r, delta, e_psi) at lateral offset e_y0 whose derivatives (P1), (P2), (P4), (P5)
of :mod:`vehiclemodel.dynamics` vanish with the steering command equal to delta (so the actuator holds it):

    v_y_dot = 0,   r_dot = 0,   e_y_dot = v_x sin e_psi + v_y cos e_psi = 0,   e_psi_dot = r - rho s_dot = 0

i.e. the yaw rate of the curve, the side slip and steering that hold it with the plant's own tyre (the
Dugoff force saturates, so the linear bicycle's answer is only the first guess), and a heading that keeps
the CG velocity along the path (e_psi = -atan(v_y / v_x): the lateral offset stays e_y0 until the law acts).
The disturbance is off (it starts at its t0 > 0) and v_x is held (its own equation is the speed profile's).
"""

from __future__ import annotations

import math

import numpy as np

from .dynamics import P, rhs_scalars
from .path import PathCol, interp_index

RES_TOL = 1e-10  # the derivatives' largest |value| at an accepted steady state [m/s^2, rad/s^2, m/s, rad/s]


def steady_cornering(p: np.ndarray, grid: np.ndarray, ds: float, closed: bool, s0: float, vx: float,
                     e_y0: float = 0.0) -> tuple[float, float, float, float]:
    """(v_y [m/s], r [rad/s], delta [rad], e_psi [rad]) of steady cornering at ``s0`` at speed ``vx`` (see the
    module docstring). ``p`` is the plant array (:func:`vehiclemodel.dynamics.plant_array`). Raises
    ValueError where the tyres cannot hold the curve at that speed."""
    from scipy.optimize import fsolve

    i, j, f = interp_index(ds, grid.shape[1], closed, s0)
    rho = float(grid[PathCol.KAPPA_1PM, i] + f * (grid[PathCol.KAPPA_1PM, j] - grid[PathCol.KAPPA_1PM, i]))
    lf, lr = p[P.LF_M], p[P.LR_M]
    r0 = rho * vx
    guess = np.array([r0 * (lr - p[P.MASS_KG] * lf * vx * vx / (p[P.CR_N_PER_RAD] * (lf + lr))), r0,
                      rho * (lf + lr), 0.0])

    def residual(u):
        vy, r, delta, epsi = u
        d = rhs_scalars(s0, e_y0, epsi, vy, r, vx, delta, -math.inf, delta, math.inf, p, grid, ds, closed)
        return [d[3], d[4], d[1], d[2]]  # v_y_dot, r_dot, e_y_dot, e_psi_dot

    if rho == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    msg = ""
    for start in (guess, np.array([0.0, r0, rho * (lf + lr), 0.0])):  # the linear bicycle's, then a plainer one
        sol, _info, _ok, msg = fsolve(residual, start, full_output=True, xtol=1e-13)
        # converged when the derivatives vanish (fsolve may report slow progress at machine precision)
        if np.max(np.abs(residual(sol))) <= RES_TOL:
            vy, r, delta, epsi = (float(x) for x in sol)
            return vy, r, delta, epsi
    raise ValueError(f"no steady cornering at s = {s0:.1f} m (curvature {rho:.4g} 1/m, {vx:.3g} m/s): {msg.strip()}")


__all__ = ["steady_cornering"]
