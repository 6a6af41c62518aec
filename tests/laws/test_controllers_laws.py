"""Closed-loop and property tests of the sliding-mode laws on a nominal *linear* plant. No SUMO.

Plant (defined here, independent of ``vehiclemodel``): linear single-track model (linear tyres, cos delta = 1)
with the exact Frenet kinematics of docs/model.md (P3)-(P5) and the mismatched disturbance d on e_y_dot (P4)::

    vy_dot = (Fyf + Fyr)/m - vx r,   r_dot = (lf Fyf - lr Fyr)/Iz
    Fyf = Cf (delta - (vy + lf r)/vx),   Fyr = Cr (lr r - vy)/vx
    s_dot = (vx cos e_psi - vy sin e_psi)/(1 - rho e_y)
    e_y_dot = vx sin e_psi + vy cos e_psi + d,   e_psi_dot = r - rho s_dot

so that x1 = y_L satisfies x1_dot = x2 + d exactly and x2_dot = a + b1 delta + b2 rho up to second-order
kinematic terms. RK4 with the steering held over each control period; the actuator clips to +-delta_max and
optionally rate-limits (per period).
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import sys
from enum import IntEnum

import numpy as np
import pytest
from numba import njit

from controllers import registry
from controllers.base import (
    N_DIAG,
    N_OBS,
    Diag,
    LateralController,
    LateralObservation,
    Nom,
    Obs,
    gains_to_array,
    replace_gains,
)
from controllers.blocks import lookahead_states, nominal_a_b1_b2
from controllers.smc_dob_fuzzy import (
    M,
    reaching_loop_gain,
    reaching_term,
)

NAMES = ["smc", "smc-sat", "st-smc", "asmc-dob", "afsmc-dob"]
PLANT_NOM = np.array([1421.0, 2570.0, 1.2, 1.5, 170500.0, 137840.0])  # m, Iz, lf, lr, Cf, Cr (Table 1)


def nominal(ls_m=5.0, dmax_rad=0.5, bracket=1.0):
    nom = np.zeros(len(Nom))
    nom[: len(PLANT_NOM)] = PLANT_NOM
    nom[Nom.LOOKAHEAD_M] = ls_m
    nom[Nom.DELTA_MAX_RAD] = dmax_rad
    nom[Nom.USE_BRACKET] = bracket
    return nom


# ------------------------------------------------------------------------------------------ test plant
@njit(cache=True)
def plant_rhs(x, delta, pp, vx, rho, d, dx):
    """x = [vy, r, e_y, e_psi]; pp = [m, Iz, lf, lr, Cf, Cr]. Writes dx, returns s_dot [m/s]."""
    m, iz, lf, lr, cf, cr = pp[0], pp[1], pp[2], pp[3], pp[4], pp[5]
    vy, r, ey, epsi = x[0], x[1], x[2], x[3]
    fyf = cf * (delta - (vy + lf * r) / vx)
    fyr = cr * (lr * r - vy) / vx
    s_dot = (vx * math.cos(epsi) - vy * math.sin(epsi)) / (1.0 - rho * ey)
    dx[0] = (fyf + fyr) / m - vx * r
    dx[1] = (lf * fyf - lr * fyr) / iz
    dx[2] = vx * math.sin(epsi) + vy * math.cos(epsi) + d
    dx[3] = r - rho * s_dot
    return s_dot


@njit(cache=True)
def fill_obs(obs, x, t, dt, pp, vx, rho, d, delta, scratch):
    s_dot = plant_rhs(x, delta, pp, vx, rho, d, scratch)
    obs[:] = 0.0
    obs[Obs.T_S] = t
    obs[Obs.DT_S] = dt
    obs[Obs.E_Y_M] = x[2]
    obs[Obs.E_PSI_RAD] = x[3]
    obs[Obs.KAPPA_1PM] = rho
    obs[Obs.VX_MPS] = vx
    obs[Obs.VY_MPS] = x[0]
    obs[Obs.R_RADPS] = x[1]
    obs[Obs.DELTA_RAD] = delta
    obs[Obs.S_DOT_MPS] = s_dot


N_COL = 10  # t, e_y, y_L, sigma, d_hat, theta_norm, aux, delta_cmd, delta, x2


@njit  # not cached: a first-class-function argument makes a new cache entry every session
def simulate(step, nom, gains, mem, diag, pp, x0, vx, rho, d, dt, n_sub, n_steps, rate_max, out):
    """Closed loop: n_steps control periods of dt, n_sub RK4 sub-steps each. Fills out[k, :N_COL]."""
    x = x0.copy()
    obs = np.zeros(N_OBS)
    k1 = np.zeros(4)
    k2 = np.zeros(4)
    k3 = np.zeros(4)
    k4 = np.zeros(4)
    xt = np.zeros(4)
    dmax = nom[Nom.DELTA_MAX_RAD]
    ls = nom[Nom.LOOKAHEAD_M]
    delta = 0.0
    h = dt / n_sub
    for k in range(n_steps):
        t = k * dt
        fill_obs(obs, x, t, dt, pp, vx, rho, d, delta, k1)
        cmd = step(obs, nom, gains, mem, diag)
        dc = min(max(cmd, -dmax), dmax)
        if rate_max > 0.0:
            dd = min(max(dc - delta, -rate_max * dt), rate_max * dt)
            delta = delta + dd
        else:
            delta = dc
        out[k, 0] = t
        out[k, 1] = x[2]
        out[k, 2] = x[2] + ls * math.sin(x[3])
        out[k, 3] = diag[Diag.SIGMA]
        out[k, 4] = diag[Diag.D_HAT]
        out[k, 5] = diag[Diag.THETA_NORM]
        out[k, 6] = diag[Diag.AUX]
        out[k, 7] = cmd
        out[k, 8] = delta
        out[k, 9] = (vx * math.sin(x[3]) + x[0] * math.cos(x[3])
                     + ls * math.cos(x[3]) * (x[1] - rho * obs[Obs.S_DOT_MPS]))
        for _ in range(n_sub):
            plant_rhs(x, delta, pp, vx, rho, d, k1)
            for i in range(4):
                xt[i] = x[i] + 0.5 * h * k1[i]
            plant_rhs(xt, delta, pp, vx, rho, d, k2)
            for i in range(4):
                xt[i] = x[i] + 0.5 * h * k2[i]
            plant_rhs(xt, delta, pp, vx, rho, d, k3)
            for i in range(4):
                xt[i] = x[i] + h * k3[i]
            plant_rhs(xt, delta, pp, vx, rho, d, k4)
            for i in range(4):
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return x


def obs_from_state(x, t=0.0, dt=1e-3, vx=20.0, rho=0.0, d=0.0, delta=0.0, pp=PLANT_NOM):
    obs = np.zeros(N_OBS)
    fill_obs(obs, np.asarray(x, float), t, dt, pp, vx, rho, d, delta, np.zeros(4))
    return obs


def run(name, config="paper", gains=None, *, dt=1e-3, t_end=10.0, vx=20.0, rho=0.01, d=0.0, x0=(0, 0, 0, 0),
        n_sub=1, rate_max=0.0, nom=None, pp=PLANT_NOM, step=None):
    """Closed loop of controller ``name``; returns the (n, N_COL) record and the final memory."""
    spec = registry.get(name)
    g = spec.gains[config] if gains is None else gains
    ga = gains_to_array(g)
    nom = nominal() if nom is None else nom
    x0 = np.asarray(x0, float)
    mem = spec.init_memory(ga, nom, obs_from_state(x0, dt=dt, vx=vx, rho=rho, d=d, pp=pp))
    n = int(round(t_end / dt))
    out = np.zeros((n, N_COL))
    simulate(spec.step if step is None else step, nom, ga, mem, np.full(N_DIAG, np.nan), pp, x0, vx, rho, d,
             dt, n_sub, n, rate_max, out)
    return out, mem


# --------------------------------------------------------------------------------------- registry/gains
def test_registry_has_the_five_laws():
    paper = sorted(n for n, sp in registry.CONTROLLERS.items() if sp.in_paper)
    assert paper == sorted(NAMES)  # the baselines (stanley, pure-pursuit, lqr) are marked not in the paper
    for name in NAMES:
        spec = registry.get(name)
        assert spec.name == name
        assert set(spec.gains) == {"paper", "realistic"}
    with pytest.raises(KeyError, match="known"):
        registry.get("nope")


def test_paper_gains_are_table_2():
    g = {n: registry.get(n).gains["paper"] for n in NAMES}
    assert (g["smc"].c_1ps, g["smc"].k_mps2) == (5.0, 3.0)
    assert (g["smc-sat"].c_1ps, g["smc-sat"].k_mps2, g["smc-sat"].phi_mps) == (5.0, 3.0, 0.05)
    for n in ("asmc-dob", "afsmc-dob"):
        gi = g[n]
        assert (gi.c_1ps, gi.k1_mps2, gi.k2_mps2, gi.alpha, gi.eta, gi.q, gi.l1_1ps, gi.l2) == (
            5.0, 1e4, 1e4, 15.0, 10.0, 9.0, 6.0, 0.0)
    assert g["afsmc-dob"].gamma1 == 0.05 and g["afsmc-dob"].kappa_sigma_s == 0.0
    r = registry.get("afsmc-dob").gains["realistic"]
    assert (r.c_1ps, r.k1_mps2, r.k2_mps2, r.alpha, r.eta, r.q, r.l1_1ps, r.gamma1) == (
        5.0, 15.0, 5.0, 15.0, 10.0, 9.0, 6.0, 0.05)
    assert r.kappa_sigma_s == 0.01  # sigma-modification on by default (Errata E8)
    # docs/model.md 3.6 (ii): k1 alpha Ts <= 0.5 at 1 kHz; Errata E4: the paper gains need Ts < 1.3e-5 s
    assert reaching_loop_gain(r, 1e-3) <= 0.5
    assert reaching_loop_gain(g["afsmc-dob"], 1e-5) < 2.0 < reaching_loop_gain(g["afsmc-dob"], 1.4e-5)


def test_gain_layouts_of_every_law():
    """The one layout check for every registered law: its gains flatten in field order (all floats), and
    its module's index enum of each gains class (``gain_index``) puts every field where the law reads it."""
    for name, spec in registry.CONTROLLERS.items():
        mod = sys.modules[spec.step.py_func.__module__]
        enums = {e.__name__: e for e in vars(mod).values()
                 if isinstance(e, type) and issubclass(e, IntEnum) and e.__name__.endswith("Index")}
        for config, g in spec.gains.items():
            fields = dataclasses.fields(g)
            arr = gains_to_array(g)
            assert len(arr) == len(fields)
            for i, f in enumerate(fields):
                assert isinstance(getattr(g, f.name), float), f"{name}: gain {f.name} must be a float"
                assert arr[i] == getattr(g, f.name)
            idx = enums.get(f"{type(g).__name__}Index")
            if idx is None:  # a law that reads no gain in its step (pure pursuit: the preview only)
                assert "gains[" not in inspect.getsource(spec.step.py_func), \
                    f"{name}: {mod.__name__} indexes gains without gain_index({type(g).__name__})"
                continue
            assert [m.name for m in idx] == [f.name.upper() for f in fields], name
            for f in fields:  # an override lands where the law reads it
                # 123 (a whole number: the MPC's horizon must be one)
                assert gains_to_array(replace_gains(g, {f.name: 123.0}))[idx[f.name.upper()]] == 123.0


