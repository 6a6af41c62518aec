"""Known libsumo behaviour (SUMO 1.28) that the README's Traffic section reports: on the paper track's first
curved hold (edges e000a... of 9-12 m after a 117 m one), a vehicle whose speed is set every step with
``vehicle.setSpeed`` (as the write-back does, ``sumo_bridge/sumo/ego.py``) gets its leader from
``vehicle.getLeader(ego, 1000)`` two edges on (about 123 m) but not six edges on (about 159 m); with
``setPreviousSpeed`` instead, the car six edges on is found. (On a straight chain of edges, the same
set-up finds leaders 800 m on: the limit depends on the road, not only on the edge count.) This pins the
measurement down, so a SUMO release that changes it shows up here."""

from __future__ import annotations

import math

import pytest

from sumo_bridge.package_data import networks_dir

NET = networks_dir() / "paper_track" / "paper_track.net.xml"


def _leader_after_moves(k: int, setter: str):
    """The ego at the start of the paper track, a car k edges on; four steps of moveToXY (keepRoute 2, as
    the write-back) plus the speed setter; returns getLeader(ego, 1000) at insertion and after them."""
    import libsumo as t

    t.start(["sumo", "-n", str(NET), "--no-step-log", "true", "--step-length", "0.01",
             "--lateral-resolution", "0.8", "--time-to-teleport", "-1", "--no-warnings", "true"])
    try:
        edges = sorted(e for e in t.edge.getIDList() if not e.startswith(":"))[:30]
        t.route.add("r", edges)
        t.route.add("rb", edges[k:])
        t.vehicle.add("b", "rb", departPos="1", departSpeed="10")
        t.vehicle.add("ego", "r", depart="now", departPos="0", departSpeed="0", departLane="0")
        t.vehicle.setSpeedMode("ego", 0)
        t.vehicle.setLaneChangeMode("ego", 0)
        t.simulationStep()
        seen_at_insert = t.vehicle.getLeader("ego", 1000.0)
        x, y = t.vehicle.getPosition("ego")
        angle = t.vehicle.getAngle("ego")
        for _ in range(4):
            x += 0.139 * math.sin(math.radians(angle))
            y += 0.139 * math.cos(math.radians(angle))
            t.vehicle.moveToXY("ego", edges[0], 0, x, y, angle, 2, 2.0)
            getattr(t.vehicle, setter)("ego", 13.9)
            t.simulationStep()
        return seen_at_insert, t.vehicle.getLeader("ego", 1000.0)
    finally:
        t.close()


@pytest.mark.slow
def test_get_leader_misses_a_car_six_edges_on_when_the_speed_is_set_each_step():
    at_insert, far = _leader_after_moves(6, "setSpeed")
    assert at_insert and at_insert[0] == "b" and 150.0 < at_insert[1] < 170.0  # it is there, 159 m on
    assert not far  # ... and not reported once the ego's speed is set each step
    _at, near = _leader_after_moves(2, "setSpeed")
    assert near and near[0] == "b" and 110.0 < near[1] < 135.0  # two edges on it is
    _at, with_previous = _leader_after_moves(6, "setPreviousSpeed")
    assert with_previous and with_previous[0] == "b"  # with setPreviousSpeed the car six edges on is seen
