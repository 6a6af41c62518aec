"""The MPC in the loop (sim/planning.py and the split kernel calls of sim/loop.py), offline: it plans at
its own rate, what it plans from is what the law sees, failures never stop a run, and its counts are in
the summary."""

import dataclasses
import math

import numpy as np
import pytest
from numba import njit

import controllers.mpc_qp as mpc_qp
from controllers.base import N_OBS, ControllerSpec
from controllers.mpc import MPCGains
from sumo_bridge.runner import prepare
from sumo_bridge.sim import loop as loop_mod
from sumo_bridge.sim.loop import NullBackend, run_episode
from sumo_bridge.sim.results import RUNS_METRICS, SUMMARY_METRICS, Col
from sumo_bridge.sim.scenario import Scenario
from vehiclemodel.params import TYRE_MODELS
from vehiclemodel.path import PathCol, circle_path


def _circle(v_mps=20.0, radius_m=200.0, length_m=1500.0):
    return circle_path(radius_m, length_m).with_column(PathCol.VREF_MPS, v_mps)


def test_mpc_converges_on_a_curve_and_reports_its_solves():
    """R = 200 m at 20 m/s from 0.3 m off, realistic actuator, linear tyre: the look-ahead error settles
    to below a millimetre; one solve every 50 ms (200 in 10 s), none failed."""
    sc = Scenario(controller="mpc", duration_s=10.0, traffic=0, tyre="linear", e_y0_m=0.3)
    rows, s = run_episode(prepare(sc, path=_circle()), NullBackend())
    assert s.completed, s
    late = rows[:, Col.T_S] > 6.0
    assert np.abs(rows[late, Col.Y_L_M]).max() < 1e-3
    assert np.abs(rows[:, Col.DELTA_RAD]).max() <= 0.5
    assert s.mpc_solves == 200 and s.mpc_failures == 0
    assert 0 < s.mpc_solve_median_s <= s.mpc_solve_p99_s < 1.0


def test_planner_counts_are_summary_fields_and_wall_times_stay_out_of_runs_csv():
    for k in ("mpc_solves", "mpc_failures", "mpc_solve_median_s", "mpc_solve_p99_s"):
        assert k in SUMMARY_METRICS
    assert "mpc_failures" in RUNS_METRICS and "mpc_solves" in RUNS_METRICS
    assert "mpc_solve_median_s" not in RUNS_METRICS and "mpc_solve_p99_s" not in RUNS_METRICS
    sc = Scenario(controller="lqr", duration_s=0.1, traffic=0)
    s = run_episode(prepare(sc, path=_circle()), NullBackend())[1]
    assert s.mpc_solves == 0 and math.isnan(s.mpc_solve_median_s)  # a law without a planner


@pytest.mark.parametrize("config", ["paper", "realistic"])
def test_mpc_runs_in_both_configurations_with_every_tyre(config):
    dur = 0.05 if config == "paper" else 2.0
    for tyre in TYRE_MODELS:
        sc = Scenario(controller="mpc", config=config, duration_s=dur, traffic=0, tyre=tyre, e_y0_m=0.1)
        s = run_episode(prepare(sc, path=_circle()), NullBackend())[1]
        assert s.completed and s.mpc_failures == 0, (config, tyre, s)
        assert s.mpc_solves == math.ceil(dur / MPCGains().dt_mpc_s - 1e-9), (config, tyre)  # from the first period on


def test_mpc_runs_are_deterministic_with_noise_and_delay():
    sc = Scenario(controller="mpc", duration_s=3.0, traffic=0, e_y0_m=0.2, noise_e_y_m=0.02, noise_r_radps=0.003,
                  delay_periods=3, seed=4)
    a = run_episode(prepare(sc, path=_circle()), NullBackend())[0]
    b = run_episode(prepare(sc, path=_circle()), NullBackend())[0]
    assert a.tobytes() == b.tobytes()


def test_failed_solves_fall_back_to_the_last_plan_and_never_stop_the_run(monkeypatch):
    """Every third solve fails (as at max iterations): the run completes, the failures are counted, and
    the last feasible plan keeps the car on the curve (the tracking barely changes)."""
    sc = Scenario(controller="mpc", duration_s=6.0, traffic=0, tyre="linear", e_y0_m=0.3)
    ref = run_episode(prepare(sc, path=_circle()), NullBackend())[1]
    solve = mpc_qp.LTVProblem.solve
    calls = {"n": 0}

    def flaky(self, *a, **k):
        calls["n"] += 1
        if calls["n"] % 3 == 0:
            return False, None, None
        return solve(self, *a, **k)

    monkeypatch.setattr(mpc_qp.LTVProblem, "solve", flaky)
    s = run_episode(prepare(sc, path=_circle()), NullBackend())[1]
    assert s.completed, s
    assert s.mpc_solves == 120 and s.mpc_failures == 40  # one solve per 50 ms
    assert s.max_abs_y_l_m == pytest.approx(ref.max_abs_y_l_m, rel=0.05)
    assert s.rms_y_l_m < 2.0 * ref.rms_y_l_m

    monkeypatch.setattr(mpc_qp.LTVProblem, "solve", lambda self, *a, **k: (False, None, None))
    s = run_episode(prepare(dataclasses.replace(sc, duration_s=0.5), path=_circle()), NullBackend())[1]
    assert s.completed and s.mpc_failures == s.mpc_solves == 10  # no plan ever: the angle is held


# ------------------------------------------------------------------------------- the planner's input
@njit(cache=False)
def _probe_step(obs, nom, gains, mem, diag):
    """Copies the observation it sees into its memory when the planner asked (mem[0] = 1), and steers 0."""
    if mem[0] > 0.5:
        for q in range(obs.shape[0]):
            mem[1 + q] = obs[q]
        mem[0] = 0.0
    return 0.0


class _ProbePlanner:
    period_s = 0.007  # 7 periods: plans fall inside SUMO steps too

    def __init__(self):
        self.seen = []
        self.stats = type("S", (), {"summary": staticmethod(lambda: {"mpc_solves": 0})})()

    def plan(self, obs, mem):
        if mem[0] == 0.0 and len(self.seen):  # the law copied what it saw at the last plan's period
            self.seen[-1] = (self.seen[-1][0], mem[1:].copy())
        self.seen.append((obs.copy(), None))
        mem[0] = 1.0
        return True


@pytest.mark.slow
def test_the_planner_sees_what_the_law_sees(monkeypatch):
    """With sensor noise and a measurement delay, the observation the loop hands the planner at a plan's
    period is, to the bit, the one the kernel hands the law at that period."""
    probe = _ProbePlanner()
    spec = ControllerSpec(name="probe", summary="", step=_probe_step, gains={"realistic": None},
                          init_memory=lambda g, n, o: np.zeros(1 + N_OBS), in_paper=False,
                          planner=lambda *a: probe)
    sc = Scenario(controller="lqr", duration_s=0.3, traffic=0, e_y0_m=0.2, noise_e_y_m=0.02, noise_v_y_mps=0.02,
                  noise_r_radps=0.003, delay_periods=2, seed=9)
    setup = dataclasses.replace(prepare(sc, path=_circle()), spec=spec, gains_arr=np.zeros(0))
    run_episode(setup, NullBackend())
    pairs = [(a, b) for a, b in probe.seen if b is not None]
    assert len(pairs) >= 40
    for planner_obs, law_obs in pairs:
        assert planner_obs.tobytes() == law_obs.tobytes()
    assert len({p[0].tobytes() for p in pairs}) == len(pairs)  # a fresh observation at each plan


def test_loop_module_names_the_planner_hook():
    assert "planner" in loop_mod.__doc__
