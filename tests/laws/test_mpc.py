"""The MPC's prediction model, its QP and the compiled law that applies the plan (controllers/mpc.py,
controllers/mpc_qp.py), without the loop."""

import math

import numpy as np
import pytest
from scipy.linalg import expm

from controllers.base import (
    N_DIAG, N_OBS, LateralObservation, Obs, PlannerActuator, gains_to_array, nominal_array, replace_gains,
)
from controllers.blocks import feedforward_steer_rad
from controllers.mpc import G, M, MPCGains, MPCPlanner, mpc_init, mpc_step
from controllers.mpc_qp import (
    DELTA, EPSI, EY, NX, R, LTVProblem, Vehicle, Weights, condensed, continuous_model, discretise, expm_small,
    horizon_road, predict, steady_state, vehicle_array,
)
from vehiclemodel.dynamics import N_X, X, plant_array, rhs_vector
from vehiclemodel.params import ActuatorParams, VehicleParams
from vehiclemodel.path import PathCol, circle_path

VEH = VehicleParams()
NOM = nominal_array(VEH, 5.0, 0.5)
VARR = vehicle_array(Vehicle(VEH.mass_kg, VEH.yaw_inertia_kgm2, VEH.lf_m, VEH.lr_m, VEH.cf_n_per_rad,
                             VEH.cr_n_per_rad))


def _ab(v):
    a, b, e = np.zeros((NX, NX)), np.zeros(NX), np.zeros((NX, 2))
    continuous_model(VARR, v, a, b, e)
    return a, b, e


