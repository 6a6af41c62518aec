"""The feasible profile respects the actuator (issue 17): on an OSM-like S-bend the profile of the lane
speed asked 0.81 rad/s of the 0.7 rad/s actuator and ASMC-DOB left the road at 13.4 s; capped at the
steering margin it drives through. Real netconvert and SUMO."""

from __future__ import annotations

import subprocess
import sys

import pytest

from netgen import s_bend_net
from sumo_bridge.runner import prepare, run_to_dir
from sumo_bridge.sim.scenario import Scenario
from sumo_bridge.sim.setup import steer_limits
from vehiclemodel.path import PathCol
from vehiclemodel.profile import speed_profile, steer_rate_demand_radps


@pytest.fixture(scope="module")
def s_bend(tmp_path_factory):
    return s_bend_net(tmp_path_factory.mktemp("sbend"))


def test_profile_caps_the_steering_rate_on_an_s_bend(s_bend):
    sc = Scenario(network=str(s_bend), route="e0,e1,e2,e3", duration_s=28.0, traffic=0)
    setup = prepare(sc)
    p = setup.path
    lim = steer_limits(sc, setup.vehicle)
    dk = p.col(PathCol.DKAPPA_DS_1PM2)
    assert steer_rate_demand_radps(dk, p.col(PathCol.VREF_MPS), lim).max() <= 0.8 * 0.7 + 1e-9
    # without the steering caps the same path asks for more than the actuator has
    v0 = speed_profile(p.ds_m, setup.road.path.col(PathCol.VREF_MPS), p.col(PathCol.KAPPA_1PM), p.col(PathCol.MU),
                       "feasible", sc.a_acc_mps2, sc.a_dec_mps2, sc.friction_margin, p.closed)
    assert steer_rate_demand_radps(dk, v0, lim).max() > 0.7


def test_a_law_that_does_not_know_the_rate_limit_drives_through(s_bend, tmp_path):
    summ = run_to_dir(Scenario(network=str(s_bend), route="e0,e1,e2,e3", controller="asmc-dob", duration_s=28.0,
                               traffic=0), tmp_path, plot=False)
    assert summ["completed"], summ["failure_reason"]
    assert summ["max_abs_e_y_m"] < 0.6


@pytest.mark.slow
def test_networks_show_reports_the_binding_steering_rate(s_bend):
    r = subprocess.run([sys.executable, "-m", "sumo_bridge.cli", "networks", "show", str(s_bend), "--route",
                        "e0,e1,e2,e3", "--no-plot"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    binds = next(ln for ln in r.stdout.splitlines() if "binds:" in ln)
    assert "steering rate" in binds and "lateral friction" in binds
    assert "max rate 0.560 rad/s" in r.stdout
    r = subprocess.run([sys.executable, "-m", "sumo_bridge.cli", "networks", "show", str(s_bend), "--route",
                        "e0,e1,e2,e3", "--no-plot", "--config", "paper"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "no rate limit" in r.stdout
    assert "steering rate" not in next(ln for ln in r.stdout.splitlines() if "binds:" in ln)
