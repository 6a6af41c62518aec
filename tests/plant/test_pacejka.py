"""The Magic Formula tyre (vehiclemodel/pacejka.py): its shape, friction scaling, and the friction-limit
step it saturates in."""

import math

import numpy as np
import pytest

from vehiclemodel.dynamics import N_X, X, plant_array, rk4_step
from vehiclemodel.pacejka import PACEJKA_C, PACEJKA_MU_REF, pacejka_force_n, pacejka_peak_slip_rad
from vehiclemodel.params import G_MPS2, TYRE_MODELS, ActuatorParams, VehicleParams
from vehiclemodel.path import PathCol, circle_path
from vehiclemodel.tires import PACEJKA, tyre_force_n

V = VehicleParams()
FZF, FZR = V.axle_loads_n()


@pytest.mark.parametrize("mu", [0.1, 0.4, 1.0])
def test_slope_peak_and_tail(mu):
    """Initial slope C_alpha (whatever mu), odd, peak mu F_z at the peak slip, falling to sin(C pi/2) of
    the peak at large slip (the drop Dugoff's law does not have)."""
    c = V.cf_n_per_rad
    h = 1e-7
    slope = (pacejka_force_n(h, c, FZF, mu) - pacejka_force_n(-h, c, FZF, mu)) / (2 * h)
    assert slope == pytest.approx(c, rel=1e-6)
    a = np.linspace(-1.2, 1.2, 2401)
    f = np.array([pacejka_force_n(x, c, FZF, mu) for x in a])
    np.testing.assert_allclose(f, -f[::-1], rtol=0, atol=1e-9)
    a_pk = pacejka_peak_slip_rad(c, FZF, mu)
    assert pacejka_force_n(a_pk, c, FZF, mu) == pytest.approx(mu * FZF, rel=1e-9)
    assert f.max() <= mu * FZF * (1 + 1e-12)
    assert a[np.argmax(f)] == pytest.approx(a_pk, abs=1e-3)
    tail = mu * FZF * math.sin(PACEJKA_C * math.pi / 2)
    assert pacejka_force_n(1e4, c, FZF, mu) == pytest.approx(tail, rel=1e-3)
    assert tyre_force_n(PACEJKA, 0.05, c, FZF, mu) == pacejka_force_n(0.05, c, FZF, mu)


def test_peak_slip_scales_with_friction():
    """Friction scaling keeps the stiffness: the peak moves to mu times the slip
    (B = C_alpha / (C mu F_z))."""
    a1 = pacejka_peak_slip_rad(V.cf_n_per_rad, FZF, 1.0)
    assert 0.1 < a1 < 0.2
    assert pacejka_peak_slip_rad(V.cf_n_per_rad, FZF, 0.3) == pytest.approx(0.3 * a1, rel=1e-9)


def _step_response(tyre: str, v_mps=30.0, ask_mps2=10.9, mu=PACEJKA_MU_REF, t_end_s=10.0):
    """The plant (the kernel's RK4 step, rate-limited actuator) at v_mps on a circle of the curvature the
    step asks for, steering stepped at 0.5 s to the angle whose linear steady state is ``ask_mps2``.
    Returns (t, beta, a_y) at 10 ms."""
    wb = V.lf_m + V.lr_m
    kv = V.lr_m * V.mass_kg / (V.cf_n_per_rad * wb) - V.lf_m * V.mass_kg / (V.cr_n_per_rad * wb)
    delta = ask_mps2 / v_mps**2 * (wb + kv * v_mps**2)
    path = circle_path(v_mps**2 / ask_mps2, 1000.0).with_column(PathCol.VREF_MPS, v_mps)
    path = path.with_column(PathCol.MU, mu)
    p = plant_array(V, ActuatorParams(mode="rate"), tyre=tyre)
    x = np.zeros(N_X)
    x[X.S_M], x[X.VX_MPS] = 5.0, v_mps
    k1 = np.zeros(N_X)
    h = 1e-3
    out = []
    for i in range(int(round(t_end_s / h))):
        t = i * h
        rk4_step(x, t, h, delta if t >= 0.5 else 0.0, math.inf, p, path.grid, path.ds_m, path.closed, k1)
        if i % 10 == 0:
            out.append((t, math.atan2(x[X.VY_MPS], x[X.VX_MPS]), k1[X.VY_MPS] + x[X.VX_MPS] * x[X.R_RADPS]))
    return np.array(out).T


def test_friction_limit_step_saturates():
    """30 m/s, a steering step asking 10.9 m/s^2 where mu g = 10.29 m/s^2 (the source tyre's friction):
    the Magic Formula plant saturates at the friction limit and holds it (a_y within 1 % of mu g from 4 s
    on), its side-slip swinging slowly between 0.10 and 0.14 rad, far inside the 0.5 rad spin bound. The
    Dugoff plant under the same step holds less than 97.5 % of mu g and slides to more than twice that
    side-slip (docs/model.md 1.3): its force approaches mu F_z only at slip angles near 1 rad."""
    t, beta, ay = _step_response("pacejka", t_end_s=20.0)
    late = t > 4.0
    mu_g = PACEJKA_MU_REF * G_MPS2
    assert np.all(np.abs(ay) <= mu_g * 1.001)
    assert np.abs(ay[late]).min() > 0.99 * mu_g  # saturated at the limit, and it keeps going
    assert np.abs(beta).max() < 0.14
    _t, beta_d, ay_d = _step_response("dugoff", t_end_s=20.0)
    assert np.abs(ay_d[late]).max() < 0.975 * mu_g
    assert np.abs(beta_d).max() > 2.0 * np.abs(beta).max()


def test_pacejka_is_a_plant_tyre():
    assert "pacejka" in TYRE_MODELS
    p = plant_array(V, ActuatorParams(), tyre="pacejka")
    assert p[8] == PACEJKA  # P.TYRE
