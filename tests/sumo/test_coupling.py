"""The coupling health check (issue 17): SUMO holds the ego on its route on every road, edges longer than
the route horizon included, and a run says when SUMO lost the ego. Real SUMO, tiny netconvert networks."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pandas as pd
import pytest

from netgen import straight_net
from sumo_bridge import runner
from sumo_bridge.runner import run_to_dir
from sumo_bridge.sim.loop import run_episode
from sumo_bridge.sim.scenario import Scenario
from sumo_bridge.sumo.backend import BG_TYPE, EGO, SumoBackend

EDGE_M = 600.0  # each edge longer than SumoBackend.ROUTE_HORIZON_M


@pytest.fixture(scope="module")
def long_edges(tmp_path_factory):
    return straight_net(tmp_path_factory.mktemp("long"), length_m=3 * EDGE_M, n_edges=3, lanes=1)


class LeaderAhead(SumoBackend):
    """One 12 m/s car 390 m ahead of the ego, no other traffic: the 20 m/s ego closes in at 8 m/s, the car
    passes onto e1 at about 17 s and comes into the 200 m leader range at about 21 s; the ego passes onto
    e1 at about 30 s."""

    def _add_traffic(self, setup, edges):
        self.api.route.add("r_lead", list(edges))
        self.api.vehicle.add("lead", "r_lead", typeID=BG_TYPE, depart="now", departPos="400", departSpeed="12",
                             departLane="0")
        self.api.vehicle.setMaxSpeed("lead", 12.0)


class OldHorizon(LeaderAhead):
    """The horizon before issue 17: an edge longer than the horizon alone."""

    def _horizon_end(self, i):
        return i + 1 if self.edge_len[i] >= self.ROUTE_HORIZON_M else super()._horizon_end(i)


def _run(net, backend_cls, monkeypatch, tmp_path, **kw):
    monkeypatch.setattr(runner, "make_backend", lambda name, gui=False: backend_cls())
    sc = Scenario(network=str(net), route="e0,e1,e2", duration_s=40.0, traffic=0, **kw)
    summ = run_to_dir(sc, tmp_path, plot=False)
    return summ, pd.read_csv(tmp_path / "timeseries.csv")


def test_ego_stays_on_its_route_past_a_long_edge_and_sees_its_leader(long_edges, monkeypatch, tmp_path):
    summ, df = _run(long_edges, LeaderAhead, monkeypatch, tmp_path)
    assert summ["completed"] and summ["collisions"] == 0
    assert summ["n_off_route_steps"] == 0 and summ["sumo_coupled"] is True
    assert summ["first_off_route_time_s"] is None or math.isnan(summ["first_off_route_time_s"])
    crossed = df.s_m > EDGE_M + 20.0
    assert crossed.sum() > 500  # the ego drove well into e1
    # the leader, on e1 from about 17 s, is seen on every step from when it came within range, before and
    # after the ego's own edge change (SUMO's leader search follows the ego's route)
    near = df[df.t_s > 21.5]
    assert near.gap_front_m.notna().all() and (near.gap_front_m < 215.0).all()


def test_a_lost_ego_is_counted_reported_and_not_healthy(long_edges, monkeypatch, tmp_path):
    """With the old horizon (e0 alone) the ego's SUMO route ends at e0's end: the check reports it once the
    route ahead is shorter than the leader range (the leader on e1 is then missed), and SUMO loses the ego
    at e0's end (lane position -2^30, x/y still exact). Every such step is counted, the first is named,
    and the run is not reported as coupled."""
    summ, df = _run(long_edges, OldHorizon, monkeypatch, tmp_path)
    d_bumper = 2.1  # CG to front bumper
    t_short = float(df.t_s[df.s_m + d_bumper >= EDGE_M - 200.0].iloc[0])
    assert summ["completed"]  # a fault like drift: counted, the run goes on
    assert summ["sumo_coupled"] is False
    assert summ["first_off_route_time_s"] == pytest.approx(t_short, abs=0.05)
    assert summ["n_off_route_steps"] == pytest.approx((df.t_s >= t_short).sum(), abs=2)  # every step from then
    assert "SUMO lost the ego" in summ["sumo_faults"] and "short of the 200 m leader range" in summ["sumo_faults"]
    assert summ["max_sumo_drift_m"] < 1e-6  # the x/y is kept: drift alone would not have seen it
    assert df[df.s_m > EDGE_M + 10.0].gap_front_m.isna().all()  # and the leader is lost
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["n_off_route_steps"] == summ["n_off_route_steps"]


class LostAtEdgeEnd(OldHorizon):
    """The old horizon without the leader-range part of the check: SUMO's own loss of the ego."""

    def _coupling(self, road, lane_pos_m):
        out = super()._coupling(road, lane_pos_m)
        return "" if "leader range" in out else out


