"""Offline runs in compiled stretches (sim/episode.py): the per-step loop's rows and summary, bit for bit;
the cost bound that stops a run, and the running lower bounds it is checked with (sim/bounds.py)."""

import dataclasses
import math

import numpy as np
import pytest

from controllers.registry import CONTROLLERS
from sumo_bridge.runner import prepare
from sumo_bridge.sim import loop
from sumo_bridge.sim.bounds import BOUNDED_METRICS, CHECK_EVERY_STEPS
from sumo_bridge.sim.loop import NullBackend, compiled_path, run_episode
from sumo_bridge.sim.model_side import ModelSide
from sumo_bridge.sim.scenario import Scenario
from vehiclemodel.path import PathCol, circle_path

NOT_TIMED = ("wall_s", "wall_loop_s", "mpc_solve_median_s", "mpc_solve_p99_s")


def _path():
    return circle_path(80.0, 3000.0).with_column(PathCol.VREF_MPS, 15.0)


def _both(sc, monkeypatch, path=None):
    setup = prepare(sc, path=path or _path())
    planner = ModelSide(setup).planner
    assert compiled_path(setup, NullBackend(), False, 0, planner)
    rows_c, summ_c = run_episode(setup, NullBackend())
    monkeypatch.setenv(loop.LOOP_ENV, "per-step")
    assert not compiled_path(setup, NullBackend(), False, 0, planner)
    rows_p, summ_p = run_episode(setup, NullBackend())
    monkeypatch.delenv(loop.LOOP_ENV)
    return (rows_c, summ_c), (rows_p, summ_p)


def _same(a, b):
    (rows_a, s_a), (rows_b, s_b) = a, b
    assert rows_a.shape == rows_b.shape
    assert np.array_equal(rows_a, rows_b, equal_nan=True)
    da = {k: v for k, v in s_a.as_dict().items() if k not in NOT_TIMED}
    db = {k: v for k, v in s_b.as_dict().items() if k not in NOT_TIMED}
    assert da.keys() == db.keys()
    for k in da:
        assert da[k] == db[k] or (da[k] != da[k] and db[k] != db[k]), k


@pytest.mark.parametrize("law", list(CONTROLLERS))
def test_compiled_stretches_give_the_per_step_rows_for_every_law(law, monkeypatch):
    """2.55 s (255 SUMO steps: two full stretches and a part) from an offset, with sensor noise and a
    measurement delay, realistic configuration. The MPC's planner plans every 50 ms (five SUMO steps):
    its stretches end where it plans, and its plans see what the per-step loop's see."""
    sc = Scenario(controller=law, traffic=0, duration_s=2.55, e_y0_m=0.3, noise_e_y_m=0.01, noise_r_radps=0.002,
                  delay_periods=3)
    a, b = _both(sc, monkeypatch)
    _same(a, b)
    assert a[1].completed and a[0].shape[0] == 256


def test_compiled_stretches_stop_where_the_per_step_loop_does(monkeypatch):
    """A run that leaves the road mid-stretch: the same last row, status and failure time."""
    sc = Scenario(controller="stanley", traffic=0, duration_s=5.0, max_e_y_m=0.5, disturbance="sine",
                  d_amp_mps=3.0, d_t0_s=0.0, d_period_s=8.0)
    a, b = _both(sc, monkeypatch)
    _same(a, b)
    assert a[1].end_reason == "left_road" and 0 < a[1].t_end_s < 5.0


def test_the_paper_configuration_in_stretches(monkeypatch):
    sc = Scenario(controller="asmc-dob", config="paper", traffic=0, duration_s=0.35, e_y0_m=0.02)
    a, b = _both(sc, monkeypatch)
    _same(a, b)


