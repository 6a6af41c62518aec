"""End to end against real SUMO (libsumo + the wheel's netconvert) on tiny networks built here."""

import json
import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from netgen import circle_arc_net, straight_net
from sumo_bridge.sumo import geometry as G
from sumo_bridge.sumo import network as N
from sumo_bridge.sumo.road import resolve_route
from sumo_bridge.sumo.ego import from_sumo_angle_deg, to_sumo_angle_deg
from sumo_bridge.runner import run_to_dir
from sumo_bridge.sim.scenario import Scenario
from vehiclemodel.path import PathCol


@pytest.fixture(scope="module")
def arc_net(tmp_path_factory):
    return circle_arc_net(tmp_path_factory.mktemp("arc"), radius_m=100.0)


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    return straight_net(tmp_path_factory.mktemp("straight"), lanes=2)


def test_arc_network_path_curvature_matches_radius(arc_net):
    e = N.resolve_network(str(arc_net))
    geom = G.route_geometry(N.read_net(e.net_file), resolve_route(e, "e0,e1,e2,e3"))
    assert any(lid.startswith(":") for lid in geom.lanes_in_order), "internal junction lanes are joined"
    path, _ = G.reference_path_from_route(geom, tol_m=0.05)
    s, k = path.s_m, path.col(PathCol.KAPPA_1PM)
    arc = (s > 100.0) & (s < path.length_m - 40.0)  # 40 m clear of the straight-to-arc step and the end
    assert np.all(np.abs(k[arc] * 100.0 - 1.0) < 0.02)
    assert np.all(np.abs(k[(s > 5) & (s < 40)]) < 1e-3)  # the lead-in straight


@pytest.mark.parametrize("psi", [-3.0, -1.2, 0.0, 0.7, 2.5, math.pi])
def test_sumo_angle_round_trip(psi):
    a = to_sumo_angle_deg(psi)
    assert 0.0 <= a < 360.0
    back = from_sumo_angle_deg(a)
    assert math.isclose(math.cos(back), math.cos(psi), abs_tol=1e-12)
    assert math.isclose(math.sin(back), math.sin(psi), abs_tol=1e-12)
    assert to_sumo_angle_deg(0.0) == 90.0 and to_sumo_angle_deg(math.pi / 2) == 0.0  # east, north


def test_sumo_pose_round_trip_with_traffic(arc_net, tmp_path):
    sc = Scenario(network=str(arc_net), route="e0,e1,e2,e3", controller="st-smc", config="realistic",
                  duration_s=15.0, traffic=6, seed=3, e_y0_m=0.4)
    summ = run_to_dir(sc, tmp_path, plot=False)
    df = pd.read_csv(tmp_path / "timeseries.csv")
    assert summ["completed"], summ
    assert summ["max_sumo_drift_m"] < 0.01
    d = df.sumo_drift_m.dropna()
    assert len(d) == len(df) - 1 and (d < 0.01).all()
    # the lateral offset (0.4 m at start) is kept exactly by SUMO, not snapped to the lane centre
    assert np.hypot(df.sumo_x_m[1] - df.x_m[1], df.sumo_y_m[1] - df.y_m[1]) < 1e-6
    assert abs(df.e_y_m[1]) > 0.3
    assert summ["max_abs_e_y_m"] < 0.5


def test_straight_road_controller_converges_from_offset(straight, tmp_path):
    sc = Scenario(network=str(straight), route="e0,e1,e2", duration_s=20.0, traffic=0, e_y0_m=1.0)
    summ = run_to_dir(sc, tmp_path, plot=False)
    df = pd.read_csv(tmp_path / "timeseries.csv")
    assert summ["completed"]
    assert abs(df.e_y_m.iloc[-1]) < 0.02 and abs(df.e_y_m.iloc[0] - 1.0) < 1e-12


def test_left_the_road_run_recorded_as_failed(arc_net, tmp_path):
    # mu = 0.2 with the as-stated 20 m/s on R = 100 m needs 4 m/s^2 > mu g: the Dugoff tyre saturates
    sc = Scenario(network=str(arc_net), route="e0,e1,e2,e3", duration_s=30.0, traffic=0, mu=0.2,
                  speed_profile="as-stated")
    summ = run_to_dir(sc, tmp_path, plot=True)
    assert summ["completed"] is False
    assert "left the road" in summ["failure_reason"] or "spin" in summ["failure_reason"]
    assert summ["end_reason"] == ("left_road" if "left the road" in summ["failure_reason"] else "spin")
    assert 3.0 < summ["failure_time_s"] < 30.0
    assert summ["feasible"] is False
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["completed"] is False and saved["failure_time_s"] == pytest.approx(summ["failure_time_s"])
    df = pd.read_csv(tmp_path / "timeseries.csv")
    assert df.t_s.iloc[-1] == pytest.approx(summ["failure_time_s"])
    assert (tmp_path / "lateral_error.png").stat().st_size > 1000


