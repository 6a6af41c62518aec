"""Property-based tests (hypothesis) of the pure parts (issue 8): path projection, tyre forces, the
integrator, the control laws and the kernel's steering saturation. No SUMO."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from controllers import registry
from controllers.base import N_OBS, LateralController, Obs
from controllers.base import nominal_array
from sumo_bridge.runner import prepare
from sumo_bridge.sim.loop import NullBackend, run_episode
from sumo_bridge.sim.scenario import Scenario
from vehiclemodel.dynamics import N_X, X, plant_array, rk4_step
from vehiclemodel.params import ActuatorParams, VehicleParams
from vehiclemodel.path import PathCol, circle_path, project_point, straight_path
from vehiclemodel.smoother import build_path
from vehiclemodel.tires import DUGOFF, LINEAR, LINEAR_MU, dugoff_force_n, tyre_force_n

SLOW = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
FAST = settings(max_examples=150, deadline=None)


def _project(path, x, y, s_hint=None, window=30.0):
    return project_point(path.grid, path.ds_m, path.closed, float(x), float(y),
                         -1.0 if s_hint is None else float(s_hint), float(window))


def _offset_point(path, s, e):
    x, y, _ = path.pose(s, e, 0.0)
    return x, y


# ------------------------------------------------------------------------------- path projection
@FAST
@given(radius=st.floats(10.0, 2000.0), left=st.booleans(), frac=st.floats(0.1, 0.9),
       e=st.floats(-3.0, 3.0))
def test_projection_on_analytic_circle_gives_signed_offset(radius, left, frac, e):
    """A point at distance R - e from the centre of a left circle (R + e for a right one) is e to the left."""
    length = min(150.0, 1.5 * radius)
    path = circle_path(radius, length, ds_m=0.25, left=left)
    s0 = frac * length
    k = (1.0 if left else -1.0) / radius
    psi = k * s0
    cx, cy = 0.0, 1.0 / k  # the centre, at (0, 1/k)
    # the radial line from the centre through the path point, at distance R - sign(k) e from the centre
    px, py = math.sin(psi) / k, (1.0 - math.cos(psi)) / k
    ux, uy = (cx - px) * abs(k), (cy - py) * abs(k)  # unit vector toward the centre
    sgn = 1.0 if left else -1.0  # left of a left turn is toward the centre
    x, y = px + sgn * e * ux, py + sgn * e * uy
    s, ey, _, kap = _project(path, x, y)
    chord = 0.25 ** 2 / (8.0 * radius) * (1.0 + 3.0 / radius)  # piecewise-linear chord sagitta
    assert abs(ey - e) <= chord + 1e-9
    if abs(e) > 2 * chord + 1e-9:
        assert math.copysign(1.0, ey) == math.copysign(1.0, e)
    assert abs(s - s0) < 0.05 + abs(e) * 0.25 / radius
    assert kap == pytest.approx(k)


def _clothoid_polyline(k0, c, length, step=0.02, every=1.0):
    """Exact-enough clothoid (kappa = k0 + c s) by fine trapezoidal integration, sampled every ``every`` m."""
    s = np.arange(0.0, length + step / 2, step)
    psi = k0 * s + 0.5 * c * s * s
    x = np.concatenate([[0.0], np.cumsum(0.5 * (np.cos(psi[1:]) + np.cos(psi[:-1])) * step)])
    y = np.concatenate([[0.0], np.cumsum(0.5 * (np.sin(psi[1:]) + np.sin(psi[:-1])) * step)])
    keep = np.round(s / every, 9) % 1.0 == 0.0
    return s, x, y, psi, np.c_[x[keep], y[keep]]


@SLOW
@given(k0=st.floats(-1 / 40, 1 / 40), k1=st.floats(-1 / 40, 1 / 40), frac=st.floats(0.2, 0.8),
       e=st.floats(-3.0, 3.0))
@pytest.mark.slow
def test_projection_on_built_clothoid_gives_signed_offset(k0, k1, frac, e):
    """build_path through a clothoid polyline, then project points offset along the exact normal."""
    length = 120.0
    c = (k1 - k0) / length
    s, x, y, psi, poly = _clothoid_polyline(k0, c, length)
    path = build_path(poly, ds_m=0.25, tol_m=0.01)
    i = int(round(frac * (len(s) - 1)))
    qx, qy = x[i] - e * math.sin(psi[i]), y[i] + e * math.cos(psi[i])
    s_p, ey, psi_p, kap = _project(path, qx, qy)
    dev = path.info["smoothing_max_dev_m"]
    assert dev <= 0.0101
    assert abs(ey - e) <= dev + 0.01
    if abs(e) > 0.05:
        assert math.copysign(1.0, ey) == math.copysign(1.0, e)
    assert abs(s_p - s[i]) < 0.3  # the path's own arc length equals the clothoid's within smoothing
    assert abs(math.remainder(psi_p - psi[i], 2 * math.pi)) < 0.01
    assert abs(kap - (k0 + c * s[i])) < 0.004


@pytest.mark.slow
@SLOW
@given(radius=st.floats(15.0, 300.0), left=st.booleans(), frac=st.floats(0.2, 0.8), e=st.floats(-3.0, 3.0))
def test_projection_on_built_circle_polyline(radius, left, frac, e):
    """A circular polyline (2 m chords, as SUMO shapes are) through build_path keeps e_y's sign and size."""
    arc = min(math.pi * radius, 150.0)
    n = max(int(arc / 2.0), 4)
    a = np.linspace(0.0, arc / radius, n + 1)
    sg = 1.0 if left else -1.0
    poly = np.c_[radius * np.sin(a), sg * radius * (1.0 - np.cos(a))]
    path = build_path(poly, ds_m=0.25, tol_m=0.02)
    t = frac * arc / radius  # a point on the true circle, moved e to the left of the direction of travel
    px, py = radius * math.sin(t), sg * radius * (1.0 - math.cos(t))
    hx, hy = math.cos(t), sg * math.sin(t)
    qx, qy = px - e * hy, py + e * hx
    _, ey, _, kap = _project(path, qx, qy)
    sagitta = 2.0 ** 2 / (8.0 * radius)  # the polyline's chords cut inside the circle by up to this
    tol = path.info["smoothing_max_dev_m"] + sagitta + 0.01
    assert abs(ey - e) <= tol
    if abs(e) > tol:
        assert math.copysign(1.0, ey) == math.copysign(1.0, e)
    assert abs(kap * radius - sg) < 0.15


