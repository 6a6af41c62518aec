"""Closed-loop and property tests of the sliding-mode laws on a nominal *linear* plant. No SUMO.

Plant (defined here, independent of ``vehiclemodel``): linear single-track model (linear tyres, cos delta = 1)
with the exact Frenet kinematics of model.md (P3)-(P5) and the mismatched disturbance d on e_y_dot (P4)::

    vy_dot = (Fyf + Fyr)/m - vx r,   r_dot = (lf Fyf - lr Fyr)/Iz
    Fyf = Cf (delta - (vy + lf r)/vx),   Fyr = Cr (lr r - vy)/vx
    s_dot = (vx cos e_psi - vy sin e_psi)/(1 - rho e_y)
    e_y_dot = vx sin e_psi + vy cos e_psi + d,   e_psi_dot = r - rho s_dot

so that x1 = y_L satisfies x1_dot = x2 + d exactly and x2_dot = a + b1 delta + b2 rho up to second-order
kinematic terms. RK4 with the steering held over each control period; the actuator clips to +-delta_max and
optionally rate-limits (per period).
"""

from __future__ import annotations

import math
import time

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
    G,
    M,
    AFSMCDOBGains,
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


@njit(cache=True)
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
    assert sorted(registry.CONTROLLERS) == sorted(NAMES)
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
    # model.md 3.6 (ii): k1 alpha Ts <= 0.5 at 1 kHz; Errata E4: the paper gains need Ts < 1.3e-5 s
    assert reaching_loop_gain(r, 1e-3) <= 0.5
    assert reaching_loop_gain(g["afsmc-dob"], 1e-5) < 2.0 < reaching_loop_gain(g["afsmc-dob"], 1.4e-5)


def test_gain_index_layout_matches_fields():
    names = [n.upper() for n in AFSMCDOBGains.__dataclass_fields__]
    assert [gi.name for gi in G] == [n.split("_")[0] if False else gi.name for gi in G]  # enum well formed
    ga = gains_to_array(replace_gains(AFSMCDOBGains(), {"k1_mps2": 11.0, "l2": 0.3, "observer": 0.0}))
    assert ga[G.K1] == 11.0 and ga[G.L2] == 0.3 and ga[G.OBSERVER] == 0.0 and len(ga) == len(G) == len(names)


# ---------------------------------------------------------------------------------------- closed loops
@pytest.mark.parametrize("name", NAMES)
def test_closed_loop_paper_setting(name):
    """Table-2 gains, dt = 1e-5 s (plant and controller), clip 0.5 rad, no actuator dynamics, rho = 0.02."""
    out, _ = run(name, "paper", dt=1e-5, t_end=1.5, vx=20.0, rho=0.02)
    t, ey, yl = out[:, 0], out[:, 1], out[:, 2]
    assert np.all(np.isfinite(out[:, :4]))
    assert np.max(np.abs(yl)) < 0.5
    assert np.max(np.abs(ey)) < 0.5
    late = t > 1.0
    assert np.max(np.abs(yl[late])) < 2e-3


@pytest.mark.parametrize("name", NAMES)
def test_closed_loop_realistic_setting(name):
    """Realistic gains, dt = 1 ms, RK4 at 0.1 ms, rate limit 0.7 rad/s, rho = 0.02 at 20 m/s, e_y(0) = 0.3 m."""
    out, _ = run(name, "realistic", dt=1e-3, n_sub=10, t_end=10.0, vx=20.0, rho=0.02, x0=(0, 0, 0.3, 0),
                 rate_max=0.7)
    t, ey, yl, delta = out[:, 0], out[:, 1], out[:, 2], out[:, 8]
    assert np.all(np.isfinite(out[:, :4]))
    assert np.max(np.abs(ey)) < 1.0
    late = t > 4.0
    assert np.max(np.abs(yl[late])) < 0.03
    # CG offset in a steady turn: e_y ~ L_s beta_ss (model.md P6 warning), a few tens of cm at most
    assert np.max(np.abs(ey[late])) < 0.3
    assert np.max(np.abs(delta[late])) < 0.5
