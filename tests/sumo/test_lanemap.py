"""The lane map of a route (issue 24): where each SUMO lane lies on the reference path, the lane hint of the
write-back, where it maps onto the route's lanes only, and the coupling check of SUMO's lane and lane
position. Pure geometry (shapes given as SUMO would give them); the SUMO runs are in test_coupling.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sumo_bridge.sumo.lanemap import BOUNDARY_TOL_M, JOINT_AFTER_M, JOINT_BEFORE_M, LaneMap
from vehiclemodel.path import straight_path

# two straight lanes along +x joined by a junction lane of no length (as netconvert's minimal junction
# shapes give), then a third lane that turns 20 degrees left at its start
TURN = math.radians(20.0)
SHAPES = {
    "a_0": [(0.0, 0.0), (50.0, 0.0)],
    ":j_0_0": [(50.0, 0.0), (50.0, 0.0)],
    "b_0": [(50.0, 0.0), (80.0, 0.0)],
    "c_0": [(80.0, 0.0), (80.0 + 20.0 * math.cos(TURN), 20.0 * math.sin(TURN))],
}
LENGTHS = {"a_0": 50.0, ":j_0_0": 0.1, "b_0": 30.0, "c_0": 20.0}
IDS = tuple(SHAPES)


@pytest.fixture(scope="module")
def lm():
    # the path runs straight along +x; c_0 turns away from it, but only its start matters here
    return LaneMap.build(straight_path(100.0), IDS, None, SHAPES.__getitem__, LENGTHS.__getitem__)


def test_lanes_start_where_their_first_point_projects_onto_the_path(lm):
    assert lm.s_start_m == pytest.approx([0.0, 50.0, 50.0, 80.0], abs=1e-9)
    assert lm.s_end_m == pytest.approx([50.0, 50.0, 80.0, 100.0], abs=1e-9)


def test_the_located_lane_and_its_hint_skip_a_junction_lane_of_no_length(lm):
    assert lm.locate(10.0) == 0 and lm.hint(0) == ("a", 0)
    assert lm.locate(49.99) == 0
    assert lm.locate(50.01) == 2 and lm.hint(2) == ("b", 0)
    assert lm.locate(5.0) == 0  # and back (a new start)
    assert lm.expected_pos(0, 12.5) == pytest.approx(12.5)
    assert lm.expected_pos(2, 60.0) == pytest.approx(10.0)


def test_near_a_joint_the_ego_is_mapped_onto_its_route_only(lm):
    lm.locate(49.8)
    assert lm.route_bound(49.8) and lm.route_bound(50.0 - JOINT_BEFORE_M + 0.01)
    assert not lm.route_bound(50.0 - JOINT_BEFORE_M - 0.1)
    lm.locate(50.2)
    assert lm.route_bound(50.2) and not lm.route_bound(50.0 + JOINT_AFTER_M + 0.05)
    # the joint onto c_0 turns 20 degrees: 2 m to the side, its stretch widens by 2 tan(20 deg) = 0.73 m
    lm.locate(79.0)
    assert not lm.route_bound(79.0, 0.0) and lm.route_bound(79.0, 2.0)
    lm.locate(40.0)
    assert not lm.route_bound(40.0, 2.0)


def test_the_check_accepts_sumos_mapping_where_it_is_the_egos(lm):
    assert lm.check(0, "a_0", 10.2, 10.0) == ""  # within LANE_POS_TOL_M
    assert lm.check(2, "b_1", 10.0, 60.0) == ""  # the neighbour lane of the same edge
    assert lm.check(2, "a_0", 50.0, 50.0 + BOUNDARY_TOL_M - 0.05) == ""  # the lane before, at the joint
    assert lm.check(0, "b_0", 0.0, 50.0 - BOUNDARY_TOL_M + 0.05) == ""  # the lane after, at the joint


@pytest.mark.parametrize("lane, pos, s, why", [
    ("a_0", 11.5, 10.0, "lane position 11.50 m on lane a_0, not the 10.00 m"),
    ("a_0", 45.0, 10.0, "comes near itself"),  # another point of the same lane, far along it
    ("x_0", 10.0, 10.0, "not its route's lane a_0"),
    ("a_0", 50.0, 51.2, "ends 1.20 m behind its front bumper"),  # SUMO holds it on the lane it has left
    ("c_0", 0.0, 78.8, "starts 1.20 m ahead of its front bumper"),
])
def test_the_check_flags_a_mis_mapped_step(lm, lane, pos, s, why):
    k = lm.locate(s)
    assert why in lm.check(k, lane, pos, s)


def test_the_lane_position_tolerance_grows_to_the_side_of_a_turning_polyline():
    """SUMO takes the nearest point of a lane polyline: 3 m to the outside of a vertex turning 40 degrees the
    bumper's lane position is ambiguous by up to 3 tan(20 deg) = 1.1 m, which the tolerance allows."""
    t = math.radians(40.0)
    shapes = {"a_0": [(0.0, 0.0), (30.0, 0.0), (30.0 + 30.0 * math.cos(t), 30.0 * math.sin(t))]}
    lm = LaneMap.build(straight_path(60.0), ("a_0",), None, shapes.__getitem__, lambda _: 60.0)
    assert lm.tolerance_m(0, 3.0) == pytest.approx(0.5 + 3.0 * math.tan(t / 2.0))
    assert lm.check(0, "a_0", 31.5, 30.0, 3.0) == "" and "lane position" in lm.check(0, "a_0", 31.5, 30.0, 0.0)


def _ring(length_m: float = 100.0, ds_m: float = 0.25):
    """A closed circular path of the given length and the two halves of its circle as lane shapes."""
    from vehiclemodel.path import ReferencePath, circle_path

    r = length_m / (2.0 * math.pi)
    n = int(round(length_m / ds_m))
    grid = circle_path(r, length_m, ds_m).grid[:, :n]  # closed: the point at s = length is the first
    a = np.linspace(-0.5 * math.pi, 1.5 * math.pi, 401)
    pts = [(r * math.cos(t), r + r * math.sin(t)) for t in a]
    shapes = {"a_0": pts[:201], "b_0": pts[200:]}
    return ReferencePath(ds_m, grid, True, {}), shapes


def test_a_circuit_wraps_at_its_seam():
    path, shapes = _ring()
    lm = LaneMap.build(path, ("a_0", "b_0"), None, shapes.__getitem__, lambda _: 50.0)
    assert lm.s_start_m == pytest.approx([0.0, 50.0], abs=0.01) and lm.lap_m == pytest.approx(100.0)
    assert lm.locate(230.0) == 0 and lm.expected_pos(0, 230.0) == pytest.approx(30.0, abs=0.01)
    k = lm.locate(200.2)  # 0.2 m into a_0 on the third lap, SUMO still at the end of b_0 of the second
    assert k == 0 and lm.check(k, "b_0", 50.0, 200.2) == ""
    assert "ends 1.00 m behind" in lm.check(lm.locate(201.0), "b_0", 50.0, 201.0)
    k = lm.locate(199.9)  # and the other way round: SUMO already on a_0
    assert k == 1 and lm.check(k, "a_0", 0.0, 199.9) == ""
