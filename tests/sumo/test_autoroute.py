"""``--route auto`` on real networks (issue 17): a drivable route on a city-scale OpenStreetMap network in
bounded work, a circuit's whole lap preferred, and a one-line note of what was chosen and why."""

from __future__ import annotations

import re
import shutil

import numpy as np
import pytest

from netgen import circuit_net, stadium_points
from sumo_bridge.errors import UserError
from sumo_bridge.sumo import autoroute as A
from sumo_bridge.sumo import geometry as G
from sumo_bridge.sumo import network as N
from sumo_bridge.sumo.osm import sumo_home
from sumo_bridge.sumo.road import resolve_route
from vehiclemodel.path import PathCol

DRT = sumo_home() / "tools" / "game" / "DRT" / "osm.net.xml"  # the wheel's city extract, 1943 edges
RING_OSM = sumo_home() / "tools" / "game" / "racing" / "spreewaldring.osm"


def _auto(net_file):
    e = N.resolve_network(str(net_file))
    net = N.read_net(e.net_file)
    rs = resolve_route(e, "auto", net)
    return e, net, rs


def _check_connected(net, rs):
    pairs = list(zip(rs.edges, rs.edges[1:])) + ([(rs.edges[-1], rs.edges[0])] if rs.closed else [])
    for a, b in pairs:
        assert net.getEdge(b) in net.getEdge(a).getOutgoing(), (a, b)


@pytest.mark.slow
@pytest.mark.skipif(not DRT.is_file(), reason="the eclipse-sumo wheel has no DRT network")
def test_auto_finds_a_drivable_route_on_a_city_network_in_bounded_work():
    e, net, rs = _auto(DRT)
    assert len(net.getEdges(withInternal=False)) >= 1000
    _check_connected(net, rs)
    _, path, _ = G.route_path(e, net, rs)
    k = np.abs(path.col(PathCol.KAPPA_1PM))
    if not rs.closed:
        k = k[(path.s_m > 20.0) & (path.s_m < path.length_m - 20.0)]
    assert 1.0 / k.max() >= N.FILE_NET_MIN_RADIUS_M * 0.999 and path.length_m >= A.AUTO_MIN_LENGTH_M
    # the note: one line, what and why, and the bounded search
    assert "\n" not in rs.note and "sharpest drivable route" in rs.note
    m = re.search(r"(\d+) candidates from (\d+) seeds, (\d+) smoothed, (\d+) drivable", rs.note)
    assert m and int(m.group(2)) <= A.AUTO_SEEDS and 1 <= int(m.group(3)) <= A.AUTO_MAX_SMOOTHED
    assert int(m.group(4)) >= 1


@pytest.mark.slow
def test_circuit_lap_is_preferred_over_a_sharper_short_loop(tmp_path):
    """The Spreewaldring imported from its OSM extract has a public road and a short loop beside the
    circuit: auto takes the whole 2.56 km lap (before: a 3-edge 774 m loop)."""
    osm = tmp_path / "ring.osm"
    shutil.copy(RING_OSM, osm)
    e, net, rs = _auto(osm)
    assert rs.closed and "the circuit's whole lap" in rs.note
    _check_connected(net, rs)
    _, path, _ = G.route_path(e, net, rs)
    assert 2400.0 < path.length_m < 2700.0


@pytest.mark.slow
def test_a_lap_whose_hairpins_are_just_under_the_open_route_minimum_is_kept(tmp_path):
    """A stadium with 7.6 m hairpins: under the 8 m an open route needs, but steerable (>= 6.75 m) as
    the circuit's lap (before: 'no drivable route')."""
    net_file = circuit_net(tmp_path, 6, stadium_points(300.0, 7.6, 1.0), speed_mps=15.0, name="hairpins")
    e, net, rs = _auto(net_file)
    assert rs.closed and len(rs.edges) == 6 and "whole lap" in rs.note
    r = float(re.search(r"tightest smoothed radius ([\d.]+) m", rs.note).group(1))
    assert A.LAP_MIN_RADIUS_M <= r < N.FILE_NET_MIN_RADIUS_M


def test_no_drivable_route_says_what_was_searched(tmp_path):
    net_file = circuit_net(tmp_path, 4, stadium_points(300.0, 2.0, 1.0), speed_mps=15.0, name="tight")
    with pytest.raises(UserError, match=r"no drivable route .*candidates from \d+ seeds, \d+ smoothed, 0 drivable"):
        _auto(net_file)


def test_an_auto_route_starts_where_the_path_is_straight():
    """Started inside a curve with its wheels straight, the ego drifts out before a rate-limited actuator
    has steered in (the wheel's A10KW: st-smc left the road 4.4 s into its auto route): the start moves
    to the first 15 m straight after 10 m, within the route's first 40 %."""
    from vehiclemodel.path import ReferencePath

    n, ds = 4000, 0.25
    s = np.arange(n) * ds
    g = np.zeros((len(PathCol), n))
    g[PathCol.KAPPA_1PM] = np.where(s < 60.0, 0.07, 0.0) + np.where((s > 300) & (s < 340), 0.05, 0.0)
    path = ReferencePath(ds, g, False, {})
    rs = A._with_start(N.RouteSpec("auto", ("a", "b")), path)
    assert rs.start_s_m == pytest.approx(60.0, abs=ds)
    g[PathCol.KAPPA_1PM] = 0.0
    assert A._with_start(N.RouteSpec("auto", ("a", "b")), ReferencePath(ds, g, False, {})).start_s_m == 10.0
