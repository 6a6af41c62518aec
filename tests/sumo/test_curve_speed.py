"""Traffic that respects curves (issue 24, ``traffic_speed = "feasible"``): the route's lanes get SUMO speed
limits no faster than their curvature allows, so SUMO's cars slow in the curves as the ego does (SUMO
itself slows only for junction turns). The curvature speeds from the lane map, then real SUMO on a
netconvert arc."""

from __future__ import annotations

import math

import numpy as np
import pytest

from netgen import circle_arc_net
from sumo_bridge import runner
from sumo_bridge.sim.loop import run_episode
from sumo_bridge.sim.scenario import Scenario
from sumo_bridge.sumo.backend import EGO, SumoBackend
from sumo_bridge.sumo.curvespeed import SPEED_FACTOR_SIGMAS, lane_curve_speeds
from sumo_bridge.sumo.lanemap import LaneMap
from vehiclemodel.params import G_MPS2
from vehiclemodel.path import PathCol, ReferencePath, circle_path, straight_path

R = 30.0
LANE_SPEED = 25.0  # m/s, faster than sqrt(0.8 g R) = 15.3 m/s


def test_curve_speeds_of_the_route_lane_and_its_neighbours():
    """On a left arc of radius R the route's lane 0 gets sqrt(a g R); lane 1, one lane width to the left
    (inside), the tighter sqrt(a g (R - w)); a straight edge gets nothing."""
    arc = circle_path(R, 40.0)
    shapes = {"c_0": [tuple(p) for p in arc.grid[:2].T[::8]]}
    lm = LaneMap.build(arc, ("c_0",), None, shapes.__getitem__, lambda _: 40.0)
    v = lane_curve_speeds(arc, lm, lambda e: [3.5, 3.5], 0.8)
    assert v["c"][0] == pytest.approx(math.sqrt(0.8 * G_MPS2 * R), rel=1e-6)
    assert v["c"][1] == pytest.approx(math.sqrt(0.8 * G_MPS2 * (R - 3.5)), rel=1e-6)
    straight = straight_path(40.0)
    lm2 = LaneMap.build(straight, ("s_0",), None, {"s_0": [(0.0, 0.0), (40.0, 0.0)]}.__getitem__, lambda _: 40.0)
    assert lane_curve_speeds(straight, lm2, lambda e: [3.5], 0.8) == {}


@pytest.fixture(scope="module")
def arc_net(tmp_path_factory):
    return circle_arc_net(tmp_path_factory.mktemp("curve"), radius_m=R, n_edges=3, speed_mps=LANE_SPEED,
                          lead_in_m=120.0)


class Probe(SumoBackend):
    """Records the speed of every background car on the arc's lanes, and the lanes' limits."""

    def start(self, setup, pose0):
        super().start(setup, pose0)
        self.limits = {e: self.api.lane.getMaxSpeed(f"{e}_0") for e in ("e0", "e1", "e2", "e3")}
        self.on_arc = []

    def step(self, t_s, pose, vx_mps, s_m):
        ctx = super().step(t_s, pose, vx_mps, s_m)
        v = self.api.vehicle
        for vid in v.getIDList():
            if vid != EGO and v.getRoadID(vid) in ("e1", "e2", "e3"):
                self.on_arc.append((v.getRoadID(vid), v.getSpeed(vid)))
        return ctx


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["lane", "feasible"])
def test_sumo_traffic_slows_in_the_curve_only_when_asked(arc_net, mode):
    sc = Scenario(network=str(arc_net), route="e0,e1,e2,e3", duration_s=12.0, traffic=4, seed=1,
                  traffic_speed=mode, traffic_refill=False)
    be = Probe()
    setup = runner.prepare(sc)
    rows, summ = run_episode(setup, be)
    # the curvature speed of the reference path on the arc (its smoothing reads R = 30 m within a few %)
    k_arc = float(np.abs(setup.path.col(PathCol.KAPPA_1PM)[setup.path.s_m > 125.0]).max())
    v_curve = math.sqrt(0.8 * G_MPS2 / k_arc)
    assert k_arc == pytest.approx(1.0 / R, rel=0.1)
    assert len(be.on_arc) > 50
    fastest = max(v for _, v in be.on_arc)
    if mode == "lane":  # SUMO's cars take the R = 30 m arc at the 25 m/s lane limit (0.8 g would be 15.3)
        assert all(lim == pytest.approx(LANE_SPEED) for lim in be.limits.values())
        assert fastest > 20.0
    else:
        f_max = 1.0 + SPEED_FACTOR_SIGMAS * 0.1  # SUMO's default speed factor spread
        for e in ("e1", "e2", "e3"):  # each arc lane: its own stretch's curvature speed, over f_max
            assert v_curve / f_max - 1e-9 <= be.limits[e] <= math.sqrt(0.8 * G_MPS2 * R * 1.1) / f_max
        # the lead-in is limited by the curvature at its end only (the smoothed path eases into the arc)
        assert v_curve / f_max < be.limits["e0"] < LANE_SPEED
        # and no car drives a lane faster than its curvature allows
        assert all(v <= be.limits[e] * f_max + 1e-6 for e, v in be.on_arc)
        assert fastest < 16.0
    assert summ.sumo_coupled
