"""No phantom leader (issue 24): on a step the coupling check does not accept, and on the step after, the
leader SUMO reports (and a collision it reports) is not the ego's: the speed cap, the gap, the TTC and the
collision count ignore it. Real SUMO on a tiny netconvert network; one step is mis-mapped on purpose."""

from __future__ import annotations

import math

import numpy as np
import pytest

from netgen import straight_net
from sumo_bridge import runner
from sumo_bridge.sim.loop import run_episode
from sumo_bridge.sim.results import Col
from sumo_bridge.sim.scenario import Scenario
from sumo_bridge.sumo.backend import BG_TYPE, EGO, SumoBackend
from sumo_bridge.sumo.ego import KEEP_ROUTE_HINTED, push_ego

T_BAD = 3.0  # the mis-mapped step [s]
AHEAD_M = 42.0  # where SUMO is told the ego is on that step without a leader in sight (the test then fails)


@pytest.fixture(scope="module")
def net(tmp_path_factory):
    return straight_net(tmp_path_factory.mktemp("phantom"), length_m=900.0, n_edges=3)


class MisMapped(SumoBackend):
    """A 12 m/s car 60 m ahead of the 20 m/s ego. On the step at T_BAD the pose goes into SUMO on top of
    that car, ahead of where the ego is (SUMO then has the ego overlapping that car: a leader with a gap below
    zero, a collision), as a moveToXY that matched the wrong point of a lane would; every other step is
    written as usual. ``raw`` keeps what SUMO itself reported on each step."""

    def __init__(self, **kw):
        super().__init__(**kw)
        self.raw = []
        self._t = -1.0

    def _add_traffic(self, setup, edges):
        self.api.route.add("r_lead", list(edges))
        self.api.vehicle.add("lead", "r_lead", typeID=BG_TYPE, depart="now", departPos="70", departSpeed="12",
                             departLane="0")
        self.api.vehicle.setMaxSpeed("lead", 12.0)
        self.api.vehicle.setSpeedMode("lead", 0)  # it keeps its speed whatever SUMO thinks of the ego

    def _write(self, x, y, psi, vx_mps, s_m):
        k = super()._write(x, y, psi, vx_mps, s_m)
        if abs(self._t - T_BAD) < 1e-6:
            # on top of the car ahead wherever car following has put it by now (the ego follows it from the
            # start): SUMO's gap to it, the ego's minGap and half the car
            lead = self.api.vehicle.getLeader(EGO, 200.0)
            ahead = lead[1] + self.ego_min_gap_m + 2.5 if lead else AHEAD_M
            push_ego(self.api, EGO, x + ahead, y, psi, vx_mps, self.d_bumper, *self.lanes.hint(k),
                     KEEP_ROUTE_HINTED, self.match_m)
        return k

    def step(self, t_s, pose, vx_mps, s_m):
        self._t = round(t_s, 2)
        ctx = super().step(t_s, pose, vx_mps, s_m)
        api = self.api
        self.raw.append((self._t, api.vehicle.getLeader(EGO, self.leader_range_m),
                         sum(1 for c in api.simulation.getCollisions() if EGO in (c.collider, c.victim)), ctx))
        return ctx


@pytest.mark.slow
def test_a_mis_mapped_step_and_the_next_ignore_the_leader_sumo_reports(net):
    sc = Scenario(network=str(net), route="e0,e1,e2", duration_s=4.0, traffic=0)
    setup = runner.prepare(sc)
    be = MisMapped()
    rows, summ = run_episode(setup, be)
    by_t = {t: (lead, n_col, ctx) for t, lead, n_col, ctx in be.raw}
    lead, n_col, bad = by_t[T_BAD]
    # SUMO did see a phantom on that step: the ego on top of the car ahead (so the check below tests something)
    assert lead and lead[0] == "lead" and lead[1] < 0.0
    assert n_col >= 1
    # ... and the run ignored it: no leader, gap, TTC or speed cap from it, no collision counted
    assert "ego's SUMO" in bad.off_route
    after = by_t[round(T_BAD + 0.01, 2)][2]
    assert not after.off_route  # back where it is: accepted, but its leader is still untrusted
    for ctx in (bad, after):
        assert math.isnan(ctx.gap_front_m) and math.isnan(ctx.leader_gap_m) and math.isnan(ctx.ttc_s)
        assert ctx.v_cap_mps == math.inf and ctx.collisions == 0
    assert summ.collisions == 0 and summ.n_off_route_steps == 1 and summ.sumo_coupled is False
    assert summ.min_leader_gap_m > 0.0
    # the steps around it see the real leader, about 60 m ahead (the TTC of an ego closing in at 8 m/s)
    t = rows[:, Col.T_S]
    for tt in (T_BAD - 0.01, T_BAD + 0.02):
        i = int(np.argmin(np.abs(t - tt)))
        assert 20.0 < rows[i, Col.LEADER_GAP_M] < 70.0 and np.isfinite(rows[i, Col.TTC_S])
    i_bad = int(np.argmin(np.abs(t - T_BAD)))
    assert np.isnan(rows[i_bad, Col.LEADER_GAP_M]) and np.isnan(rows[i_bad + 1, Col.LEADER_GAP_M])