def test_a_planner_off_the_sumo_steps_keeps_the_per_step_path():
    """A planner whose period is not a whole number of SUMO steps (the MPC at 15 ms), a planner attached
    to a plain law that the loop has no RunPlanner for, and a trace window take the per-step loop; the
    MPC at its default 50 ms takes the stretches."""
    mpc = prepare(Scenario(controller="mpc", traffic=0, duration_s=0.1), path=_path())
    ep = ModelSide(mpc)
    assert mpc.spec.planner is not None and compiled_path(mpc, NullBackend(), False, 0, ep.planner)
    assert not compiled_path(mpc, NullBackend(), False)  # no planner handed over: cannot tell
    odd = prepare(Scenario(controller="mpc", traffic=0, duration_s=0.1, gains={"dt_mpc_s": 0.015}), path=_path())
    assert not compiled_path(odd, NullBackend(), False, 0, ModelSide(odd).planner)
    sc = Scenario(controller="stanley", traffic=0, duration_s=0.1)
    setup = prepare(sc, path=_path())
    planned = dataclasses.replace(setup, spec=dataclasses.replace(setup.spec))
    object.__setattr__(planned.spec, "planner", lambda *a: None)
    assert not compiled_path(planned, NullBackend(), False)
    assert not compiled_path(setup, NullBackend(), True)  # a trace window


def test_an_mpc_off_the_sumo_steps_gives_the_same_rows_per_step(monkeypatch):
    """The MPC at 15 ms, whose plans fall inside SUMO steps: per-step either way (the environment switch
    changes nothing)."""
    sc = Scenario(controller="mpc", traffic=0, duration_s=0.6, e_y0_m=0.2, gains={"dt_mpc_s": 0.015})
    setup = prepare(sc, path=_path())
    a = run_episode(setup, NullBackend())
    monkeypatch.setenv(loop.LOOP_ENV, "per-step")
    b = run_episode(setup, NullBackend())
    _same(a, b)
    assert a[1].mpc_solves == 40


class _Above:
    """Stops a run once the lower bound of one metric exceeds ``limit`` (and records what it was given)."""

    def __init__(self, metric, limit):
        self.metric, self.limit, self.seen = metric, limit, []

    def hopeless(self, lower):
        self.seen.append(dict(lower))
        return lower[self.metric] > self.limit


@pytest.mark.parametrize("per_step", [False, True])
def test_a_cost_bound_stops_a_run_with_its_lower_bounds_in_the_summary(per_step, monkeypatch):
    if per_step:
        monkeypatch.setenv(loop.LOOP_ENV, "per-step")
    sc = Scenario(controller="stanley", traffic=0, duration_s=20.0, e_y0_m=0.5)
    setup = prepare(sc, path=_path())
    _rows, full = run_episode(setup, NullBackend())
    limit = 0.5 * full.rms_y_l_m
    bound = _Above("rms_y_l_m", limit)
    rows, summ = run_episode(setup, NullBackend(), bound=bound)
    assert summ.end_reason == "stopped" and not summ.completed
    assert summ.rms_y_l_m > limit and summ.rms_y_l_m == bound.seen[-1]["rms_y_l_m"]
    assert len(bound.seen) * CHECK_EVERY_STEPS == rows.shape[0] - 1  # checked every second, stopped at once
    assert summ.t_end_s < 20.0 and math.isnan(summ.mean_cmd_p2p_rad)
    for m in BOUNDED_METRICS:  # every lower bound is below the full run's value
        assert getattr(summ, m) <= getattr(full, m) * (1 + 1e-12) + 1e-300, m


def test_running_lower_bounds_never_exceed_the_final_metrics():
    """At every check of a run that completes, fails or ends its route, each bound is below the summary's
    final value (bounds.py: sums, maxima and counts only grow)."""
    for sc in (Scenario(controller="afsmc-dob", traffic=0, duration_s=12.0, e_y0_m=0.4, noise_e_y_m=0.02),
               Scenario(controller="stanley", traffic=0, duration_s=8.0, max_e_y_m=0.5, disturbance="sine",
                        d_amp_mps=1.0, d_t0_s=0.0, d_period_s=8.0)):  # leaves the road at 1.9 s
        bound = _Above("rms_y_l_m", math.inf)
        _rows, summ = run_episode(prepare(sc, path=_path()), NullBackend(), bound=bound)
        assert bound.seen and summ.end_reason in ("duration", "left_road")
        for lower in bound.seen:
            for m in BOUNDED_METRICS:
                assert lower[m] <= getattr(summ, m) * (1 + 1e-12), (sc.controller, m)