def test_same_seed_gives_byte_identical_csv(arc_net, tmp_path):
    sc = Scenario(network=str(arc_net), route="e0,e1,e2,e3", duration_s=5.0, traffic=8, seed=11)
    run_to_dir(sc, tmp_path / "a", plot=False)
    run_to_dir(sc, tmp_path / "b", plot=False)
    assert (tmp_path / "a" / "timeseries.csv").read_bytes() == (tmp_path / "b" / "timeseries.csv").read_bytes()


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "sumo_bridge.cli", *args], capture_output=True, text=True,
                          timeout=120)


@pytest.mark.parametrize("args, needle", [
    (["run", "--controller", "nope"], "unknown controller"),
    (["run", "--config", "fast"], "unknown configuration"),
    (["run", "--mu", "0"], "mu must be > 0"),
    (["run", "--network", "/nonexistent/x.net.xml"], "does not exist"),
    (["run", "--gain", "zzz=1"], "unknown gain"),
    (["run", "--route", "e000a,nonexistent_edge"], "nonexistent_edge"),
])
@pytest.mark.slow
def test_cli_bad_input_one_line_exit_2(args, needle, tmp_path):
    r = _cli(*args, "--out", str(tmp_path / "o"), "--duration", "1")
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0], r.stderr


@pytest.mark.slow
@pytest.mark.parametrize("api_name,subscriptions", [("traci", True), ("traci", False)])
def test_traci_and_subscriptions_give_the_same_time_series_as_libsumo(arc_net, tmp_path, monkeypatch,
                                                                      api_name, subscriptions):
    """libsumo (direct reads) against TraCI with and without subscriptions: byte-identical time series,
    leader gap included."""
    from sumo_bridge import runner
    from sumo_bridge.sumo.backend import SumoBackend

    sc = Scenario(network=str(arc_net), route="e0,e1,e2,e3", duration_s=4.0, traffic=5, seed=2, e_y0_m=0.2)
    a = run_to_dir(sc, tmp_path / "ref", backend="libsumo", plot=False)
    monkeypatch.setattr(runner, "make_backend",
                        lambda name, gui=False: SumoBackend(api_name=api_name, subscriptions=subscriptions))
    b = run_to_dir(sc, tmp_path / "other", backend=api_name, plot=False)
    assert a["completed"] and b["completed"]
    ref = pd.read_csv(tmp_path / "ref" / "timeseries.csv")
    assert ref.gap_front_m.notna().sum() > 10  # a leader was in range: the leader read is compared too
    assert (tmp_path / "ref" / "timeseries.csv").read_bytes() == (tmp_path / "other" / "timeseries.csv").read_bytes()


@pytest.mark.parametrize("n", [30, 250])
def test_all_requested_traffic_is_on_the_road_at_the_first_step(straight, n):
    """``traffic = n`` means n vehicles in SUMO from the start, also dense (250 on 2 x 1.5 km), none
    left waiting for insertion, none overlapping."""
    from sumo_bridge.sumo.backend import EGO, SumoBackend
    from sumo_bridge.runner import prepare

    setup = prepare(Scenario(network=str(straight), route="e0,e1,e2", traffic=n, seed=4, duration_s=1.0))
    b = SumoBackend()
    try:
        b.start(setup, setup.path.pose(setup.start_s_m, 0.0, 0.0))
        api = b.api
        assert api.vehicle.getIDCount() == n + 1
        assert len(api.simulation.getPendingVehicles()) == 0
        assert api.simulation.getCollidingVehiclesNumber() == 0
        for vid in api.vehicle.getIDList():
            if vid != EGO:
                lead = api.vehicle.getLeader(vid, 50.0)
                assert lead is None or not lead[0] or lead[1] >= 0.0, (vid, lead)
    finally:
        b.close()


