"""A run that starts in steady cornering (start_state = "steady"): on a constant-radius curve the plant is in
equilibrium from t = 0, so a law that holds the path (LQR on e_y, e_psi) neither moves nor steers; the straight
start's transient is gone for every law."""

import math

import numpy as np
import pytest

from controllers.registry import CONTROLLERS
from sumo_bridge.runner import prepare
from sumo_bridge.sim.loop import NullBackend, run_episode
from sumo_bridge.sim.results import TIMESERIES_COLUMNS
from sumo_bridge.sim.scenario import Scenario
from vehiclemodel.path import PathCol, circle_path
from vehiclemodel.steady import steady_cornering

pytestmark = pytest.mark.slow  # 18 one-second runs and the LQR's Riccati solves: about 10 s

COL = {c: i for i, c in enumerate(TIMESERIES_COLUMNS)}
PATH = circle_path(32.0, 600.0).with_column(PathCol.VREF_MPS, 12.0)  # 4.5 m/s^2, the spreewaldring's start


def _first_second(law: str, start: str):
    sc = Scenario(controller=law, duration_s=1.0, traffic=0, start_state=start, mu=0.9, uncertainty=0.15)
    setup = prepare(sc, path=PATH)
    rows, summ = run_episode(setup, NullBackend())
    assert summ.completed
    t, d = rows[:, COL["t_s"]], rows[:, COL["delta_rad"]]
    rate = np.abs(np.diff(d) / np.diff(t))
    return rows, rate, setup


def test_a_steady_start_on_a_constant_radius_curve_stays_put():
    rows, rate, setup = _first_second("lqr", "steady")
    assert np.max(np.abs(rows[:, COL["e_y_m"]])) < 1e-3 and np.max(rate) < 0.01
    assert rows[0, COL["delta_rad"]] > 0.05 and abs(rows[0, COL["r_radps"]] - 12.0 / 32.0) < 0.01
    straight, srate, _ = _first_second("lqr", "straight")  # zero steering and yaw rate: into the curve straight
    assert np.max(np.abs(straight[:, COL["e_y_m"]])) > 0.03 and np.max(srate) > 0.6  # at the 0.7 rad/s limit


def test_every_law_starts_with_less_transient_and_a_y_l_law_moves_only_to_its_own_offset():
    for law in CONTROLLERS:
        steady, _r, setup = _first_second(law, "steady")
        straight, _s, _ = _first_second(law, "straight")
        rms = {k: math.sqrt(np.mean(v[:, COL["y_l_m"]] ** 2)) for k, v in (("steady", steady), ("straight", straight))}
        assert rms["steady"] < rms["straight"], (law, rms)
    # a law holding y_L = e_y + L_s sin(e_psi) at zero moves its CG to the offset L_s beta of a steady turn (E5)
    steady, _r, setup = _first_second("st-smc", "steady")
    p = setup.path
    vy, _yaw, _d, _e = steady_cornering(setup.plant, p.grid, p.ds_m, p.closed, setup.start_s_m, 12.0)
    offset = setup.scenario.lookahead_m * abs(vy) / 12.0
    assert 0.5 * offset < np.max(np.abs(steady[:, COL["e_y_m"]])) < 1.2 * offset + 5e-3
