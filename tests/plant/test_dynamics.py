"""Plant: RK4 against solve_ivp, physics identities, tyre laws."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vehiclemodel.dynamics import N_X, X, plant_array, rhs_vector, rk4_step
from vehiclemodel.params import ActuatorParams, VehicleParams
from vehiclemodel.path import PathCol, circle_path, straight_path
from vehiclemodel.tires import DUGOFF, tyre_force_n


def _plant(tyre="dugoff", mode="rate"):
    return plant_array(VehicleParams(), ActuatorParams(mode=mode), tyre=tyre)


def _rk4(x0, t_end, h, delta_cmd, p, path):
    x = np.array(x0, float)
    w = [np.zeros(N_X) for _ in range(5)]
    t = 0.0
    for _ in range(int(round(t_end / h))):
        rk4_step(x, t, h, delta_cmd, 1e9, p, path.grid, path.ds_m, path.closed, w[0])
        t += h
    return x


def test_rk4_matches_solve_ivp_tight_tolerance():
    path = circle_path(150.0, 2000.0).with_column(PathCol.VREF_MPS, 25.0)
    p = _plant("dugoff", "rate")
    x0 = np.zeros(N_X)
    x0[X.S_M] = 5.0
    x0[X.VX_MPS] = 25.0
    x0[X.E_Y_M] = 0.3
    x0[X.DELTA_RAD] = 0.01
    t_end = 2.0
    sol = solve_ivp(lambda t, y: rhs_vector(y, t, 0.03, 1e9, p, path), (0.0, t_end), x0,
                    method="DOP853", rtol=1e-11, atol=1e-12)
    ref = sol.y[:, -1]
    got = _rk4(x0, t_end, 1e-4, 0.03, p, path)
    # RK4 at 0.1 ms is accurate to far below the millimetre errors the study resolves
    np.testing.assert_allclose(got, ref, rtol=1e-8, atol=1e-8)
    assert abs(got[X.E_Y_M] - x0[X.E_Y_M]) > 1e-3  # the test really moved the state


def test_straight_road_zero_steer_no_drift():
    path = straight_path(1000.0).with_column(PathCol.VREF_MPS, 30.0)
    for tyre in ("linear", "linear-mu", "dugoff"):
        p = _plant(tyre)
        x0 = np.zeros(N_X)
        x0[X.VX_MPS] = 30.0
        x = _rk4(x0, 10.0, 1e-3, 0.0, p, path)
        assert abs(x[X.E_Y_M]) < 1e-12 and abs(x[X.E_PSI_RAD]) < 1e-12
        assert abs(x[X.VY_MPS]) < 1e-12 and abs(x[X.R_RADPS]) < 1e-12
        assert x[X.S_M] == pytest.approx(300.0, rel=1e-9)


def test_mirrored_steer_gives_mirrored_motion():
    path = straight_path(1000.0).with_column(PathCol.VREF_MPS, 20.0)
    p = _plant("dugoff")
    x0 = np.zeros(N_X)
    x0[X.VX_MPS] = 20.0
    a = _rk4(x0, 1.0, 1e-3, 0.05, p, path)
    b = _rk4(x0, 1.0, 1e-3, -0.05, p, path)
    for i in (X.E_Y_M, X.E_PSI_RAD, X.VY_MPS, X.R_RADPS, X.DELTA_RAD):
        assert a[i] == pytest.approx(-b[i], abs=1e-12)
    assert a[X.E_Y_M] > 0.0  # delta > 0 steers left, e_y > 0 is left


def test_linear_steady_state_cornering_dr_dt_zero():
    """At the linear steady-state cornering point of a circle, dr/dt ~ 0 and dv_y/dt ~ 0."""
    veh = VehicleParams()
    R, v = 200.0, 20.0
    m, lf, lr, cf, cr = veh.mass_kg, veh.lf_m, veh.lr_m, veh.cf_n_per_rad, veh.cr_n_per_rad
    L = lf + lr
    r = v / R
    # steady state: Fyf + Fyr = m v r, lf Fyf = lr Fyr
    fyf = m * v * r * lr / L
    fyr = m * v * r * lf / L
    alpha_r = fyr / cr
    vy = lr * r - alpha_r * v  # alpha_r = -(vy - lr r)/v (small angles)
    delta = fyf / cf + (vy + lf * r) / v
    path = circle_path(R, 500.0).with_column(PathCol.VREF_MPS, v)
    p = plant_array(veh, ActuatorParams(mode="direct"), tyre="linear")
    x = np.zeros(N_X)
    x[X.VX_MPS], x[X.VY_MPS], x[X.R_RADPS], x[X.DELTA_RAD] = v, math.atan(vy / v) * v, r, delta
    dx = rhs_vector(x, 0.0, delta, 1e9, p, path)
    assert abs(dx[X.R_RADPS]) < 2e-3 * r
    assert abs(dx[X.VY_MPS]) < 1e-2


@pytest.mark.parametrize("mu", [0.1, 0.5, 1.0])
def test_dugoff_odd_bounded_monotone(mu):
    fz, c = 7745.0, 170500.0
    a = np.linspace(0.0, 0.6, 400)
    f = np.array([tyre_force_n(DUGOFF, x, c, fz, mu) for x in a])
    fneg = np.array([tyre_force_n(DUGOFF, -x, c, fz, mu) for x in a])
    np.testing.assert_allclose(fneg, -f, atol=1e-9)
    assert np.all(np.abs(f) <= mu * fz + 1e-9)
    assert np.all(np.diff(f) >= -1e-9)
    # initial slope is the cornering stiffness
    assert tyre_force_n(DUGOFF, 1e-6, c, fz, mu) / 1e-6 == pytest.approx(c, rel=1e-6)


def test_invalid_vehicle_params_rejected():
    with pytest.raises(ValueError):
        VehicleParams(mass_kg=-1.0)
    with pytest.raises(ValueError):
        VehicleParams(yaw_inertia_kgm2=0.0)