# ------------------------------------------------------------------------------------- tyre forces
ALPHA = st.floats(-1.5, 1.5)
C = st.floats(1e3, 5e5)
FZ = st.floats(500.0, 2e4)
MU = st.floats(0.05, 2.0)


@FAST
@given(a=ALPHA, c=C, fz=FZ, mu=MU, model=st.sampled_from([LINEAR, LINEAR_MU, DUGOFF]))
def test_tyre_force_is_odd(a, c, fz, mu, model):
    f = tyre_force_n(model, a, c, fz, mu)
    assert math.isfinite(f)
    assert tyre_force_n(model, -a, c, fz, mu) == pytest.approx(-f, rel=1e-12, abs=1e-9)
    assert tyre_force_n(model, 0.0, c, fz, mu) == 0.0
    if a != 0.0:
        assert math.copysign(1.0, f) == math.copysign(1.0, a)


@FAST
@given(a=ALPHA, c=C, fz=FZ, mu=MU)
def test_dugoff_bounded_by_mu_fz(a, c, fz, mu):
    assert abs(dugoff_force_n(a, c, fz, mu)) <= mu * fz * (1.0 + 1e-12)


@FAST
@given(a=st.floats(0.0, 1.5), b=st.floats(0.0, 1.5), c=C, fz=FZ, mu=MU,
       model=st.sampled_from([LINEAR, LINEAR_MU, DUGOFF]))
def test_tyre_force_monotone_up_to_the_peak(a, b, c, fz, mu, model):
    """Dugoff has no post-peak drop: monotone on 0 <= alpha < pi/2 (the linear laws everywhere)."""
    lo, hi = min(a, b), max(a, b)
    assert tyre_force_n(model, lo, c, fz, mu) <= tyre_force_n(model, hi, c, fz, mu) + 1e-9


@FAST
@given(a=st.floats(1e-6, 1e-3), c=C, fz=FZ, mu=MU)
def test_dugoff_initial_slope_is_cornering_stiffness(a, c, fz, mu):
    assume(mu * fz / (2 * c * math.tan(a)) >= 1.0)  # still in the linear part
    assert dugoff_force_n(a, c, fz, mu) == pytest.approx(c * math.tan(a), rel=1e-12)


# ------------------------------------------------------------------------------------- integrator
@settings(max_examples=60, deadline=None)
@given(ey0=st.floats(-1.5, 1.5), epsi0=st.floats(-0.3, 0.3), v=st.floats(1.0, 40.0),
       h=st.sampled_from([1e-4, 1e-3, 1e-2]), tyre=st.sampled_from(["linear", "linear-mu", "dugoff"]),
       mode=st.sampled_from(["direct", "rate"]))