def test_sumo_losing_the_ego_at_the_edge_end_is_detected(long_edges, monkeypatch, tmp_path):
    summ, df = _run(long_edges, LostAtEdgeEnd, monkeypatch, tmp_path)
    t_end = float(df.t_s[df.s_m + 2.1 >= EDGE_M].iloc[0])
    assert summ["first_off_route_time_s"] == pytest.approx(t_end, abs=0.3)  # within 6 m (junction geometry)
    assert "lane position invalid (-1.07374e+09 m on edge e0)" in summ["sumo_faults"]
    assert summ["n_off_route_steps"] == (df.t_s >= summ["first_off_route_time_s"] - 1e-9).sum()  # every step on


def test_a_lost_ego_stops_the_run_with_on_sumo_fault_stop(long_edges, monkeypatch, tmp_path):
    summ, df = _run(long_edges, OldHorizon, monkeypatch, tmp_path, on_sumo_fault="stop")
    assert summ["completed"] is False and summ["failure_reason"].startswith("SUMO lost the ego: ")
    assert summ["n_off_route_steps"] == 1 and summ["failure_time_s"] == summ["first_off_route_time_s"]
    assert df.t_s.iloc[-1] == pytest.approx(summ["failure_time_s"])


@pytest.mark.slow
def test_cli_says_when_the_coupling_is_healthy(long_edges, tmp_path):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "sumo_bridge.cli", "run", "--network", str(long_edges), "--route",
                        "e0,e1,e2", "--duration", "35", "--traffic", "0", "--no-plot", "--quiet", "--out",
                        str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "SUMO coupling: healthy" in r.stdout


def test_spreewaldring_long_edge_is_crossed_on_route_with_traffic(monkeypatch):
    """The catalogue circuit's 1614 m edge 172927073#3: started 150 m before its end with 20 cars, the ego
    stays on its SUMO route onto the next edge (issue 17: lost from t = 73 s of a 150 s run before)."""
    monkeypatch.setattr(runner, "make_backend", lambda name, gui=False: SumoBackend())
    sc = Scenario(network="spreewaldring", route="circuit", duration_s=14.0, traffic=20, seed=1)
    setup = runner.prepare(sc)
    setup = dataclasses.replace(setup, road=dataclasses.replace(setup.road, start_s_m=1460.0))

    seen = []

    class Probe(SumoBackend):
        def step(self, *a):
            ctx = super().step(*a)
            seen.append((self.api.vehicle.getRoadID(EGO), self.api.vehicle.getLanePosition(EGO)))
            return ctx

    rows, summ = run_episode(setup, Probe())
    assert summ.completed and summ.n_off_route_steps == 0 and summ.sumo_coupled
    roads = [r for r, _ in seen]
    assert "172927073#3" in roads and "172927073#4" in roads  # it did cross the long edge's end
    assert all(p >= 0.0 for _, p in seen)
    # and it sees its leader on every step, before and after (with the ego lost, SUMO finds none)
    from sumo_bridge.sim.results import Col

    assert np.isfinite(rows[1:, Col.GAP_FRONT_M]).all()


