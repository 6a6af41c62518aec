"""Unit tests of the fuzzy basis functions (eq. 3) and the disturbance observer (eq. 2). No SUMO."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.fuzzy import (
    FUZZY_INPUT_BETA_R,
    FUZZY_INPUT_X1X2,
    N_RULES,
    N_SETS,
    fuzzy_basis,
    fuzzy_inputs,
    fuzzy_partition,
)
from controllers.observers import dob_estimate, dob_initial_state, dob_p_dot, dob_update

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)


# ----------------------------------------------------------------------------------------------- fuzzy
def _xi(z1, z2, option, off=0, n=N_RULES):
    r1, w1, r2, w2 = fuzzy_partition(option)
    out = np.full(n + off + 3, -7.0)
    den = fuzzy_basis(z1, z2, r1, w1, r2, w2, out, off)
    return out, den


@settings(max_examples=300, deadline=None)
@given(z1=finite, z2=finite, option=st.sampled_from([FUZZY_INPUT_X1X2, FUZZY_INPUT_BETA_R]),
       off=st.integers(0, 5))
def test_fuzzy_basis_partition_of_unity(z1, z2, option, off):
    out, den = _xi(z1, z2, option, off)
    xi = out[off:off + N_RULES]
    assert den > 0.0
    assert np.all(xi >= 0.0) and np.all(xi <= 1.0)
    assert abs(xi.sum() - 1.0) < 1e-12
    # nothing written outside the segment
    assert np.all(out[:off] == -7.0) and np.all(out[off + N_RULES:] == -7.0)


@settings(max_examples=100, deadline=None)
@given(z1=finite, z2=finite, option=st.sampled_from([0, 1]))
def test_fuzzy_basis_matches_direct_product_formula(z1, z2, option):
    """The separable 10-exponential evaluation equals eq. (3) written rule by rule."""
    r1, w1, r2, w2 = fuzzy_partition(option)
    c1 = -r1 + np.arange(N_SETS) * r1 / 2
    c2 = -r2 + np.arange(N_SETS) * r2 / 2
    y1, y2 = np.clip(z1, -r1, r1), np.clip(z2, -r2, r2)
    num = np.array([math.exp(-0.5 * ((y1 - c1[i]) / w1) ** 2) * math.exp(-0.5 * ((y2 - c2[j]) / w2) ** 2)
                    for i in range(N_SETS) for j in range(N_SETS)])
    out, _ = _xi(z1, z2, option)
    np.testing.assert_allclose(out[:N_RULES], num / num.sum(), rtol=1e-12, atol=1e-15)


def test_fuzzy_partition_is_model_md_3_5():
    assert fuzzy_partition(FUZZY_INPUT_X1X2) == (0.4, 0.2, 1.0, 0.5)
    assert fuzzy_partition(FUZZY_INPUT_BETA_R) == (0.08, 0.04, 0.8, 0.4)
    # the basis peaks on the rule whose centres are the input
    for option in (0, 1):
        r1, _, r2, _ = fuzzy_partition(option)
        for i in range(N_SETS):
            for j in range(N_SETS):
                out, _ = _xi(-r1 + i * r1 / 2, -r2 + j * r2 / 2, option)
                assert int(np.argmax(out[:N_RULES])) == N_SETS * i + j


def test_fuzzy_inputs_are_clipped_to_outer_centres():
    a, _ = _xi(0.4, 1.0, 0)
    b, _ = _xi(40.0, 1e3, 0)
    np.testing.assert_array_equal(a[:N_RULES], b[:N_RULES])
    obs = np.zeros(13)
    obs[6], obs[8], obs[9] = 20.0, 0.4, 0.3  # vx, vy, r
    assert fuzzy_inputs(1, 0.1, 0.2, obs) == pytest.approx((0.02, 0.3))
    assert fuzzy_inputs(0, 0.1, 0.2, obs) == (0.1, 0.2)


# ----------------------------------------------------------------------------------------------- DOB
def _plant_rhs(x, t, d, b, u_amp):
    """Control-oriented plant x1' = x2 + d, x2' = a + b u; a = -x1 - 2 x2, u = u_amp sin(2 t)."""
    u = u_amp * math.sin(2.0 * t)
    return np.array([x[1] + d, -x[0] - 2.0 * x[1] + b * u]), u


def _run_dob(d, l1, l2, a_bias, b_obs, t_end=2.0, dt=1e-4, x0=(0.3, -0.2), p0=None):
    """Plant by RK4, DOB by forward Euler at the same dt. Returns t, d_hat arrays."""
    b = 518.0
    x = np.array(x0, float)
    p = dob_initial_state(x[0], x[1], l1, l2) if p0 is None else p0
    n = int(round(t_end / dt))
    ts, dh = np.empty(n), np.empty(n)
    for k in range(n):
        t = k * dt
        ts[k] = t
        dh[k] = dob_estimate(p, x[0], x[1], l1, l2)
        _, u = _plant_rhs(x, t, d, b, 0.01)
        a_obs = -x[0] - 2.0 * x[1] - a_bias  # the observer's model of a (true a minus a_bias)
        p = dob_update(p, x[0], x[1], a_obs, b_obs, u, l1, l2, dt)
        k1, _ = _plant_rhs(x, t, d, b, 0.01)
        k2, _ = _plant_rhs(x + 0.5 * dt * k1, t + 0.5 * dt, d, b, 0.01)
        k3, _ = _plant_rhs(x + 0.5 * dt * k2, t + 0.5 * dt, d, b, 0.01)
        k4, _ = _plant_rhs(x + dt * k3, t + dt, d, b, 0.01)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ts, dh


def test_dob_is_first_order_filter_of_constant_d():
    """l = [l1, 0]: d_hat(t) = d (1 - exp(-l1 t)) whatever the model error in a and b (docs/model.md 3.3)."""
    d, l1 = 0.7, 6.0
    t, dh = _run_dob(d, l1, 0.0, a_bias=3.0, b_obs=400.0)  # a and b deliberately wrong
    ref = d * (1.0 - np.exp(-l1 * t))
    assert dh[0] == 0.0
    assert np.max(np.abs(dh - ref)) < 2e-3 * d
    # and the a/b model does not matter at all with l2 = 0 (fuzzy estimate has no effect, 3.7 #6)
    _, dh2 = _run_dob(d, l1, 0.0, a_bias=0.0, b_obs=518.0)
    np.testing.assert_allclose(dh, dh2, rtol=0, atol=1e-12)


def test_dob_rate_scales_with_l1():
    d = -1.0
    for l1 in (3.0, 12.0):
        t, dh = _run_dob(d, l1, 0.0, a_bias=0.0, b_obs=518.0, t_end=1.0)
        k = int(round((1.0 / l1) / 1e-4))  # one time constant
        assert dh[k] == pytest.approx(d * (1.0 - math.exp(-1.0)), rel=2e-3)


def test_dob_with_l2_leaks_model_error():
    """l2 != 0: d_hat -> d + (l2/l1) (a - a_obs) (docs/model.md 3.3)."""
    d, l1, l2, bias = 0.5, 6.0, 0.2, 1.5
    _, dh = _run_dob(d, l1, l2, a_bias=bias, b_obs=518.0, t_end=3.0)
    assert dh[-1] == pytest.approx(d + l2 / l1 * bias, rel=2e-3)
    _, dh0 = _run_dob(d, l1, l2, a_bias=0.0, b_obs=518.0, t_end=3.0)
    assert dh0[-1] == pytest.approx(d, rel=2e-3)


def test_dob_initial_condition_matters():
    """p(0) = -l x(0) gives d_hat(0) = 0; p(0) = 0 would give d_hat(0) = l1 x1(0) + l2 x2(0) (Errata E8)."""
    x1, x2, l1, l2 = 0.3, -0.2, 6.0, 0.1
    p0 = dob_initial_state(x1, x2, l1, l2)
    assert abs(dob_estimate(p0, x1, x2, l1, l2)) < 1e-15
    assert dob_estimate(0.0, x1, x2, l1, l2) == pytest.approx(l1 * x1 + l2 * x2)
    _, dh = _run_dob(0.0, l1, 0.0, 0.0, 518.0, t_end=0.5, p0=0.0)
    assert dh[0] == pytest.approx(6.0 * 0.3)


def test_dob_p_dot_is_eq_2():
    """Golden value of eq. (2) written with vectors: -l g2 p - l (g2 (l x) + f + g1 u)."""
    p, x1, x2, f2, bh, u, l1, l2 = 0.1, 0.2, -0.3, 4.0, 500.0, 0.01, 6.0, 0.5
    lv, g2, x = np.array([l1, l2]), np.array([1.0, 0.0]), np.array([x1, x2])
    f, g1 = np.array([x2, f2]), np.array([0.0, bh])
    ref = -(lv @ g2) * p - lv @ (g2 * (lv @ x) + f + g1 * u)
    assert dob_p_dot(p, x1, x2, f2, bh, u, l1, l2) == pytest.approx(ref, rel=1e-14)