# ---------------------------------------------------------------------------------------- closed loops
@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_closed_loop_paper_setting(name):
    """Table-2 gains, dt = 1e-5 s (plant and controller), clip 0.5 rad, no actuator dynamics, rho = 0.02."""
    out, _ = run(name, "paper", dt=1e-5, t_end=2.0, vx=20.0, rho=0.02)
    t, ey, yl = out[:, 0], out[:, 1], out[:, 2]
    assert np.all(np.isfinite(out[:, :4]))
    assert np.max(np.abs(yl)) < 0.3  # starts on the path with sigma(0) = -L_s vx rho = -2 m/s
    assert np.max(np.abs(ey)) < 0.3
    late = t > 1.5
    assert np.max(np.abs(yl[late])) < (1e-4 if name.endswith("dob") else 3e-3)


@pytest.mark.parametrize("name", NAMES)
def test_closed_loop_realistic_setting(name):
    """Realistic gains, dt = 1 ms, RK4 at 0.1 ms, rate limit 0.7 rad/s, rho = 0.02 at 20 m/s,
    e_y(0) = 0.3 m: y_L within 5 mm after 4 s."""
    out, _ = run(name, "realistic", dt=1e-3, n_sub=10, t_end=10.0, vx=20.0, rho=0.02, x0=(0, 0, 0.3, 0),
                 rate_max=0.7)
    t, ey, yl, delta = out[:, 0], out[:, 1], out[:, 2], out[:, 8]
    assert np.all(np.isfinite(out[:, :4]))
    assert np.max(np.abs(ey)) < 1.0
    late = t > 4.0
    assert np.max(np.abs(yl[late])) < 5e-3
    # CG offset in a steady turn: e_y ~ L_s beta_ss (docs/model.md P6 warning), a few tens of cm at most
    assert np.max(np.abs(ey[late])) < 0.3
    assert np.max(np.abs(delta[late])) < 0.5


