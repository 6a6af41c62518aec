"""The feasible speed profile's steering limits (issue 17, vehiclemodel.profile): the path's steady-state
steering angle (L + K_us v^2) kappa and rate v (L + K_us v^2) |d kappa/ds| stay within the margin of the
actuator's limits; nothing changes where those limits do not bind; the report names the binding limit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sumo_bridge.sim.scenario import CONFIGS, Scenario
from sumo_bridge.sim.setup import finish_path, profile_report, steer_limits
from vehiclemodel.params import VehicleParams
from vehiclemodel.path import PathCol, ReferencePath
from vehiclemodel.profile import (
    SteerLimits, binding_limits, speed_caps, speed_profile, steer_angle_demand_rad, steer_rate_demand_radps,
    steer_speed_caps, steering_infeasible, understeer_gradient,
)

V = VehicleParams()
REAL = SteerLimits.of(V, CONFIGS["realistic"].actuator, 0.8)


def _s_curve(seed: int, n: int = 2000, ds: float = 0.25):
    """Random smooth curvature: a few bumps of either sign, radius down to ~12 m, reversing over metres."""
    rng = np.random.default_rng(seed)
    s = np.arange(n) * ds
    k = np.zeros(n)
    for _ in range(rng.integers(2, 6)):
        c, w, a = rng.uniform(50, 450), rng.uniform(3, 25), rng.uniform(-0.08, 0.08)
        k += a * np.exp(-0.5 * ((s - c) / w) ** 2)
    return ds, k, np.gradient(k, ds)


def _reversal(n: int = 2000, ds: float = 0.25):
    """An OSM-like S-bend: curvature +-0.05 1/m reversing over a few metres."""
    s = np.arange(n) * ds
    k = 0.05 * (np.exp(-0.5 * ((s - 200) / 1.5) ** 2) - np.exp(-0.5 * ((s - 206) / 1.5) ** 2))
    return ds, k, np.gradient(k, ds)


def test_understeer_gradient_of_the_paper_vehicle():
    K = understeer_gradient(V)
    assert K == pytest.approx(V.mass_kg / 2.7 * (1.5 / 170_500 - 1.2 / 137_840))
    assert 0 < K < 1e-4  # nearly neutral: delta_ss is about L kappa


def test_caps_solve_their_limit_equations():
    k = np.array([0.0, 0.01, 0.1, 0.2])
    dk = np.array([0.0, 1e-3, 0.02, 0.05])
    va, vr = steer_speed_caps(k, dk, REAL)
    assert math.isinf(va[0]) and math.isinf(vr[0])
    a_lim, r_lim = 0.8 * 0.5, 0.8 * 0.7
    for i in range(1, 4):
        if np.isfinite(va[i]):
            assert steer_angle_demand_rad(k[i], va[i], REAL) == pytest.approx(a_lim, rel=1e-9)
        assert steer_rate_demand_radps(dk[i], vr[i], REAL) == pytest.approx(r_lim, rel=1e-9)
    # 2.7 m x 0.2 1/m = 0.54 rad > 0.4: no speed steers it
    assert list(steering_infeasible(k, REAL)) == [False, False, False, True] and math.isinf(va[3])


def test_direct_actuator_has_no_rate_cap():
    lim = SteerLimits.of(V, CONFIGS["paper"].actuator, 0.8)
    assert math.isinf(lim.rate_max_radps)
    _va, vr = steer_speed_caps(np.full(3, 0.05), np.full(3, 0.05), lim)
    assert np.all(np.isinf(vr))


@pytest.mark.parametrize("seed", range(12))
def test_profile_keeps_steering_within_the_margin(seed):
    ds, k, dk = _s_curve(seed)
    v = speed_profile(ds, np.full(k.size, 25.0), k, np.ones(k.size), "feasible", 3.0, 3.0,
                      dkappa_ds_1pm2=dk, steer=REAL)
    ok = ~steering_infeasible(k, REAL)
    assert np.all(steer_rate_demand_radps(dk, v, REAL) <= 0.8 * 0.7 + 1e-9)
    assert np.all(np.abs(steer_angle_demand_rad(k, v, REAL))[ok] <= 0.8 * 0.5 + 1e-9)
    assert np.all(np.abs(np.diff(v ** 2)) <= 2 * 3.0 * ds + 1e-6)  # still within accel/decel
    v0 = speed_profile(ds, np.full(k.size, 25.0), k, np.ones(k.size), "feasible", 3.0, 3.0)
    assert np.all(v <= v0 + 1e-12)  # the caps only ever lower it


def test_where_steering_does_not_bind_the_profile_is_unchanged():
    """A gentle curve: the steering caps are far above the friction cap, so the profile is the one
    without them, bit for bit (the paper track's default run stays the same)."""
    n, ds = 2000, 0.25
    s = np.arange(n) * ds
    k = 0.02 * np.exp(-0.5 * ((s - 250) / 40) ** 2)
    dk = np.gradient(k, ds)
    a = speed_profile(ds, np.full(n, 30.0), k, np.ones(n), "feasible", dkappa_ds_1pm2=dk, steer=REAL)
    b = speed_profile(ds, np.full(n, 30.0), k, np.ones(n), "feasible")
    assert np.array_equal(a, b)


def test_binding_limits_name_the_active_constraint():
    ds, k, dk = _reversal()
    caps = speed_caps(np.full(k.size, 25.0), k, np.ones(k.size), 0.8, dk, REAL)
    v = speed_profile(ds, np.full(k.size, 25.0), k, np.ones(k.size), "feasible", 3.0, 3.0, dkappa_ds_1pm2=dk,
                      steer=REAL)
    b = binding_limits(v, caps)
    assert set(b) <= {*caps, "braking", "accelerating"}
    for name in caps:
        m = b == name
        assert np.allclose(v[m], caps[name][m])
    rate = b == "steering rate"
    assert rate.any()  # this curve reverses fast enough for the rate limit to bind
    assert np.allclose(steer_rate_demand_radps(dk[rate], v[rate], REAL), 0.56)


def test_report_says_which_limit_binds_where():
    ds, k, dk = _reversal()
    g = np.zeros((len(PathCol), k.size))
    g[PathCol.X_M] = np.arange(k.size) * ds
    g[PathCol.KAPPA_1PM], g[PathCol.DKAPPA_DS_1PM2] = k, dk
    g[PathCol.VREF_MPS], g[PathCol.MU], g[PathCol.HALF_WIDTH_M] = 25.0, 1.0, 1.75
    path = ReferencePath(ds, g, False, {})
    sc = Scenario()
    lines = profile_report(path, sc)
    text = "\n".join(lines)
    assert "steering 0.5 rad, 0.7 rad/s, margin 0.8" in lines[0]
    assert "steering rate" in lines[1] and "s = " in lines[1]
    assert "max rate 0.560 rad/s" in text
    v = finish_path(path, sc).col(PathCol.VREF_MPS)
    assert steer_rate_demand_radps(dk, v, steer_limits(sc, V)).max() <= 0.56 + 1e-9
    paper = "\n".join(profile_report(path, Scenario(config="paper")))
    assert "no rate limit" in paper and "binds: " in paper and "steering rate" not in paper.split("asks")[0]
