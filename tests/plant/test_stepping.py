"""The realistic plant step: the steering lag's exact solution and RK4 with it, against solve_ivp."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vehiclemodel.dynamics import N_X, X, plant_array, rhs_vector, rk4_step
from vehiclemodel.params import ActuatorParams, VehicleParams
from vehiclemodel.path import PathCol, circle_path
from vehiclemodel.stepping import rk4_step_exact_actuator, steer_lag_exact

TAU, RATE = 0.005, 0.7


def _lag_ivp(d0, cmd, t_end):
    sol = solve_ivp(lambda t, y: [min(max((cmd - y[0]) / TAU, -RATE), RATE)], (0.0, t_end), [d0],
                    method="LSODA", rtol=1e-12, atol=1e-14, dense_output=True, max_step=1e-5)
    return sol.sol


@pytest.mark.parametrize("d0, cmd", [(0.0, 0.002), (0.01, 0.0), (0.0, 0.05), (0.1, -0.2), (-0.02, -0.0235)])
def test_steer_lag_matches_the_ode(d0, cmd):
    """Inside the band (pure lag), outside it (a ramp at the rate limit, then the lag), both signs."""
    sol = _lag_ivp(d0, cmd, 0.6)
    for t in np.linspace(0.0, 0.6, 61):
        assert steer_lag_exact(d0, cmd, t, TAU, RATE) == pytest.approx(float(sol(t)[0]), abs=1e-10)


def test_steer_lag_is_continuous_where_the_ramp_ends():
    d0, cmd = 0.0, 0.05
    t_s = (cmd - d0 - RATE * TAU) / RATE
    lo = steer_lag_exact(d0, cmd, t_s * (1 - 1e-12), TAU, RATE)
    hi = steer_lag_exact(d0, cmd, t_s * (1 + 1e-12), TAU, RATE)
    assert abs(hi - lo) < 1e-12
    assert lo == pytest.approx(cmd - RATE * TAU, abs=1e-12)


def _state(ey=0.2, delta=0.01):
    x0 = np.zeros(N_X)
    x0[X.S_M] = 5.0
    x0[X.VX_MPS] = 20.0
    x0[X.E_Y_M] = ey
    x0[X.DELTA_RAD] = delta
    return x0


def _setup():
    path = circle_path(60.0, 2000.0).with_column(PathCol.VREF_MPS, 20.0)
    p = plant_array(VehicleParams(), ActuatorParams(mode="rate", rate_max_radps=RATE, tau_s=TAU), tyre="dugoff")
    return path, p


def _step(fn, x0, cmd, h, n, p, path):
    x = x0.copy()
    k1 = np.zeros(N_X)
    for j in range(n):
        fn(x, j * h, h, cmd, 1e9, p, path.grid, path.ds_m, path.closed, k1)
    return x


def _reference(x0, cmd, t_end, p, path):
    sol = solve_ivp(lambda t, y: rhs_vector(y, t, cmd, 1e9, p, path), (0.0, t_end), x0, method="LSODA",
                    rtol=1e-12, atol=1e-13, max_step=1e-6)
    return sol.y[:, -1]


def test_a_step_across_the_rate_limits_kink_is_far_closer_to_the_ode_than_plain_rk4():
    """A 1 ms step in which the clip of (A1) switches (the ramp ends at 0.6 ms): the exact actuator takes
    the kink, plain RK4 does not."""
    path, p = _setup()
    x0 = _state()
    cmd = x0[X.DELTA_RAD] + RATE * TAU + RATE * 0.6e-3
    ref = _reference(x0, cmd, 1e-3, p, path)
    exact = _step(rk4_step_exact_actuator, x0, cmd, 1e-3, 1, p, path)
    plain = _step(rk4_step, x0, cmd, 1e-3, 1, p, path)
    err_exact = np.abs(exact - ref).max()
    err_plain = np.abs(plain - ref).max()
    assert abs(exact[X.DELTA_RAD] - ref[X.DELTA_RAD]) < 1e-12 < 1e-7 < abs(plain[X.DELTA_RAD] - ref[X.DELTA_RAD])
    assert err_plain > 3 * err_exact
    assert exact[X.DELTA_RAD] == pytest.approx(steer_lag_exact(x0[X.DELTA_RAD], cmd, 1e-3, TAU, RATE), abs=1e-15)


def test_the_step_converges_to_the_ode_over_a_manoeuvre():
    """0.3 s of a held command from a 0.2 m offset, the ramp ending mid-step: the error falls at least 3x
    per halving of h, and at 1 ms and 0.5 ms it is at least 20x below plain RK4's."""
    path, p = _setup()
    x0 = _state()
    cmd = 0.04
    ref = _reference(x0, cmd, 0.3, p, path)
    exact = [np.abs(_step(rk4_step_exact_actuator, x0, cmd, 0.3 / n, n, p, path) - ref).max() for n in (150, 300, 600)]
    plain = [np.abs(_step(rk4_step, x0, cmd, 0.3 / n, n, p, path) - ref).max() for n in (150, 300, 600)]
    assert exact[0] / exact[1] > 3 and exact[1] / exact[2] > 3
    assert exact[1] * 20 < plain[1] and exact[2] * 20 < plain[2]
    assert exact[2] < 2e-9 and math.isfinite(exact[2])


def test_k1_is_the_right_hand_side_at_the_start():
    path, p = _setup()
    x0 = _state()
    k1 = np.zeros(N_X)
    x = x0.copy()
    rk4_step_exact_actuator(x, 0.0, 1e-3, 0.03, 1e9, p, path.grid, path.ds_m, path.closed, k1)
    np.testing.assert_array_equal(k1, rhs_vector(x0, 0.0, 0.03, 1e9, p, path))
