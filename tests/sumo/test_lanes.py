"""Lane sequences and vehicle-class permissions (issue 17): the reference path follows one consistent lane
sequence through every connection (no sideways step at a lane addition or drop), lanes a car may not
use are skipped for the route, the ego's depart lane and the traffic. Real netconvert and SUMO."""

from __future__ import annotations

import numpy as np
import pytest

from netgen import forced_lane_change_net, lane_addition_net, restricted_lanes_net, write_net
from sumo_bridge.errors import UserError
from sumo_bridge.runner import prepare, run_to_dir
from sumo_bridge.sim.scenario import Scenario
from sumo_bridge.sumo import geometry as G
from sumo_bridge.sumo import network as N
from sumo_bridge.sumo.backend import EGO, SumoBackend
from sumo_bridge.sumo.road import resolve_route
from vehiclemodel.path import PathCol


def _geometry(net_file, route):
    e = N.resolve_network(str(net_file))
    net = N.read_net(e.net_file)
    return G.route_geometry(net, resolve_route(e, route, net))


def _piece_steps(geom) -> np.ndarray:
    """Sideways step [m] from the end of each lane piece of the polyline to the start of the next: the
    part of the joining vector across the piece's last segment (0 where the pieces join end to start)."""
    xy, ids = geom.xy, geom.lane_ids
    out = []
    for i in range(1, len(ids) - 1):
        if ids[i] != ids[i + 1]:
            d = xy[i] - xy[i - 1]
            d = d / max(np.hypot(*d), 1e-12)
            v = xy[i + 1] - xy[i]
            out.append(abs(d[0] * v[1] - d[1] * v[0]))
    return np.array(out)


@pytest.fixture(scope="module")
def nets(tmp_path_factory):
    d = tmp_path_factory.mktemp("lanes")
    return {"add": lane_addition_net(d), "lc": forced_lane_change_net(d), "restricted": restricted_lanes_net(d)}


def test_lane_addition_and_drop_keep_one_lane_sequence(nets):
    """A's right lane continues on B_1 (B_0 is the on-ramp's added lane), B_1 merges into C_0: the path
    follows A_0, B_1, C_0, D_0 with each connection's own via lanes. (Before: B_0 after B_1's via lane,
    a 3.2 m step.)"""
    g = _geometry(nets["add"], "A,B,C,D")
    normal = [lid for lid in g.lanes_in_order if not lid.startswith(":")]
    assert normal == ["A_0", "B_1", "C_0", "D_0"]
    assert len(g.lanes_in_order) == 7  # and the three via lanes between them
    assert _piece_steps(g).max() < 0.03
    path, _ = G.reference_path_from_route(g, tol_m=0.05)
    assert np.abs(path.col(PathCol.KAPPA_1PM)).max() < 0.01  # a straight road stays straight


def test_unavoidable_lane_change_is_blended_along_the_edge(nets):
    """Only A's left lane continues into B while Z leads into A's right lane: the one lane change is on A,
    blended over 100 m, not a jump at a junction."""
    g = _geometry(nets["lc"], "Z,A,B")
    assert [lid for lid in g.lanes_in_order if not lid.startswith(":")] == ["Z_0", "A_0", "A_1", "B_0"]
    assert _piece_steps(g).max() < 0.2  # the blend: 3.2 m over 100 m, sampled every 2 m
    path, _ = G.reference_path_from_route(g, tol_m=0.05)
    k = np.abs(path.col(PathCol.KAPPA_1PM))
    assert k.max() < 6 * 3.2 / 100.0**2 * 1.2  # smoothstep of 3.2 m over 100 m: 6 h / L^2
    y = path.col(PathCol.Y_M)
    assert y[0] == pytest.approx(-4.8, abs=0.05) and y[-1] == pytest.approx(-1.6, abs=0.05)


def test_bike_and_bus_lanes_are_skipped_for_route_ego_and_traffic(nets):
    """Lane 0 is a bike lane, lane 1 bus-only: the route, the ego's depart lane and every traffic vehicle
    are on lane 2 (before: 'not drivable by a car', lane 0 being the bike lane)."""
    g = _geometry(nets["restricted"], "e0,e1,e2")
    assert [lid for lid in g.lanes_in_order if not lid.startswith(":")] == ["e0_2", "e1_2", "e2_2"]
    assert g.vclass == "passenger"
    setup = prepare(Scenario(network=str(nets["restricted"]), route="e0,e1,e2", traffic=25, seed=3,
                             duration_s=1.0))
    b = SumoBackend()
    try:
        b.start(setup, setup.path.pose(setup.start_s_m, 0.0, 0.0))
        api = b.api
        assert api.vehicle.getLaneID(EGO) == "e0_2"
        bg = [v for v in api.vehicle.getIDList() if v != EGO]
        assert len(bg) == 25 and not api.simulation.getPendingVehicles()
        assert {api.vehicle.getLaneIndex(v) for v in bg} == {2}
    finally:
        b.close()


def test_run_on_restricted_lanes_with_traffic_is_coupled(nets, tmp_path):
    summ = run_to_dir(Scenario(network=str(nets["restricted"]), route="e0,e1,e2", duration_s=20.0, traffic=15,
                               seed=1), tmp_path, plot=False)
    assert summ["completed"] and summ["sumo_coupled"] and summ["collisions"] == 0


def test_road_no_car_may_use_is_one_clear_error(tmp_path):
    net = write_net(tmp_path, "bikes", {"a": (0.0, 0.0), "b": (300.0, 0.0), "c": (600.0, 0.0)},
                    [dict(id="x", **{"from": "a"}, to="b", numLanes=2, speed=10),
                     dict(id="y", **{"from": "b"}, to="c", numLanes=2, speed=10,
                          lanes={0: {"allow": "bicycle"}, 1: {"allow": "bicycle pedestrian"}})])
    with pytest.raises(UserError, match=r"no lane of edge 'y' allows passenger or vip \(its lanes allow: bicycle, "
                                        r"pedestrian\)"):
        _geometry(net, "x,y")


def test_a_connection_into_a_wider_lane_is_joined_without_a_step(tmp_path):
    """SUMO's junction lane from a 5 m lane into a 10 m lane keeps to one side: it ends 2.5 m from the
    wide lane's centre (the OSM Spreewaldring's pit exit). The join blends onto that centre over 20 m
    instead of stepping sideways (before: a 2.5 m step, smoothed into a radius under 1 m)."""
    net = write_net(tmp_path, "widths", {"a": (0.0, 0.0), "b": (300.0, 0.0), "c": (700.0, 0.0)},
                    [dict(id="A", **{"from": "a"}, to="b", numLanes=2, speed=20, width=5),
                     dict(id="B", **{"from": "b"}, to="c", numLanes=1, speed=20, width=10)],
                    [{"from": "A", "to": "B", "fromLane": 1, "toLane": 0}])
    g = _geometry(net, "A,B")
    assert g.lanes_in_order == ["A_1", ":b_0_0", "B_0"]
    d = np.diff(g.xy, axis=0)
    d = d[np.hypot(*d.T) > 1e-9]
    turn = np.degrees(np.abs(np.diff(np.unwrap(np.arctan2(d[:, 1], d[:, 0])))))
    assert turn.max() < 8.0  # 2.5 m across over 20 m along: 7.1 degrees (a step: 90)
    path, _ = G.reference_path_from_route(g, tol_m=0.2)
    assert 1.0 / np.abs(path.col(PathCol.KAPPA_1PM)).max() > 50.0
    assert path.col(PathCol.Y_M)[-1] == pytest.approx(-5.0, abs=0.05)
