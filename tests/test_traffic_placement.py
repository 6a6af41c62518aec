"""Where background vehicles start (sumo_bridge.sim.traffic.place_traffic): every requested vehicle gets a
start point with room to be inserted at once, clear of the ego, on a lane its edge has; seeded."""

from __future__ import annotations

import numpy as np
import pytest

from sumo_bridge.sim.traffic import EGO_CLEARANCE_M, place_traffic
from sumo_bridge.errors import UserError

SPACE = 8.5  # DEFAULT_VEHTYPE length 5 m + minGap 2.5 m + 1 m
LENGTHS = [400.0, 250.0, 600.0, 300.0]
LANES = [2, 1, 3, 2]


def _edge_of(s):
    cum = np.concatenate([[0.0], np.cumsum(LENGTHS)])
    return int(np.searchsorted(cum, s, side="right") - 1), cum


@pytest.mark.parametrize("n", [1, 7, 60, 150])
def test_every_vehicle_placed_with_room_and_on_an_existing_lane(n):
    s_ego = 500.0
    starts = place_traffic(n, 3, LENGTHS, LANES, s_ego, SPACE)
    assert len(starts) == n
    for s, lane in starts:
        j, cum = _edge_of(s)
        assert lane < LANES[j], (s, lane)
        assert cum[j] + 1.0 - 1e-9 <= s <= cum[j + 1] - 1.0 + 1e-9  # 1 m clear of the edge ends
        assert abs(s - s_ego) >= EGO_CLEARANCE_M - 1e-9
        assert s <= cum[-1] - 20.0 + 1e-9
    for k in range(max(LANES)):
        s_k = np.sort([s for s, lane in starts if lane == k])
        assert np.all(np.diff(s_k) >= SPACE - 1e-9), k


def test_placement_is_seeded():
    a = place_traffic(40, 1, LENGTHS, LANES, 100.0, SPACE)
    assert a == place_traffic(40, 1, LENGTHS, LANES, 100.0, SPACE)
    assert a != place_traffic(40, 2, LENGTHS, LANES, 100.0, SPACE)


def test_too_much_traffic_is_a_clear_error():
    cap = int((300.0 - 2.0 - 20.0) // SPACE)  # one 300 m lane; the ego beyond the route's end
    assert len(place_traffic(cap, 0, [300.0], [1], 1000.0, SPACE)) == cap
    with pytest.raises(UserError, match=f"at most {cap} vehicles"):
        place_traffic(cap + 1, 0, [300.0], [1], 1000.0, SPACE)
