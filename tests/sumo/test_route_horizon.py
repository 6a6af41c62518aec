"""The ego's SUMO route is kept to a horizon ahead of it; an edge longer than the horizon must still be
followed by the next one, or SUMO keeps the ego on the long edge's end (its position right, its lane and
edge wrong, so the traffic would not see it) for the rest of the run."""

from __future__ import annotations


from netgen import straight_net
from sumo_bridge.runner import prepare
from sumo_bridge.sim.loop import run_episode
from sumo_bridge.sim.scenario import Scenario
from sumo_bridge.sumo.backend import EGO, SumoBackend


class _RoadLog(SumoBackend):
    """The real backend, recording the edge SUMO puts the ego on after each step."""

    def step(self, t_s, pose, vx_mps, s_m):
        ctx = super().step(t_s, pose, vx_mps, s_m)
        road = self.api.vehicle.getRoadID(EGO)
        if not road.startswith(":") and (not self.roads or self.roads[-1] != road):
            self.roads.append(road)
        return ctx


def test_the_ego_leaves_an_edge_longer_than_the_route_horizon(tmp_path, monkeypatch):
    net = straight_net(tmp_path, length_m=360.0, n_edges=3, speed_mps=20.0)  # three 120 m edges
    monkeypatch.setattr(SumoBackend, "ROUTE_HORIZON_M", 50.0)  # shorter than every edge
    sc = Scenario(network=str(net), route="e0,e1,e2", traffic=0, duration_s=12.0, controller="stanley")
    backend = _RoadLog()
    backend.roads = []
    _rows, summ = run_episode(prepare(sc), backend)
    assert summ.completed and summ.max_sumo_drift_m < 1e-6
    assert backend.roads[:3] == ["e0", "e1", "e2"], backend.roads
