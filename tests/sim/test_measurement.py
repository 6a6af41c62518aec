"""Measurement realism and effort statistics of the kernel: sensor noise, measurement delay, the
feed-forward part of the steering, and the chattering statistics (offline runs on analytic paths)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numba import njit

from controllers.base import ControllerSpec, Obs
from controllers.blocks import input_gain_b1
from sumo_bridge.runner import prepare
from sumo_bridge.sim.loop import NullBackend, run_episode
from sumo_bridge.sim.results import Col
from sumo_bridge.sim.scenario import Scenario
from vehiclemodel.params import VehicleParams
from vehiclemodel.path import PathCol, circle_path

NOISE = dict(noise_e_y_m=0.02, noise_e_psi_rad=0.002, noise_r_radps=0.003, noise_v_y_mps=0.05,
             noise_v_x_mps=0.05)


def _run(duration_s=10.0, **kw):
    kw = {"controller": "st-smc", "traffic": 0, "duration_s": duration_s, **kw}
    sc = Scenario(**kw)
    setup = prepare(sc, path=circle_path(80.0, 600.0).with_column(PathCol.VREF_MPS, 15.0))
    return run_episode(setup, NullBackend())


# st-smc with the paper's scaled gains (c = 5 1/s), whose command is smooth without noise (the realistic
# default, the fair comparison's tuned gains, reverses its command 155 times a second here without noise)
SMOOTH_ST = {"gains": (("c_1ps", 5.0), ("alpha1", 2.0), ("alpha2", 8.0))}


def test_noise_is_seeded_and_raises_the_steering_rate():
    rows0, s0 = _run(**SMOOTH_ST)
    rows1, s1 = _run(**NOISE, **SMOOTH_ST)
    rows1b, _ = _run(**NOISE, **SMOOTH_ST)
    rows2, _ = _run(seed=7, **NOISE, **SMOOTH_ST)
    assert np.array_equal(rows1, rows1b, equal_nan=True)  # same seed: the same draws
    assert not np.array_equal(rows1, rows2, equal_nan=True)  # another seed: other draws
    assert s1.rms_delta_rate_radps > 5 * s0.rms_delta_rate_radps
    assert s1.cmd_reversals_per_s > 5 * s0.cmd_reversals_per_s
    assert s1.completed and s0.completed


@njit(cache=False)
def _probe_step(obs, nom, gains, mem, diag):
    """Steers by the time stamp it is shown [1e-3 rad per s], so the logged command reveals the delay."""
    return 1e-3 * obs[Obs.T_S]


@pytest.mark.slow
@pytest.mark.parametrize("delay", [0, 1, 7])
def test_the_law_sees_the_measurement_of_delay_periods_ago(delay):
    sc = Scenario(controller="stanley", traffic=0, duration_s=0.2, delay_periods=delay, config="realistic")
    setup = prepare(sc, path=circle_path(80.0, 200.0).with_column(PathCol.VREF_MPS, 10.0))
    probe = ControllerSpec(name="probe", summary="", step=_probe_step, gains=setup.spec.gains)
    rows, summ = run_episode(dataclasses.replace(setup, spec=probe), NullBackend())
    dt = sc.resolved_dt_control_s
    t_last = rows[1:, Col.T_S] - dt  # the last control period of each SUMO step
    seen = np.maximum(t_last - delay * dt, 0.0)  # before the first delay periods: the first measurement
    np.testing.assert_allclose(rows[1:, Col.DELTA_CMD_RAD], 1e-3 * seen, rtol=0, atol=1e-15)


def test_feedforward_is_the_road_demand_and_feedback_effort_is_small_on_a_linear_plant():
    """On a steady circle with the linear tyre at the nominal parameters, the steady-state steering is
    exactly kappa (L + K_v v^2), so what the feedback adds is a small fraction of it."""
    rows, s = _run(duration_s=20.0, tyre="linear")
    late = rows[:, Col.T_S] > 10.0
    ff = rows[late, Col.DELTA_FF_RAD]
    np.testing.assert_allclose(rows[late, Col.DELTA_RAD], ff, rtol=0.02)
    # over the whole run (the first 0.05 s ramp the steering up from 0) the feedback is a tenth of it
    assert s.rms_delta_fb_rad < 0.1 * float(np.sqrt(np.mean(rows[:, Col.DELTA_RAD] ** 2)))


def test_sign_smc_chatters_at_the_control_rate_with_2k_over_b1():
    """Conventional SMC with sign (paper configuration, 10 us): the applied command reverses about every
    period and its peak-to-peak within a SUMO step is 2 k / b1 (docs/model.md 5.3: +-k/b1 = +-0.0058 rad)."""
    rows, s = _run(duration_s=1.0, controller="smc", config="paper", tyre="linear")
    v = VehicleParams()
    b1 = input_gain_b1(v.mass_kg, v.yaw_inertia_kgm2, v.lf_m, v.cf_n_per_rad, 5.0)
    rate = 1.0 / Scenario(config="paper").resolved_dt_control_s
    assert s.cmd_reversals_per_s > 0.2 * rate
    env = rows[1:, Col.DELTA_CMD_MAX_RAD] - rows[1:, Col.DELTA_CMD_MIN_RAD]
    sliding = rows[1:, Col.T_S] > 0.5  # after the reaching phase (sigma(0) = -0.9 m/s, k = 3 m/s^2)
    assert np.median(env[sliding]) == pytest.approx(2 * 3.0 / b1, rel=0.05)
    assert s.mean_cmd_p2p_rad == pytest.approx(float(np.mean(env)), rel=1e-9)  # the summary's mean
    _, s_sat = _run(duration_s=1.0, controller="smc-sat", config="paper", tyre="linear")
    assert s_sat.mean_cmd_p2p_rad < 0.05 * s.mean_cmd_p2p_rad


def test_a_control_rate_trace_changes_nothing_and_shows_the_sign_law_switching():
    """The trace window runs the same periods one kernel call at a time: the time series and the summary
    are bit-identical to a run without it, and the trace holds every control period of the window."""
    from sumo_bridge.sim.loop import run_episode as run

    kw = dict(controller="smc", config="paper", tyre="linear", duration_s=1.0)
    rows0, s0 = _run(**kw)
    sc = Scenario(traffic=0, trace_start_s=0.6, trace_duration_s=0.01, **kw)
    setup = prepare(sc, path=circle_path(80.0, 600.0).with_column(PathCol.VREF_MPS, 15.0))
    trace: list = []
    rows1, s1 = run(setup, NullBackend(), trace=trace)
    assert np.array_equal(rows0, rows1, equal_nan=True)
    assert {k: v for k, v in s0.as_dict().items() if not k.startswith("wall")} == \
        {k: v for k, v in s1.as_dict().items() if not k.startswith("wall")}
    tr = np.array(trace)
    dt = sc.resolved_dt_control_s
    assert len(tr) == round(0.01 / dt)  # every period of the window
    np.testing.assert_allclose(np.diff(tr[:, 0]), dt, rtol=1e-6)
    jumps = np.abs(np.diff(tr[:, 1]))
    v = VehicleParams()
    b1 = input_gain_b1(v.mass_kg, v.yaw_inertia_kgm2, v.lf_m, v.cf_n_per_rad, 5.0)
    assert np.median(jumps) == pytest.approx(2 * 3.0 / b1, rel=0.05)  # it switches every period by 2k/b1