def test_zero_steer_straight_line_motion_stays_straight(ey0, epsi0, v, h, tyre, mode):
    """No steering, no slip, no yaw rate on a straight road: the car keeps its heading and speed and moves
    on a straight line (e_y changes linearly at v sin e_psi; v_y, r, e_psi stay exactly zero/constant)."""
    path = straight_path(500.0).with_column(PathCol.VREF_MPS, v)
    p = plant_array(VehicleParams(), ActuatorParams(mode=mode), tyre=tyre)
    x = np.zeros(N_X)
    x[X.S_M], x[X.E_Y_M], x[X.E_PSI_RAD], x[X.VX_MPS] = 10.0, ey0, epsi0, v
    k = [np.zeros(N_X) for _ in range(5)]
    n = 200
    for i in range(n):
        rk4_step(x, i * h, h, 0.0, math.inf, p, path.grid, path.ds_m, path.closed, k[0])
    T = n * h
    assert x[X.VY_MPS] == 0.0 and x[X.R_RADPS] == 0.0 and x[X.DELTA_RAD] == 0.0
    assert x[X.E_PSI_RAD] == epsi0
    assert x[X.VX_MPS] == pytest.approx(v, rel=1e-12)
    assert x[X.E_Y_M] == pytest.approx(ey0 + v * math.sin(epsi0) * T, abs=1e-9)
    assert x[X.S_M] == pytest.approx(10.0 + v * math.cos(epsi0) * T, abs=1e-9)


# ------------------------------------------------------------------------------------- control laws
NAMES = list(registry.CONTROLLERS)
OBS = st.fixed_dictionaries({
    Obs.E_Y_M: st.floats(-3.0, 3.0), Obs.E_PSI_RAD: st.floats(-0.6, 0.6),
    Obs.KAPPA_1PM: st.floats(-0.1, 0.1), Obs.DKAPPA_DS_1PM2: st.floats(-0.01, 0.01),
    Obs.VX_MPS: st.floats(1.0, 50.0), Obs.AX_MPS2: st.floats(-8.0, 4.0),
    Obs.VY_MPS: st.floats(-3.0, 3.0), Obs.R_RADPS: st.floats(-1.5, 1.5),
    Obs.DELTA_RAD: st.floats(-0.5, 0.5), Obs.S_M: st.floats(0.0, 5000.0),
})


def _obs_array(d, t, dt):
    o = np.zeros(N_OBS)
    for k, v in d.items():
        o[k] = v
    o[Obs.T_S] = t
    o[Obs.DT_S] = dt
    o[Obs.S_DOT_MPS] = o[Obs.VX_MPS] * math.cos(o[Obs.E_PSI_RAD]) / max(1.0 - o[Obs.KAPPA_1PM] * o[Obs.E_Y_M], 0.5)
    return o


@settings(max_examples=40, deadline=None)
@given(name=st.sampled_from(NAMES), config=st.sampled_from(["paper", "realistic"]),
       dt=st.sampled_from([1e-5, 1e-4, 1e-3]), seq=st.lists(OBS, min_size=1, max_size=25))
def test_control_law_output_finite_for_finite_observations(name, config, dt, seq):
    spec = registry.CONTROLLERS[name]
    gains = spec.gains.get(config) or spec.gains["realistic"]
    ctl = LateralController(spec, gains, nominal_array(VehicleParams(), 5.0, 0.5, True))
    ctl.reset(_obs_array(seq[0], 0.0, dt))
    for i, d in enumerate(seq):
        u = ctl.steer(_obs_array(d, i * dt, dt))
        assert math.isfinite(u), (name, i, d)
        assert np.all(np.isfinite(ctl.mem)), (name, i)


def _scale_gains(gains, factor):
    kw = {}
    for f in dataclasses.fields(gains):
        v = getattr(gains, f.name)
        if isinstance(v, float) and not isinstance(v, bool) and v > 0:
            kw[f.name] = v * factor
    return tuple(sorted(kw.items()))


@settings(max_examples=16, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(NAMES), config=st.sampled_from(["paper", "realistic"]),
       ey0=st.floats(-1.5, 1.5), factor=st.sampled_from([1.0, 10.0, 1e3]))
def test_kernel_never_applies_more_than_delta_max(name, config, ey0, factor):
    """Whatever the law commands (gains scaled up to 1000x), the applied road-wheel angle stays within
    delta_max, in both actuator modes; the run ends as a result, never an exception."""
    spec = registry.CONTROLLERS[name]
    base = spec.gains.get(config) or spec.gains["realistic"]
    sc = Scenario(network="offline", controller=name, config=config, duration_s=0.3, traffic=0, e_y0_m=ey0,
                  dt_control_s=1e-4 if config == "paper" else None, gains=_scale_gains(base, factor))
    setup = prepare(sc, path=circle_path(60.0, 200.0).with_column(PathCol.VREF_MPS, 15.0))
    rows, summ = run_episode(setup, NullBackend())
    dmax = sc.run_config.actuator.delta_max_rad
    delta = rows[:, 13]
    assert np.all(np.abs(delta[np.isfinite(delta)]) <= dmax + 1e-12)
    assert summ.max_abs_delta_rad <= dmax + 1e-12
    if not summ.completed:
        assert summ.failure_reason and summ.failure_time_s == summ.failure_time_s
