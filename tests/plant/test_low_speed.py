"""The plant at low speed (issue 25: stops and starts at signals and junctions): kinematic below 1 m/s, blended
up to 3 m/s, unchanged above; a stop (cap 0) comes to rest in finite time and holds there."""

import math

import numpy as np
import pytest

from vehiclemodel.dynamics import (
    N_X, V_KIN_HI_MPS, V_KIN_LO_MPS, X, lateral_forces, low_speed_weight, plant_array, rhs_vector, rk4_step,
)
from vehiclemodel.params import ActuatorParams, VehicleParams
from vehiclemodel.path import PathCol, circle_path, straight_path

VP = VehicleParams()
L_M = VP.lf_m + VP.lr_m


def _plant(mode="direct"):
    return plant_array(VP, ActuatorParams(mode=mode), tyre="dugoff", kv_cap_1ps=100.0)


def _steps(x, n, h, delta_cmd, v_cap, p, path):
    w = np.zeros(N_X)
    for k in range(n):
        rk4_step(x, k * h, h, delta_cmd, v_cap, p, path.grid, path.ds_m, path.closed, w)
    return x


def test_the_weight_is_0_below_1_mps_1_above_3_mps_and_smooth_between():
    assert low_speed_weight(0.0) == 0.0 and low_speed_weight(V_KIN_LO_MPS) == 0.0
    assert low_speed_weight(V_KIN_HI_MPS) == 1.0 and low_speed_weight(30.0) == 1.0
    v = np.linspace(0.5, 3.5, 3001)
    w = np.array([low_speed_weight(x) for x in v])
    assert np.all(np.diff(w) >= 0.0) and low_speed_weight(2.0) == pytest.approx(0.5)
    dw = np.diff(w) / np.diff(v)
    assert np.max(np.abs(np.diff(dw))) < 1e-2  # C1: no jump in the slope (it is 1.5/(m/s) at most)


def test_a_standing_car_does_not_move_whatever_its_steering():
    """v_x = 0 with the wheels at 0.3 rad in a 60 m curve, 30 s: the pose does not change (the v_floor
    model alone slid and yawed: v_y + l_f r -> tan(delta) x 1 m/s)."""
    path = circle_path(60.0, 500.0).with_column(PathCol.VREF_MPS, 10.0)
    p = _plant()
    x = np.zeros(N_X)
    x[X.S_M], x[X.E_Y_M], x[X.E_PSI_RAD], x[X.DELTA_RAD] = 50.0, 0.05, 0.02, 0.3
    x0 = x.copy()
    _steps(x, 30000, 1e-3, 0.3, 0.0, p, path)  # cap 0: held at rest
    assert np.array_equal(x[[X.S_M, X.E_Y_M, X.E_PSI_RAD, X.VX_MPS]], x0[[X.S_M, X.E_Y_M, X.E_PSI_RAD, X.VX_MPS]])
    assert x[X.VY_MPS] == 0.0 and x[X.R_RADPS] == 0.0


def test_below_1_mps_the_car_rolls_on_the_kinematic_circle():
    """At 0.5 m/s with delta held, the yaw rate is v tan(delta) / L and the side slip v_y / v_x = l_r / L
    tan(delta) (no tyre slip): on a straight reference, e_psi grows at that rate."""
    path = straight_path(500.0).with_column(PathCol.VREF_MPS, 0.5)
    p = _plant()
    x = np.zeros(N_X)
    x[X.S_M], x[X.VX_MPS], x[X.DELTA_RAD] = 10.0, 0.5, 0.2
    _steps(x, 2000, 1e-3, 0.2, 1e9, p, path)
    r_kin = 0.5 * math.tan(0.2) / L_M
    assert x[X.R_RADPS] == pytest.approx(r_kin, rel=1e-12)
    assert x[X.VY_MPS] == pytest.approx(VP.lr_m * r_kin, rel=1e-12)
    assert x[X.E_PSI_RAD] == pytest.approx(2.0 * r_kin, rel=1e-3)


def test_above_3_mps_the_dynamics_are_unchanged():
    """The blend is not evaluated from V_KIN_HI_MPS on: the right-hand side is the dynamic model's, and it
    is continuous across the band's edges."""
    path = circle_path(100.0, 1000.0).with_column(PathCol.VREF_MPS, 20.0)
    p = _plant("rate")
    x = np.zeros(N_X)
    x[X.S_M], x[X.VY_MPS], x[X.R_RADPS], x[X.DELTA_RAD] = 10.0, 0.01, 0.05, 0.03
    for v in (V_KIN_HI_MPS, V_KIN_LO_MPS):
        lo, hi = x.copy(), x.copy()
        lo[X.VX_MPS], hi[X.VX_MPS] = v - 1e-9, v + 1e-9
        np.testing.assert_allclose(rhs_vector(lo, 0.0, 0.03, 1e9, p, path),
                                   rhs_vector(hi, 0.0, 0.03, 1e9, p, path), rtol=1e-6, atol=1e-6)
    # from 3 m/s on, (P1) and (P2) from the tyre forces (lateral_forces uses atan2: the last bits differ)
    for v in (V_KIN_HI_MPS, 3.5, 20.0):
        x[X.VX_MPS] = v
        d = rhs_vector(x, 0.0, 0.03, 1e9, p, path)
        fyf, fyr = lateral_forces(x, p, 1.0)
        cd = math.cos(x[X.DELTA_RAD])
        assert d[X.VY_MPS] == pytest.approx((fyf * cd + fyr) / VP.mass_kg - v * x[X.R_RADPS], rel=1e-12)
        assert d[X.R_RADPS] == pytest.approx((VP.lf_m * fyf * cd - VP.lr_m * fyr) / VP.yaw_inertia_kgm2, rel=1e-12)


def test_a_stop_reaches_rest_in_finite_time_and_holds_it_exactly():
    """Cap 0 from 2 m/s (braking at the emergency 9 m/s^2): v_x is exactly 0 within 0.25 s and stays there (no exponential tail into subnormal
    numbers, which slowed the kernel by 40 % during a long stop), never negative."""
    path = straight_path(500.0).with_column(PathCol.VREF_MPS, 10.0)
    p = _plant()
    x = np.zeros(N_X)
    x[X.S_M], x[X.VX_MPS] = 10.0, 2.0
    vs = []
    w = np.zeros(N_X)
    for k in range(5000):
        rk4_step(x, k * 1e-4, 1e-4, 0.0, 0.0, p, path.grid, path.ds_m, path.closed, w)
        vs.append(x[X.VX_MPS])
    vs = np.array(vs)
    assert vs.min() == 0.0 and np.all(vs >= 0.0)
    assert np.argmax(vs == 0.0) * 1e-4 < 0.25
    assert np.all(vs[np.argmax(vs == 0.0):] == 0.0)