@pytest.mark.parametrize("v", [1.0, 5.0, 20.0, 45.0])
@pytest.mark.parametrize("dt", [0.01, 0.05, 0.2])
def test_discretisation_is_the_matrix_exponential(v, dt):
    a, b, e = _ab(v)
    aug = np.zeros((NX + 3, NX + 3))
    aug[:NX, :NX], aug[:NX, NX], aug[:NX, NX + 1:] = a * dt, b * dt, e * dt
    ref = expm(aug)
    np.testing.assert_allclose(expm_small(aug), ref, rtol=1e-12, atol=1e-14)
    ad, bd, ed = discretise(VARR, v, dt)
    np.testing.assert_allclose(ad, ref[:NX, :NX], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(bd, ref[:NX, NX], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(ed, ref[:NX, NX + 1:], rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("v, kappa", [(10.0, 0.02), (30.0, -0.005), (45.0, 0.001)])
@pytest.mark.parametrize("d", [0.0, 0.5])
def test_steady_state_holds_and_is_the_feedforward_steering(v, kappa, d):
    """On a constant curve, under a constant lateral disturbance d on e_y_dot, the reference is an
    equilibrium of the model with e_y = 0; its steering is the nominal model's feed-forward
    kappa (L + K_v v^2) (Rajamani eq. 3.15) that every law's effort is measured against, and its heading
    turns against d by d / v."""
    x = steady_state(VARR, v, kappa, d)
    a, _b, e = _ab(v)
    np.testing.assert_allclose(a @ x + e @ np.array([kappa, d]), 0.0, atol=1e-12)
    assert x[EY] == 0.0 and x[R] == pytest.approx(v * kappa, rel=1e-12)
    assert x[DELTA] == pytest.approx(feedforward_steer_rad(kappa, v, NOM), rel=1e-9)
    assert x[EPSI] - steady_state(VARR, v, kappa, 0.0)[EPSI] == pytest.approx(-d / v, rel=1e-12)


def test_prediction_follows_the_plant_in_the_linear_range():
    """The model's prediction over 1.25 s (25 steps of 50 ms) against the plant (the kernel's right-hand
    side, linear tyre) under the same steering-rate plan on a curve, from an offset: within 2 % of the
    excursion (the rest is the linearisation in e_psi and the slip angles)."""
    v, kappa, dt, n = 20.0, 1.0 / 200.0, 0.05, 25
    rng = np.random.default_rng(1)
    u = 0.05 * rng.standard_normal(n)
    x0 = np.array([0.3, 0.01, 0.1, kappa * v, feedforward_steer_rad(kappa, v, NOM)])
    pred = predict(VARR, np.full(n, v), np.full(n, kappa), 0.0, x0, u, dt)
    path = circle_path(200.0, 400.0).with_column(PathCol.VREF_MPS, v)
    p = plant_array(VEH, ActuatorParams(mode="direct"), tyre="linear")
    x = np.zeros(N_X)
    x[X.S_M], x[X.E_Y_M], x[X.E_PSI_RAD], x[X.VY_MPS], x[X.R_RADPS], x[X.DELTA_RAD] = 5.0, *x0[:4], x0[4]
    x[X.VX_MPS] = v
    h = 1e-3
    out = [x[[X.E_Y_M, X.E_PSI_RAD, X.VY_MPS, X.R_RADPS, X.DELTA_RAD]].copy()]
    for k in range(n):
        for _ in range(int(round(dt / h))):  # RK4 with delta_dot = u prescribed (delta is the plant's state)
            def f(y):
                d = rhs_vector(y, 0.0, y[X.DELTA_RAD], math.inf, p, path)
                d[X.DELTA_RAD] = u[k]
                return d
            k1 = f(x)
            k2 = f(x + 0.5 * h * k1)
            k3 = f(x + 0.5 * h * k2)
            k4 = f(x + h * k3)
            x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(x[[X.E_Y_M, X.E_PSI_RAD, X.VY_MPS, X.R_RADPS, X.DELTA_RAD]].copy())
    out = np.array(out)
    for i in (EY, EPSI, R, DELTA):
        scale = np.abs(out[:, i] - out[0, i]).max()
        assert scale > 0
        err = np.abs(pred[:, i] - out[:, i]).max()
        assert err < 0.02 * scale + 1e-9, (i, err)


def _weights(**kw):
    base = dict(q_ey=10.0, q_epsi=10.0, r_delta=1.0, r_rate=1.0, n=25, dt_s=0.05)
    return Weights(**(base | kw))


def test_condensed_cost_is_the_cost_of_the_prediction():
    """1/2 U' H U + f' U + const equals the cost of the module docstring on the predicted states."""
    w = _weights(q_yl=3.0, ls_m=5.0)
    rng = np.random.default_rng(2)
    v = np.linspace(15.0, 25.0, w.n)
    kap = 0.01 * np.sin(np.arange(w.n) / 4.0)
    x0 = np.array([0.2, -0.02, 0.3, 0.05, 0.01])
    h, f = condensed(VARR, v, kap, 0.2, x0, w.q_ey, w.q_epsi, w.r_delta, w.r_rate, w.q_yl, w.ls_m, w.dt_s)
    np.testing.assert_allclose(h, h.T, atol=1e-9)

    def cost(u):
        xs = predict(VARR, v, kap, 0.2, x0, u, w.dt_s)
        c = w.r_rate * float(u @ u)
        for k in range(w.n):
            ref = steady_state(VARR, v[k], kap[k], 0.2)
            d = xs[k + 1] - ref
            c += w.q_ey * d[EY] ** 2 + w.q_epsi * d[EPSI] ** 2 + w.r_delta * d[DELTA] ** 2
            c += w.q_yl * (xs[k + 1][EY] + w.ls_m * xs[k + 1][EPSI]) ** 2
        return c

    c0 = cost(np.zeros(w.n))
    for _ in range(3):
        u = 0.1 * rng.standard_normal(w.n)
        assert cost(u) == pytest.approx(c0 + 0.5 * u @ h @ u + f @ u, rel=1e-9)


def _road(kappa=0.0, v=20.0):
    return lambda s: (np.full(np.shape(s), kappa), np.full(np.shape(s), v))


def test_qp_unconstrained_optimum_and_constraints():
    """Near the path the plan is the unconstrained optimum -H^-1 f; from 2 m off it would exceed the
    actuator, and the plan keeps |d delta/dt| <= 0.7 rad/s and |delta| <= 0.5 rad."""
    w = _weights()
    prob = LTVProblem(Vehicle(*VARR), w, 0.5, 0.7, _road(0.01, 20.0))
    x0 = np.array([0.01, 0.0, 0.0, 0.2, feedforward_steer_rad(0.01, 20.0, NOM)])
    ok, u, delta = prob.solve(x0, 0.0, 20.0, 0.0)
    h, f = prob.build(x0, 0.0, 20.0)
    assert ok
    np.testing.assert_allclose(u, -np.linalg.solve(h, f), atol=1e-5)
    assert delta[0] == x0[DELTA] and len(delta) == w.n + 1
    np.testing.assert_allclose(np.diff(delta) / w.dt_s, u, atol=1e-12)
    prob2 = LTVProblem(Vehicle(*VARR), _weights(q_ey=1e4), 0.5, 0.7, _road(0.0, 20.0))
    ok, u, delta = prob2.solve(np.array([2.0, 0.0, 0.0, 0.0, 0.0]), 0.0, 20.0, 0.0)
    h, f = prob2.build(np.array([2.0, 0.0, 0.0, 0.0, 0.0]), 0.0, 20.0)
    assert ok
    assert np.abs(np.linalg.solve(h, -f)).max() > 0.7  # the unconstrained plan breaks the rate limit
    assert np.abs(u).max() <= 0.7 + 1e-9 and np.abs(u).max() > 0.69
    assert np.abs(delta).max() <= 0.5 + 1e-9
    assert delta[1] < 0  # it steers back towards the path (e_y > 0: left of it)


def test_failed_solve_keeps_the_last_plan_and_is_counted():
    """A solve that stops at max iterations is a failure: counted, and the memory keeps the last plan."""
    g = gains_to_array(MPCGains())
    planner = MPCPlanner(g, NOM, PlannerActuator(0.5, 0.7, 0.005), _road(0.005, 20.0))
    obs = LateralObservation(t_s=0.0, dt_s=1e-3, e_y_m=0.3, e_psi_rad=0.0, kappa_1pm=0.005,
                             vx_mps=20.0).to_array()
    mem = mpc_init(g, NOM, obs)
    assert planner.plan(obs, mem)
    before = mem.copy()
    planner.problem.max_iter = 1
    planner.problem._solver.update_settings(max_iter=1)
    obs[Obs.T_S] = 0.02
    obs[Obs.E_Y_M] = 0.5
    assert not planner.plan(obs, mem)
    np.testing.assert_array_equal(mem, before)
    s = planner.stats.summary()
    assert s["mpc_solves"] == 2 and s["mpc_failures"] == 1
    assert 0 < s["mpc_solve_median_s"] <= s["mpc_solve_p99_s"]


def test_plans_are_deterministic():
    g = gains_to_array(MPCGains())
    obs = LateralObservation(t_s=0.0, dt_s=1e-3, e_y_m=0.3, e_psi_rad=0.01, kappa_1pm=0.005, vx_mps=20.0,
                             r_radps=0.1).to_array()
    mems = []
    for _ in range(2):
        planner = MPCPlanner(g, NOM, PlannerActuator(0.5, 0.7, 0.005), _road(0.005, 20.0))
        mem = mpc_init(g, NOM, obs)
        for k in range(5):  # warm-started solves
            o = obs.copy()
            o[Obs.T_S] = 0.02 * k
            o[Obs.E_Y_M] = 0.3 - 0.01 * k
            planner.plan(o, mem)
        mems.append(mem.tobytes())
    assert mems[0] == mems[1]


def test_law_reads_the_plan_at_its_time():
    g = gains_to_array(MPCGains())
    mem = mpc_init(g, NOM, np.zeros(N_OBS))
    obs = np.zeros(N_OBS)
    obs[Obs.DELTA_RAD] = 0.123
    diag = np.full(N_DIAG, np.nan)
    assert mpc_step(obs, NOM, g, mem, diag) == 0.123  # no plan yet: hold the steering angle
    n = int(g[G.HORIZON])
    mem[M.T0_S], mem[M.DT_S], mem[M.N], mem[M.LEAD_S] = 1.0, 0.05, n, 0.005
    mem[M.PLAN:M.PLAN + n + 1] = 0.01 * np.arange(n + 1)
    for t, want in [(1.0, 0.001), (1.02, 0.005), (1.0449, 0.00998), (0.5, 0.0), (9.0, 0.01 * n)]:
        obs[Obs.T_S] = t
        assert mpc_step(obs, NOM, g, mem, diag) == pytest.approx(want, abs=1e-12), t
    assert diag[3] == pytest.approx(8.0)  # Diag.AUX: the plan's age


def test_gains_are_checked():
    for bad in ({"horizon": 2.5}, {"horizon": 0.0}, {"r_rate": 0.0}, {"dt_mpc_s": -1.0}, {"q_ey": -1.0}):
        with pytest.raises(ValueError):
            replace_gains(MPCGains(), bad)


def test_horizon_road_follows_the_speed_profile():
    """Step k sits where the vehicle will be: on a profile that rises from 10 to 30 m/s at s = 20 m, the
    predicted speed starts at the current one and rises as the plan passes s = 20 m."""
    w = _weights(n=20, dt_s=0.1)
    road = lambda s: (np.where(np.asarray(s) > 20.0, 0.01, 0.0), np.where(np.asarray(s) > 20.0, 30.0, 10.0))
    v, kap = horizon_road(0.0, 12.0, w, road)
    assert v[0] == pytest.approx(12.0) and v[-1] == pytest.approx(32.0)
    k_first = int(np.argmax(kap > 0))
    assert 12.0 * 0.1 * (k_first - 1) < 20.0 <= 12.0 * 0.1 * (k_first + 1)


def test_law_estimates_a_constant_disturbance():
    """The law's observer (docs/model.md 3.3 on e_y, l2 = 0) sees a constant d on e_y_dot: d_hat rises to
    it as 1 - exp(-l1 t), l1 = 6 1/s, and starts at 0 from any offset."""
    g = gains_to_array(MPCGains())
    d, dt, x2 = 0.4, 1e-3, 0.1
    obs = LateralObservation(t_s=0.0, dt_s=dt, e_y_m=0.7, e_psi_rad=0.0, kappa_1pm=0.0, vx_mps=20.0,
                             vy_mps=x2).to_array()  # x2 = v_y cos(0) + v_x sin(0) = 0.1 m/s
    mem = mpc_init(g, NOM, obs)
    diag = np.full(N_DIAG, np.nan)
    for k in range(1001):
        obs[Obs.T_S] = k * dt
        mpc_step(obs, NOM, g, mem, diag)
        if k == 0:
            assert diag[1] == pytest.approx(0.0, abs=1e-12)  # Diag.D_HAT
        obs[Obs.E_Y_M] += dt * (x2 + d)
    assert diag[1] == pytest.approx(d * (1 - math.exp(-6.0 * 1.0)), rel=5e-3)


def test_a_solve_that_cannot_be_made_is_a_failure_not_an_exception(monkeypatch):
    """A non-finite measurement, or data OSQP refuses, is a counted failure: the planner never raises."""
    g = gains_to_array(MPCGains())
    planner = MPCPlanner(g, NOM, PlannerActuator(0.5, 0.7, 0.005), _road(0.005, 20.0))
    obs = LateralObservation(t_s=0.0, dt_s=1e-3, e_y_m=0.3, e_psi_rad=0.0, kappa_1pm=0.005,
                             vx_mps=20.0).to_array()
    mem = mpc_init(g, NOM, obs)
    assert planner.plan(obs, mem)
    bad = obs.copy()
    bad[Obs.E_Y_M] = np.nan
    assert not planner.plan(bad, mem)

    def refuse(*a, **k):
        raise ValueError("refused")

    monkeypatch.setattr(planner.problem, "_update_and_solve", refuse)  # OSQP refusing its update
    assert not planner.plan(obs, mem)
    assert planner.plan(obs, mem)  # set up afresh
    assert planner.stats.summary()["mpc_failures"] == 2


def test_the_public_osqp_api_gives_the_same_plans():
    """The planner drives OSQP's extension object (``osqp.OSQP._solver``) to skip the wrapper's
    bookkeeping; without it (another osqp) it falls back to the public update / warm_start / solve: the same
    C calls, so the same plans, bit for bit."""
    g = gains_to_array(MPCGains())
    obs = LateralObservation(t_s=0.0, dt_s=1e-3, e_y_m=0.3, e_psi_rad=0.01, kappa_1pm=0.005,
                             vx_mps=20.0).to_array()

    class _Public:
        """The wrapper's public methods only, around the real solver: no extension object in sight."""

        def __init__(self, real):
            self.update, self.warm_start, self.solve = real.update, real.warm_start, real.solve

    def plans(public: bool):
        planner = MPCPlanner(g, NOM, PlannerActuator(0.5, 0.7, 0.005), _road(0.005, 20.0))
        mem = mpc_init(g, NOM, obs)
        out = []
        for k in range(4):
            o = obs.copy()
            o[Obs.T_S], o[Obs.E_Y_M] = 0.05 * k, 0.3 - 0.05 * k
            if public and k == 1:  # after the set-up (the first solve)
                planner.problem._solver = _Public(planner.problem._solver)
            assert planner.plan(o, mem)
            out.append(mem.copy())
        return out

    fast, slow = plans(False), plans(True)
    for k, (a, b) in enumerate(zip(fast, slow)):
        assert np.array_equal(a, b), k
    assert not np.array_equal(fast[1], fast[2])  # the plans move: the comparison is not of one plan