def test_circuit_traffic_is_all_on_the_road_and_clear_of_the_ego_for_every_seed():
    """The Spreewaldring circuit with 20 cars: for each seed all 20 are in SUMO at the first step (none
    waiting), each at least 25 m from the ego around the lap, on routes that outlast the ego's (before:
    placed along the repeated route, 9-18 of 20 on the road and one 2.9 m from the ego)."""
    from sumo_bridge.sim.traffic import EGO_CLEARANCE_M

    setup0 = runner.prepare(Scenario(network="spreewaldring", route="circuit", traffic=20, duration_s=150.0))
    lap = list(setup0.route_edges[:setup0.road.lap_edges])
    assert setup0.road.lap_edges == 8 and len(setup0.route_edges) % 8 == 0
    for seed in range(6):
        setup = dataclasses.replace(setup0, scenario=dataclasses.replace(setup0.scenario, seed=seed))
        b = SumoBackend()
        try:
            b.start(setup, setup.path.pose(setup.start_s_m, 0.0, 0.0))
            api = b.api
            cum = dict(zip(lap, np.concatenate([[0.0], np.cumsum([api.lane.getLength(f"{e}_0") for e in lap])])))
            L = sum(api.lane.getLength(f"{e}_0") for e in lap)

            def s_of(v):
                return cum[api.vehicle.getRoadID(v)] + api.vehicle.getLanePosition(v)

            bg = [v for v in api.vehicle.getIDList() if v != EGO]
            assert len(bg) == 20 and not api.simulation.getPendingVehicles(), seed
            s_ego = s_of(EGO)
            for v in bg:
                d = abs(s_of(v) - s_ego) % L
                assert min(d, L - d) >= EGO_CLEARANCE_M - 2.2, (seed, v)  # SUMO: the ego's front bumper, 2.1 m ahead of its CG
                assert len(api.vehicle.getRoute(v)) >= 1.5 * len(setup.route_edges) - 8
        finally:
            b.close()


@pytest.mark.slow
def test_a_lane_position_jump_on_the_self_crossing_loop_is_reported_and_its_leader_dropped():
    """moveToXY can map the ego onto the other branch of a lane that crosses itself (the paper track's loop,
    edge e042, at lane positions 5.9 and 132.9 m) with its x/y still exact: SUMO's lane position then
    jumps by 127 m for a few steps and getLeader reports a vehicle behind the ego (a gap of -29 m before
    the check). Every such step counts as off route, with no leader read from it."""
    sc = Scenario(duration_s=75.0, traffic=30, traffic_speed_factor=0.7, seed=0)
    setup = runner.prepare(sc)
    seen = []

    class Probe(SumoBackend):
        def step(self, t_s, pose, vx_mps, s_m):
            ctx = super().step(t_s, pose, vx_mps, s_m)
            seen.append((self.api.vehicle.getRoadID(EGO), self.api.vehicle.getLanePosition(EGO), s_m, ctx))
            return ctx

    rows, summ = run_episode(setup, Probe())
    jumps = []
    for (r0, p0, s0, _), (r1, p1, s1, c1) in zip(seen, seen[1:]):
        if r0 == r1 == "e042" and abs((p1 - p0) - (s1 - s0)) > 50.0:
            jumps.append(c1)
    assert jumps, "no lane-position jump on e042 in this run: the check below would test nothing"
    flagged = [c for *_, c in seen if c.off_route]
    assert flagged and all("crosses itself" in c.off_route for c in flagged)
    assert all(c.off_route and c.leader_gap_m != c.leader_gap_m for c in jumps[::2])  # jump away: flagged
    assert summ.n_off_route_steps == len(flagged) and summ.sumo_coupled is False
    assert summ.min_leader_gap_m >= 0.0 and summ.collisions == 0
    assert "e042" in summ.sumo_faults