def test_closed_loop_rejects_mismatched_disturbance_only_with_dob():
    """Constant d = 0.5 m/s on e_y_dot: on sigma = x2 + c x1 = 0, x1 -> d/c (docs/model.md 3.2); the DOB laws
    estimate d as a first-order filter at l1 and keep y_L at 0 (docs/model.md 3.3-3.5)."""
    d, l1 = 0.5, 6.0
    for name in NAMES:
        c = registry.get(name).gains["realistic"].c_1ps  # each law's own surface slope
        out, _ = run(name, "realistic", dt=1e-3, n_sub=10, t_end=8.0, vx=20.0, rho=0.01, d=d, rate_max=0.7)
        t, yl, dh = out[:, 0], out[:, 2], out[:, 4]
        late = t > 5.0
        if name.endswith("dob"):
            assert np.max(np.abs(dh - d * (1.0 - np.exp(-l1 * t)))) < 0.01 * d, name
            assert np.max(np.abs(yl[late])) < 1e-3, name
        else:
            assert np.all(np.isnan(dh))
            assert np.min(yl[late]) > 0.9 * d / c, name


# ------------------------------------------------------------------------------------- sliding surface
@pytest.mark.parametrize("c", [2.5, 5.0])
@pytest.mark.parametrize("name", NAMES)
def test_lateral_error_decays_at_rate_c_on_the_sliding_surface(name, c):
    """Start on sigma = 0 with x1(0) = 0.3 m: x1' = sigma - c x1 - d_hat gives
    |x1(t) - x1(0) e^{-ct}| <= max|sigma + d_hat| / c, and the fitted rate of log|x1| is c."""
    vx, x1_0, dt = 20.0, 0.3, 1e-4
    epsi = math.asin(-c * x1_0 / vx)  # x2(0) = vx sin(e_psi) = -c x1(0), vy = r = 0
    x0 = (0.0, 0.0, x1_0 - 5.0 * math.sin(epsi), epsi)
    spec = registry.get(name)
    g = replace_gains(spec.gains["realistic"], {"c_1ps": c})
    out, _ = run(name, gains=g, dt=dt, t_end=1.5, vx=vx, rho=0.0, x0=x0)
    t, yl, sg = out[:, 0], out[:, 2], out[:, 3]
    dh = np.nan_to_num(out[:, 4])
    assert yl[0] == pytest.approx(x1_0)
    assert abs(sg[0]) < 1e-12
    assert np.max(np.abs(sg)) < 1e-3  # it stays on the surface
    dev = np.max(np.abs(yl - x1_0 * np.exp(-c * t)))
    assert dev <= 1.05 * np.max(np.abs(sg + dh)) / c + 1e-9
    assert dev < 1e-3 * x1_0
    rate = -np.polyfit(t, np.log(np.abs(yl)), 1)[0]
    assert rate == pytest.approx(c, rel=2e-3)


