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
    """With the old horizon (a long edge alone) the ego's SUMO route ends at that edge's end: the check
    reports every step on which the route ahead is shorter than the leader range (the leader beyond is then
    missed), names the first, and the run is not reported as coupled. Past e0's end the write-back still
    maps the ego onto e1 (keepRoute 2 does not need the route) and the horizon is set again from there, so
    it is lost again only over e1's last 200 m (e2 ends the route: no range is missing there)."""
    summ, df = _run(long_edges, OldHorizon, monkeypatch, tmp_path)
    d_bumper = 2.1  # CG to front bumper
    b = df.s_m + d_bumper
    short = ((b >= EDGE_M - 200.0) & (b < EDGE_M)) | ((b >= 2 * EDGE_M - 200.0) & (b < 2 * EDGE_M))
    t_short = float(df.t_s[short].iloc[0])
    assert summ["completed"]  # a fault like drift: counted, the run goes on
    assert summ["sumo_coupled"] is False
    assert summ["first_off_route_time_s"] == pytest.approx(t_short, abs=0.05)
    assert summ["n_off_route_steps"] == pytest.approx(int(short.sum()), abs=3)  # each such step, only those
    assert "SUMO lost the ego" in summ["sumo_faults"] and "short of the 200 m leader range" in summ["sumo_faults"]
    assert summ["max_sumo_drift_m"] < 1e-6  # the x/y is kept: drift alone would not have seen it
    inner = (b >= EDGE_M - 195.0) & (b < EDGE_M - 5.0)
    assert df[inner].gap_front_m.isna().all()  # and no leader is read on them
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["n_off_route_steps"] == summ["n_off_route_steps"]


class ShortRouteUnchecked(OldHorizon):
    """The old horizon without the leader-range part of the check: with the code before issue 24, SUMO
    lost the ego at e0's end (moveToXY keepRoute 3 found no route lane past it: lane position -2^30)."""

    def _coupling(self, road, lane_pos_m):
        out = super()._coupling(road, lane_pos_m)
        return "" if "leader range" in out else out


def test_the_write_back_keeps_the_ego_past_the_end_of_its_sumo_route(long_edges, monkeypatch, tmp_path):
    seen = []

    class Probe(ShortRouteUnchecked):
        def step(self, *a):
            ctx = super().step(*a)
            seen.append(self.api.vehicle.getRoadID(EGO))
            return ctx

    summ, df = _run(long_edges, Probe, monkeypatch, tmp_path)
    assert summ["n_off_route_steps"] == 0 and summ["sumo_coupled"] is True
    assert seen[-1] == "e1" and "" not in seen  # onto e1, never off the network


class OffTheRoad(SumoBackend):
    """From t = 10 s the pose goes into SUMO 40 m to the side of the road, where no lane is: SUMO holds the
    ego on no lane (off the network), as when a write-back finds no lane for it."""

    def _write(self, x, y, psi, vx_mps, s_m):
        return super()._write(x, y + (40.0 if self._t >= 10.0 else 0.0), psi, vx_mps, s_m)

    def step(self, t_s, pose, vx_mps, s_m):
        self._t = t_s
        return super().step(t_s, pose, vx_mps, s_m)

    _t = 0.0


def test_sumo_losing_the_ego_is_detected_on_every_step(long_edges, monkeypatch, tmp_path):
    summ, df = _run(long_edges, OffTheRoad, monkeypatch, tmp_path)
    assert summ["first_off_route_time_s"] == pytest.approx(10.0, abs=0.011)
    assert "ego on no SUMO lane" in summ["sumo_faults"]
    assert summ["n_off_route_steps"] == (df.t_s >= summ["first_off_route_time_s"] - 1e-9).sum()  # every step on
    assert summ["sumo_coupled"] is False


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
@pytest.mark.parametrize("traffic, factor", [(0, 1.0), (20, 1.0), (30, 0.7)])
def test_the_paper_track_loop_is_healthy_with_and_without_traffic(traffic, factor):
    """The paper track's loop turns 5.56 rad: as one lane (edge e042 before issue 24) it crossed itself and
    moveToXY put the ego on its other branch for 1-10 steps (127 m off). Cut into edges of at most 20 shape
    points, with the lane hint of the write-back, every step of the default job through the loop
    is accepted, alone and among traffic (slower traffic too, which the ego follows through the loop; the
    first 80 s of the 90 s job: the loop ends at 60 s, 70 s behind the slower cars)."""
    sc = Scenario(duration_s=80.0, traffic=traffic, traffic_speed_factor=factor, seed=0)
    setup = runner.prepare(sc)
    seen = []

    class Probe(SumoBackend):
        def step(self, t_s, pose, vx_mps, s_m):
            ctx = super().step(t_s, pose, vx_mps, s_m)
            seen.append((self.api.vehicle.getRoadID(EGO), self.api.vehicle.getLanePosition(EGO), ctx))
            return ctx

    rows, summ = run_episode(setup, Probe())
    assert summ.completed and summ.n_off_route_steps == 0 and summ.sumo_coupled
    loop = [r for r, _, _ in seen if r.startswith("e042")]
    pieces = [e for e in setup.route_edges if e.startswith("e042")]
    assert len(pieces) > 2 and list(dict.fromkeys(loop)) == pieces  # every piece of the loop, in driving order
    assert all(p >= 0.0 for r, p, _ in seen if r.startswith("e042"))
    assert summ.collisions == 0 and not (summ.min_leader_gap_m < 0.0)
