"""Feasibility in every run (issue 24): a stretch of the route no speed can steer (L |kappa| above the
steering margin of the actuator's angle) makes the set-up say feasible: false and warn, where the run can
reach it; a steerable route does neither. Offline roads (no SUMO); the command-line and batch reports are
in tests/cli/test_everyday.py and tests/studies/test_batch.py."""

from __future__ import annotations

import math

import pytest

from sumo_bridge.sim.scenario import Scenario
from sumo_bridge.sim.setup import Road, prepare
from vehiclemodel.params import VehicleParams
from vehiclemodel.path import circle_path, straight_path

R_MIN = VehicleParams().wheelbase_m / (0.8 * 0.5)  # the default steering margin of the 0.5 rad limit


def _setup(path, duration_s=20.0, **kw):
    return prepare(Scenario(duration_s=duration_s, traffic=0, **kw), Road.offline(path, 10.0))


def _steer_warnings(setup):
    return [w for w in setup.warnings if w.startswith("not steerable at any speed")]


def test_a_corner_tighter_than_the_steering_reaches_is_not_feasible():
    setup = _setup(circle_path(0.9 * R_MIN, 80.0))
    assert setup.feasible is False
    (w,) = _steer_warnings(setup)
    assert f"radius down to {0.9 * R_MIN:.1f} m, under the {R_MIN:.2f} m" in w and "s = 9-" in w  # from the start on


def test_a_steerable_corner_is_feasible_and_quiet():
    setup = _setup(circle_path(1.2 * R_MIN, 80.0))
    assert setup.feasible is True and not _steer_warnings(setup)


def test_more_steering_margin_makes_the_same_corner_steerable():
    path = circle_path(0.9 * R_MIN, 80.0)
    assert _setup(path).feasible is False
    assert _setup(path, steering_margin=0.95).feasible is True  # 0.8 / 0.9 = 0.89 of the angle needed


def test_only_the_part_the_run_reaches_counts():
    """A hairpin 400 m down the road is out of reach of a 5 s run (and within reach of a 60 s one)."""
    import numpy as np

    from vehiclemodel.path import PathCol, ReferencePath

    p = straight_path(600.0)
    g = p.grid.copy()
    g[PathCol.KAPPA_1PM, (p.s_m > 400.0) & (p.s_m < 420.0)] = 1.0 / (0.5 * R_MIN)
    g[PathCol.VREF_MPS] = 15.0
    path = ReferencePath(p.ds_m, g, False, p.info)
    assert _setup(path, duration_s=5.0).feasible is True
    late = _setup(path, duration_s=60.0)
    assert late.feasible is False and "s = 400-420 m" in _steer_warnings(late)[0]


def test_the_summary_says_it():
    from sumo_bridge.sim.loop import run_episode

    rows, summ = run_episode(_setup(circle_path(0.9 * R_MIN, 80.0), duration_s=1.0))
    assert summ.feasible is False and "not steerable at any speed" in summ.warnings
    assert not math.isnan(summ.max_lateral_demand_mps2)


@pytest.mark.parametrize("margin", [0.8, 1.0])
def test_the_warning_is_one_line_of_the_summary(margin):
    """The summary joins warnings with '; ' and `run` prints each as a line: the warning holds none."""
    (w,) = _steer_warnings(_setup(circle_path(0.5 * R_MIN, 40.0), steering_margin=margin))
    assert "; " not in w