def _settling_time(t, x, tol):
    """First time after which |x| < tol for the rest of the record (inf if the last sample is above)."""
    above = np.nonzero(np.abs(x) >= tol)[0]
    if len(above) == 0:
        return t[0]
    k = above[-1] + 1
    return t[k] if k < len(t) else math.inf


def test_supertwisting_reaches_sigma_zero_in_finite_time():
    """Table-2 super-twisting on the nominal plant from sigma(0) = 2.5 m/s (e_y(0) = 0.5 m): sigma settles
    below 1e-6 m/s within 3 s and stays; going from 1e-3 to 1e-6 takes < 0.15 s (an exponential approach
    at the sliding rate c would need ln(1000)/c = 1.4 s): finite-time convergence."""
    out, mem = run("st-smc", "paper", dt=1e-4, t_end=4.0, vx=20.0, rho=0.0, x0=(0.0, 0.0, 0.5, 0.0))
    t, sg, z = out[:, 0], out[:, 3], out[:, 6]
    assert sg[0] == pytest.approx(2.5)
    t3, t6 = _settling_time(t, sg, 1e-3), _settling_time(t, sg, 1e-6)
    assert t6 < 3.0
    assert t6 - t3 < 0.15
    assert np.max(np.abs(sg[t >= t6])) < 1e-6
    # z (the integral term) ends at the equivalent control it has to supply: ~0 on the nominal plant
    assert abs(z[-1]) < 1e-2