@pytest.mark.slow
@pytest.mark.parametrize("refill,api_name", [(True, "libsumo"), (False, "libsumo"), (True, "traci")])
def test_traffic_refill_keeps_the_count_on_an_open_route(straight, refill, api_name):
    """Background vehicles reach the end of the 1.5 km route within 60 s: with refill each is replaced at
    the start in the same step (a replacement waiting for its entry to clear counts), without it the
    traffic thins out."""
    from sumo_bridge import runner
    from sumo_bridge.sumo.backend import SumoBackend

    seen = []

    class Counting(SumoBackend):
        def step(self, *a):
            out = super().step(*a)
            api = self.api
            # on the road + waiting for insertion + added in this step (inserted at the next)
            seen.append((api.vehicle.getIDCount() - 1 + len(api.simulation.getPendingVehicles())
                         + api.simulation.getLoadedNumber(), api.simulation.getArrivedNumber()))
            return out

    sc = Scenario(network=str(straight), route="e0,e1,e2", traffic=30, seed=1, duration_s=60.0,
                  traffic_refill=refill, controller="lqr")
    mp = pytest.MonkeyPatch()
    mp.setattr(runner, "make_backend", lambda name, gui=False: Counting(api_name=api_name))
    try:
        summ = runner.run_scenario(sc)[2]
    finally:
        mp.undo()
    arrived = sum(a for _, a in seen)
    assert arrived >= 10  # the scenario does exercise vehicles leaving
    counts = [c for c, _ in seen]
    if refill:
        assert min(counts) == 30 and max(counts) == 30
    else:
        assert counts[-1] == 30 - arrived
    assert summ["t_end_s"] > 0


def test_ego_brakes_behind_a_slower_leader_without_collision(tmp_path_factory):
    """A 10 m/s car 80 m ahead on a single-lane road with a 20 m/s profile: the ego closes in, brakes
    to SUMO's follow speed and follows at the leader's speed, no collision. (Tracking the cap at the
    profile's gentle rate ran into the leader.)"""
    from sumo_bridge import runner
    from sumo_bridge.sumo.backend import BG_TYPE, ROUTE, SumoBackend

    net = straight_net(tmp_path_factory.mktemp("follow"), length_m=1500.0, lanes=1, speed_mps=20.0)

    class SlowLeader(SumoBackend):
        def _add_traffic(self, setup, edges):
            self.api.vehicle.add("slow", ROUTE, typeID=BG_TYPE, depart="now", departPos="110",
                                 departSpeed="10", departLane="0")
            self.api.vehicle.setMaxSpeed("slow", 10.0)

    mp = pytest.MonkeyPatch()
    mp.setattr(runner, "make_backend", lambda name, gui=False: SlowLeader())
    out = tmp_path_factory.mktemp("follow_out")
    try:
        summ = runner.run_to_dir(Scenario(network=str(net), route="e0,e1,e2", duration_s=40.0, traffic=0),
                                 out, plot=False)
    finally:
        mp.undo()
    df = pd.read_csv(out / "timeseries.csv")
    assert summ["completed"] and summ["collisions"] == 0
    assert df.v_cap_mps.notna().sum() > 100  # the cap did act
    assert df.gap_front_m.min() > 2.0
    follow = df[(df.t_s > 25.0) & (df.t_s < 38.0)]  # the leader leaves the 1.5 km route at about 39 s
    assert (follow.vx_mps - 10.0).abs().max() < 0.3 and (follow.v_ref_mps > 15.0).all()


def test_slower_traffic_makes_the_ego_follow(straight):
    """traffic_speed_factor < 1: the background drives below the lane limit, so the ego is capped."""
    from sumo_bridge.runner import run_scenario

    base = dict(network=str(straight), route="e0,e1,e2", duration_s=30.0, traffic=20, seed=3)
    _s, rows_slow, summ_slow = run_scenario(Scenario(**base, traffic_speed_factor=0.5))
    assert summ_slow["completed"] and summ_slow["collisions"] == 0
    from sumo_bridge.sim.results import TIMESERIES_COLUMNS

    vcap = rows_slow[:, TIMESERIES_COLUMNS.index("v_cap_mps")]
    vx = rows_slow[:, TIMESERIES_COLUMNS.index("vx_mps")]
    vref = rows_slow[:, TIMESERIES_COLUMNS.index("v_ref_mps")]
    assert np.isfinite(vcap).sum() > 50
    assert np.mean(vx[-500:]) < np.mean(vref[-500:]) - 3.0
