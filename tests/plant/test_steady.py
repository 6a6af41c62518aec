"""Steady cornering (vehiclemodel.steady): the plant at rest relative to a constant-radius curve."""

import math

import numpy as np
import pytest

from vehiclemodel.dynamics import N_X, X, plant_array, rhs_vector, rk4_step
from vehiclemodel.params import ActuatorParams, VehicleParams
from vehiclemodel.path import PathCol, circle_path
from vehiclemodel.steady import steady_cornering


@pytest.mark.parametrize("tyre,radius,v", [("dugoff", 32.0, 12.0), ("dugoff", 150.0, 25.0), ("linear-mu", 60.0, 15.0),
                                           ("dugoff", 100.0, 20.0), ("dugoff", 1 / 1.449e-5, 8.33)])
def test_steady_cornering_is_an_equilibrium_of_the_plant(tyre, radius, v):
    path = circle_path(radius, 2000.0).with_column(PathCol.VREF_MPS, v)
    p = plant_array(VehicleParams(), ActuatorParams(mode="rate"), tyre=tyre)
    vy, r, delta, epsi = steady_cornering(p, path.grid, path.ds_m, path.closed, 100.0, v)
    assert r == pytest.approx((v * math.cos(epsi) - vy * math.sin(epsi)) / radius, rel=1e-9)  # the curve's yaw rate
    x = np.zeros(N_X)
    x[X.S_M], x[X.VX_MPS], x[X.VY_MPS], x[X.R_RADPS], x[X.DELTA_RAD], x[X.E_PSI_RAD] = 100.0, v, vy, r, delta, epsi
    dx = rhs_vector(x, 0.0, delta, 1e9, p, path)
    assert np.all(np.abs(dx[[X.E_Y_M, X.E_PSI_RAD, X.VY_MPS, X.R_RADPS, X.DELTA_RAD]]) < 1e-9)
    # held open loop for 2 s (the command kept at delta), the plant stays on the curve
    w = np.zeros(N_X)
    for k in range(2000):
        rk4_step(x, k * 1e-3, 1e-3, delta, 1e9, p, path.grid, path.ds_m, path.closed, w)
    assert abs(x[X.E_Y_M]) < 1e-6 and abs(x[X.R_RADPS] - r) < 1e-8
    assert 0.0 < delta < 0.5 and abs(epsi) < 0.1  # (a nearly straight road, 69 km radius, included)


def test_no_steady_cornering_beyond_the_tyres():
    path = circle_path(20.0, 500.0).with_column(PathCol.VREF_MPS, 30.0)  # 45 m/s^2
    p = plant_array(VehicleParams(), ActuatorParams(mode="rate"), tyre="dugoff")
    with pytest.raises(ValueError, match="no steady cornering"):
        steady_cornering(p, path.grid, path.ds_m, path.closed, 50.0, 30.0)