# ----------------------------------------------------------------------------------------- adaptation
def _abstract(vx, dt, nom):
    """Encode the control-oriented plant x1' = x2, x2' = a11 x2 + da + b1 u in an observation:
    e_y = x1, e_psi = 0, v_y = x2, r = 0, rho = 0, so lookahead_states = (x1, x2) and a_nom = a11 x2."""

    def obs_of(x1, x2, t=0.0):
        o = np.zeros(N_OBS)
        o[Obs.T_S], o[Obs.DT_S], o[Obs.E_Y_M], o[Obs.VX_MPS] = t, dt, x1, vx
        o[Obs.VY_MPS], o[Obs.S_DOT_MPS] = x2, vx
        return o

    a11, b1, _ = nominal_a_b1_b2(obs_of(0.0, 1.0), nom)
    assert lookahead_states(obs_of(0.3, -0.2), nom) == pytest.approx((0.3, -0.2))
    return obs_of, a11, b1


def _lyapunov_gains(option):
    g = registry.get("afsmc-dob").gains["realistic"]
    return replace_gains(g, {"kappa_sigma_s": 0.0, "projection": 0.0, "freeze_on_saturation": 0.0,
                             "fuzzy_inputs": float(option)})


@pytest.mark.parametrize("option", [0, 1])
def test_adaptive_law_decreases_lyapunov_function(option):
    """True a = a_nom + da with da = 8 m/s^2 = theta*' xi for theta* = da (1, ..., 1) (sum xi = 1). Along the
    closed loop V = sigma^2/2 + gamma1/2 |theta* - theta|^2 (eq. 11) never increases, and theta' xi moves
    towards da (the printed eq. 20 sign would move it away, docs/model.md 3.7 #4)."""
    spec = registry.get("afsmc-dob")
    g = _lyapunov_gains(option)
    ga = gains_to_array(g)
    nom = nominal(dmax_rad=10.0)
    vx, dt, da = 20.0, 1e-4, 8.0
    obs_of, a11, b1 = _abstract(vx, dt, nom)
    x = np.array([0.3, 0.0])
    mem = spec.init_memory(ga, nom, obs_of(*x))
    diag = np.zeros(N_DIAG)
    th_star = np.full(25, da)
    n = int(round(1.0 / dt))
    v, sig, afz = np.empty(n), np.empty(n), np.empty(n)
    for k in range(n):
        th = mem[M.THETA:M.THETA + 25].copy()
        u = min(max(spec.step(obs_of(x[0], x[1], k * dt), nom, ga, mem, diag), -10.0), 10.0)
        sig[k], afz[k] = diag[Diag.SIGMA], diag[Diag.AUX]
        v[k] = 0.5 * sig[k] ** 2 + 0.5 * g.gamma1 * np.sum((th_star - th) ** 2)

        def f(y):
            return np.array([y[1], a11 * y[1] + da + b1 * u])

        q1 = f(x)
        q2 = f(x + 0.5 * dt * q1)
        q3 = f(x + 0.5 * dt * q2)
        q4 = f(x + dt * q3)
        x = x + dt / 6.0 * (q1 + 2.0 * q2 + 2.0 * q3 + q4)
    outside = np.abs(sig[:-1]) > 1e-4  # above the boundary-layer region (here: everywhere)
    assert outside.mean() > 0.9
    assert np.all(np.diff(v)[outside] <= 0.0)
    assert v[-1] < v[0] - 0.5 * sig[0] ** 2 * 0.9  # the sigma part is spent
    assert afz[0] == 0.0 and np.all(afz[1:] > 0.0) and afz[-1] > 0.05


