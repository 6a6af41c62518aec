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


# ---------------------------------------------------------------- closed circuits (issue 17)
LAP = [700.0, 250.0, 900.0, 180.0, 520.0]  # one lap of a circuit, 2550 m (about the Spreewaldring)
LAP_LANES = [1, 1, 2, 1, 1]


def _cyclic(a: float, b: float, L: float) -> float:
    d = abs(a - b) % L
    return min(d, L - d)


@pytest.mark.parametrize("n", [1, 20, 60])
def test_circuit_traffic_is_folded_onto_one_lap_for_every_seed(n):
    """On a circuit every start is on one lap, at least 25 m from the ego around the lap (both ways, also
    across the lap's seam) and ``space`` from the next vehicle of its lane around the lap, for every
    seed and ego position (before: spread over the laps + 1 copies of the route, so folded onto the road
    two could coincide or sit 9.5 m from the ego)."""
    L = sum(LAP)
    cum = np.concatenate([[0.0], np.cumsum(LAP)])
    for seed in range(200):
        s_ego = float(np.random.default_rng(seed + 1000).uniform(0.0, 3 * L))  # also beyond the first lap
        starts = place_traffic(n, seed, LAP, LAP_LANES, s_ego, SPACE, lap_m=L)
        assert len(starts) == n
        for s, lane in starts:
            assert 0.0 <= s < L
            j = int(np.searchsorted(cum, s, side="right") - 1)
            assert lane < LAP_LANES[j]
            assert _cyclic(s, s_ego, L) >= EGO_CLEARANCE_M - 1e-9, (seed, s, s_ego)
        for k in range(max(LAP_LANES)):
            s_k = np.sort([s for s, lane in starts if lane == k])
            if len(s_k) > 1:
                gaps = np.diff(np.r_[s_k, s_k[0] + L])  # around the lap, the seam included
                assert gaps.min() >= SPACE - 1e-9, (seed, k)


def test_circuit_capacity_counts_one_lap():
    L = 400.0
    cap = int((L - 2.0 - 2 * EGO_CLEARANCE_M) // SPACE)  # one edge, 1 m clear of its ends, the ego's 50 m out
    assert len(place_traffic(cap, 0, [L], [1], 200.0, SPACE, lap_m=L)) == cap
    with pytest.raises(UserError, match=f"at most {cap} vehicles .* of one lap"):
        place_traffic(cap + 1, 0, [L], [1], 200.0, SPACE, lap_m=L)


def test_lanes_given_as_index_sets_are_the_only_ones_used():
    """Per edge the usable lane indices (e.g. those a car may use): here lane 0 is a bus lane."""
    starts = place_traffic(30, 5, LENGTHS, [(1,), (1,), (1, 2), (1,)], 500.0, SPACE)
    assert len(starts) == 30 and {lane for _, lane in starts} <= {1, 2}
    assert place_traffic(30, 5, LENGTHS, LANES, 500.0, SPACE) == \
        place_traffic(30, 5, LENGTHS, [tuple(range(k)) for k in LANES], 500.0, SPACE)
