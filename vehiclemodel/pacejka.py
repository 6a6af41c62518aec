"""The Magic Formula (Pacejka) lateral tyre force, pure lateral slip, with friction scaling
(docs/model.md 1.3).

    D = mu F_z,   B = C_alpha / (C D),   x = B alpha
    F_y = D sin(C atan(x - E (x - atan(x))))                                          (MF)

C and E are the shape and curvature factors of the lateral pure-slip Magic Formula (Pacejka, *Tire and
Vehicle Dynamics*, 3rd ed., eq. 4.49 with the camber, shift and scaling terms at their neutral values),
taken from the tyre of *CommonRoad: Vehicle Models* (Althoff and Wuersching, TU Munich, version 2020a,
Table 7; the MSC ADAMS handbook's tyre, shipped as ``parameters_tire.yaml`` in the
``commonroad-vehicle-models`` package): p_Cy1 = 1.3507, p_Ey1 = -0.0074722.

The initial slope dF_y/d alpha at alpha = 0 is B C D = C_alpha, the axle cornering stiffness of the
vehicle parameters (as for every tyre law of :mod:`vehiclemodel.tires`). **Friction scaling**: the peak
D is mu F_z, the road's friction times the axle load; this is the Magic Formula's friction scaling
factor lambda_mu,y = mu / p_Dy1 applied to the source's peak coefficient p_Dy1 = 1.0489 (its test
surface), which, as in Magic Formula 5.2, scales the peak and leaves the cornering stiffness alone, so
on a slippery road the force peaks at a smaller slip angle. The peak is reached at
C atan(x - E (x - atan x)) = pi/2 (alpha of about 0.13 rad on the Table-1 front axle at mu = 1); beyond
it the force falls towards D sin(C pi / 2) = 0.85 D, the post-peak drop Dugoff's law lacks.
"""

from __future__ import annotations

import math

from numba import njit

PACEJKA_C = 1.3507
"""Shape factor C = p_Cy1 [-] (Althoff and Wuersching 2020, Table 7)."""
PACEJKA_E = -0.0074722
"""Curvature factor E = p_Ey1 [-] (ibid.)."""
PACEJKA_MU_REF = 1.0489
"""The source tyre's peak friction coefficient p_Dy1 [-] on its test surface (ibid.): a run at
mu = 1.0489 has the source tyre's peak (the CommonRoad comparison, docs/model.md 1.5)."""
PACEJKA_KY_PER_FZ = 21.92
"""The source tyre's cornering stiffness per load -p_Ky1 [1/rad] (ibid.): not used by the plant, whose
stiffness is the vehicle's axle C_alpha (Table 1: 22.0 and 22.2 1/rad per load on the front and rear
axle, within 1.5 % of it)."""


@njit(cache=True, inline="always", error_model="numpy")
def pacejka_force_n(alpha_rad, c_n_per_rad, fz_n, mu):
    """Lateral force [N] of the Magic Formula (MF) of the module docstring at slip angle ``alpha_rad``
    [rad], axle cornering stiffness ``c_n_per_rad`` [N/rad], axle load ``fz_n`` [N] and friction ``mu``
    [-]. Odd in alpha; initial slope C_alpha; peak mu F_z."""
    d = mu * fz_n
    if d <= 0.0:
        return 0.0
    x = c_n_per_rad / (PACEJKA_C * d) * alpha_rad
    return d * math.sin(PACEJKA_C * math.atan(x - PACEJKA_E * (x - math.atan(x))))


def pacejka_peak_slip_rad(c_n_per_rad: float, fz_n: float, mu: float) -> float:
    """The slip angle [rad] of the force peak, where C atan(x - E (x - atan x)) = pi / 2 (bisection)."""
    target = math.tan(0.5 * math.pi / PACEJKA_C)
    lo, hi = 0.0, 1e3
    for _ in range(200):
        x = 0.5 * (lo + hi)
        if x - PACEJKA_E * (x - math.atan(x)) < target:
            lo = x
        else:
            hi = x
    return 0.5 * (lo + hi) * PACEJKA_C * mu * fz_n / c_n_per_rad


__all__ = ["pacejka_force_n", "pacejka_peak_slip_rad", "PACEJKA_C", "PACEJKA_E", "PACEJKA_MU_REF",
           "PACEJKA_KY_PER_FZ"]