@pytest.mark.parametrize("option", [0, 1])
def test_lyapunov_derivative_identity_at_sampled_states(option):
    """At random states, with the law's own rates theta_dot = (theta_new - theta)/Ts, p_dot likewise:
    V_dot = sigma sigma_dot - gamma1 (theta* - theta)' theta_dot = -sigma R(sigma) - sigma (c + l1) d_hat
    (d = 0, b = b_hat; docs/model.md 3.7 #3-#4), negative whenever d_hat = 0 and sigma != 0."""
    rng = np.random.default_rng(1)
    spec = registry.get("afsmc-dob")
    g = _lyapunov_gains(option)
    ga = gains_to_array(g)
    nom = nominal(dmax_rad=1e3)
    vx, dt = 20.0, 1e-4
    obs_of, a11, b1 = _abstract(vx, dt, nom)
    n_neg = 0
    for trial in range(200):
        x1, x2 = rng.uniform(-0.5, 0.5), rng.uniform(-1.5, 1.5)
        th_star = np.full(25, rng.uniform(-20, 20))
        th = rng.uniform(-20, 20, 25)
        d_hat = 0.0 if trial % 2 == 0 else rng.uniform(-0.2, 0.2)
        mem = np.zeros(len(spec.init_memory(ga, nom, obs_of(0.0, 0.0))))
        mem[M.P] = d_hat - g.l1_1ps * x1
        mem[M.THETA:M.THETA + 25] = th
        mem0 = mem.copy()
        diag = np.zeros(N_DIAG)
        u = spec.step(obs_of(x1, x2), nom, ga, mem, diag)
        sigma = diag[Diag.SIGMA]
        assert diag[Diag.D_HAT] == pytest.approx(d_hat, abs=1e-12)
        th_dot = (mem[M.THETA:M.THETA + 25] - th) / dt
        p_dot = (mem[M.P] - mem0[M.P]) / dt
        da_true = th_star[0]  # a = a_nom + da, da = theta*' xi
        x1_dot, x2_dot = x2, a11 * x2 + da_true + b1 * u
        sigma_dot = x2_dot + g.c_1ps * x1_dot + (p_dot + g.l1_1ps * x1_dot)
        v_dot = sigma * sigma_dot - g.gamma1 * np.dot(th_star - th, th_dot)
        r = reaching_term(sigma, g.k1_mps2, g.alpha, g.k2_mps2, g.eta, g.q)
        expected = -sigma * r - sigma * (g.c_1ps + g.l1_1ps) * d_hat
        assert v_dot == pytest.approx(expected, rel=1e-6, abs=1e-9)
        if d_hat == 0.0 and abs(sigma) > 1e-9:
            assert v_dot < 0.0
            n_neg += 1
    assert n_neg >= 90


def _afsmc_one_step(gains_over, x1=0.0, x2=0.0, theta=0.0, dmax=0.5, dt=1e-3):
    spec = registry.get("afsmc-dob")
    g = replace_gains(spec.gains["realistic"], gains_over)
    ga = gains_to_array(g)
    nom = nominal(dmax_rad=dmax)
    obs_of, _, _ = _abstract(20.0, dt, nom)
    mem = spec.init_memory(ga, nom, obs_of(x1, x2))
    mem[M.THETA:M.THETA + 25] = theta
    th0 = mem[M.THETA:M.THETA + 25].copy()
    diag = np.zeros(N_DIAG)
    u = spec.step(obs_of(x1, x2), nom, ga, mem, diag)
    return u, th0, mem[M.THETA:M.THETA + 25].copy(), diag, g


def test_sigma_modification_projection_and_freeze():
    # sigma = 0: only the leakage acts, theta <- theta (1 - Ts kappa/gamma1)
    _, th0, th1, diag, g = _afsmc_one_step({}, theta=1.0)
    assert diag[Diag.SIGMA] == 0.0
    np.testing.assert_allclose(th1, th0 * (1.0 - 1e-3 * g.kappa_sigma_s / g.gamma1), rtol=1e-14)
    # projection: |theta_i| <= theta_max
    _, _, th1, _, _ = _afsmc_one_step({"kappa_sigma_s": 0.0}, x1=1.0, theta=49.999, dmax=1e3)
    assert np.max(th1) == 50.0
    _, _, th1, _, _ = _afsmc_one_step({"kappa_sigma_s": 0.0, "projection": 0.0}, x1=1.0, theta=49.999,
                                      dmax=1e3)
    assert np.max(th1) > 50.0
    # saturated (delta << -delta_max) and sigma > 0: the update would raise theta' xi and push delta further
    # down, so it is frozen; with the freeze off it is applied
    u, th0, th1, diag, _ = _afsmc_one_step({}, x1=1.0)
    assert u < -0.5 and diag[Diag.SIGMA] > 0.0
    np.testing.assert_array_equal(th1, th0)
    _, th0, th1, _, _ = _afsmc_one_step({"freeze_on_saturation": 0.0}, x1=1.0)
    assert np.all(th1 > th0)
    # saturated the other way (delta >> +delta_max from a large negative theta) with sigma > 0: the update
    # unwinds, so it is applied
    u, th0, th1, diag, _ = _afsmc_one_step({"projection": 0.0}, x1=1.0, theta=-1000.0)
    assert u > 0.5 and diag[Diag.SIGMA] > 0.0
    assert np.all(th1 > th0)


def test_asmc_and_afsmc_coincide_while_theta_is_zero_and_gamma_is_huge():
    """theta(0) = 0 and no adaptation (gamma1 -> inf): AFSMC-DOB is ASMC-DOB (docs/model.md 3.5)."""
    g_f = replace_gains(registry.get("afsmc-dob").gains["realistic"], {"gamma1": 1e300})
    out_f, _ = run("afsmc-dob", gains=g_f, dt=1e-3, t_end=2.0, rho=0.02, x0=(0, 0, 0.3, 0))
    out_a, _ = run("asmc-dob", "realistic", dt=1e-3, t_end=2.0, rho=0.02, x0=(0, 0, 0.3, 0))
    np.testing.assert_allclose(out_f[:, 7], out_a[:, 7], rtol=1e-12, atol=1e-15)


def test_dob_fs_differs_from_dob_only_with_l2():
    """docs/model.md 3.7 #6: with l2 = 0 the observer choice has no effect; with l2 != 0 it does."""
    res = {}
    for l2 in (0.0, 0.2):
        for obsv in (0.0, 1.0):
            g = replace_gains(registry.get("afsmc-dob").gains["realistic"], {"l2": l2, "observer": obsv})
            out, _ = run("afsmc-dob", gains=g, dt=1e-3, t_end=3.0, rho=0.02, x0=(0, 0, 0.3, 0))
            res[l2, obsv] = out[:, 4]
    np.testing.assert_allclose(res[0.0, 0.0], res[0.0, 1.0], rtol=0, atol=1e-12)
    assert np.max(np.abs(res[0.2, 0.0] - res[0.2, 1.0])) > 1e-6


# ------------------------------------------------------------------------------------ shell and numba
def _obs(**kw):
    base = dict(t_s=0.0, dt_s=1e-3, e_y_m=0.2, e_psi_rad=0.02, kappa_1pm=0.01, vx_mps=20.0, vy_mps=0.1,
                r_radps=0.15)
    base.update(kw)
    return LateralObservation(**base)


@pytest.mark.parametrize("name", NAMES)
def test_reset_restores_initial_state(name):
    spec = registry.get(name)
    ctrl = LateralController(spec, spec.gains["realistic"], nominal())
    obs0 = _obs()
    ctrl.reset(obs0)
    mem0 = ctrl.mem.copy()
    first = ctrl.steer(obs0)
    if name.endswith("dob"):
        assert abs(ctrl.diag[Diag.D_HAT]) < 1e-15  # p(0) = -l x(0): d_hat(0) = 0 (Errata E8)
    for k in range(1, 200):
        ctrl.steer(_obs(t_s=k * 1e-3, e_y_m=0.2 + 1e-3 * k, r_radps=0.15 - 1e-4 * k))
    if len(mem0):
        assert not np.array_equal(ctrl.mem, mem0)
    ctrl.reset()
    np.testing.assert_array_equal(ctrl.mem, mem0)
    assert np.all(np.isnan(ctrl.diag))
    assert ctrl.steer(obs0) == first


@pytest.mark.parametrize("name", NAMES)
def test_compiled_step_matches_python_step(name):
    """Two independent short closed loops (1 ms, 0.3 s, rho = 0.02, e_y(0) = 0.3 m): numba vs py_func."""
    spec = registry.get(name)
    g = spec.gains["realistic"]
    ga = gains_to_array(g)
    nom = nominal()
    res = {}
    for label, step in (("jit", spec.step), ("py", spec.step.py_func)):
        x = np.array([0.0, 0.0, 0.3, 0.0])
        dt, vx, rho = 1e-3, 20.0, 0.02
        mem = spec.init_memory(ga, nom, obs_from_state(x, dt=dt, vx=vx, rho=rho))
        diag = np.full(N_DIAG, np.nan)
        cmds, sigmas = [], []
        delta = 0.0
        for k in range(300):
            obs = obs_from_state(x, t=k * dt, dt=dt, vx=vx, rho=rho, delta=delta)
            cmd = step(obs, nom, ga, mem, diag)
            cmds.append(cmd)
            sigmas.append(diag[Diag.SIGMA])
            delta = min(max(cmd, -0.5), 0.5)
            dx = np.zeros(4)

            def f(y):
                plant_rhs(y, delta, PLANT_NOM, vx, rho, 0.0, dx)
                return dx.copy()

            q1 = f(x)
            q2 = f(x + 0.5 * dt * q1)
            q3 = f(x + 0.5 * dt * q2)
            q4 = f(x + dt * q3)
            x = x + dt / 6.0 * (q1 + 2.0 * q2 + 2.0 * q3 + q4)
        res[label] = (np.array(cmds), np.array(sigmas), mem.copy(), diag.copy())
    for a, b in zip(res["jit"], res["py"]):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)


def test_step_allocates_nothing_per_call():
    """NRT allocation counts of a compiled closed loop do not grow with the number of steps: the laws run
    inside a numba kernel without allocating (the fixed count is the loop's own work arrays)."""
    from numba.core.runtime import _nrt_python, rtsys

    was_on = _nrt_python.memsys_stats_enabled()
    _nrt_python.memsys_enable_stats()
    try:
        for name in NAMES:
            counts = []
            for n in (10, 3000):
                s0 = rtsys.get_allocation_stats()
                run(name, "paper", dt=1e-5, t_end=n * 1e-5)
                s1 = rtsys.get_allocation_stats()
                counts.append((s1.alloc - s0.alloc, s1.mi_alloc - s0.mi_alloc))
            assert counts[0] == counts[1], (name, counts)
            assert registry.get(name).step.nopython_signatures, name
    finally:
        if not was_on:
            _nrt_python.memsys_disable_stats()
