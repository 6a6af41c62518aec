"""The ego obeys the road (issue 25): it stops before a red signal's stop line and goes at green, yields on a
link without priority while a foe approaches, and every crossing is checked from SUMO's link states (with
the rules ignored, the same runs report the violation). Real SUMO on netconvert-built crossings
(``netgen.cross_net``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from netgen import cross_net
from sumo_bridge import runner
from sumo_bridge.sim.loop import run_episode
from sumo_bridge.sim.results import Col
from sumo_bridge.sim.scenario import Scenario
from sumo_bridge.sumo.backend import SumoBackend
from sumo_bridge.sumo.rules import STATE_CODES, brake_gap_m, state_code

# W -> J: green 10 s, yellow 3 s, red 20 s (from 13 s), then green again at 36 s; the ego at 13.89 m/s reaches
# the stop line at about 20 s, in the red
PHASES = [(10, "rrGG"), (3, "rryy"), (20, "GGrr"), (3, "yyrr"), (30, "rrGG")]
RED_S, GREEN_S = 13.0, 36.0
DECEL = 4.5  # SUMO's default car (the ego's vType is a copy of DEFAULT_VEHTYPE)


@pytest.fixture(scope="module")
def signal_net(tmp_path_factory):
    return cross_net(tmp_path_factory.mktemp("signal"), phases=PHASES)


def _run(sc: Scenario, backend=None):
    rows, summ = run_episode(runner.prepare(sc), backend or SumoBackend())
    return rows, summ


def test_state_codes_follow_sumo_link_states():
    assert [state_code(c) for c in "GMO"] == [STATE_CODES["priority"]] * 3
    assert [state_code(c) for c in "gm=o"] == [STATE_CODES["yield"]] * 4
    assert [state_code(c) for c in "sw"] == [STATE_CODES["stop"]] * 2
    assert [state_code(c) for c in "yY"] == [STATE_CODES["yellow"]] * 2
    assert [state_code(c) for c in "ru"] == [STATE_CODES["red"]] * 2


def test_brake_gap_is_sumos_euler_braking_distance():
    # SUMO's Euler update: the speed drops by decel * step each step and the car moves at the new speed
    v, b, dt = 13.89, 4.5, 0.01
    d, x = 0.0, v
    while x > 0:
        x = max(x - b * dt, 0.0)
        d += x * dt
    assert brake_gap_m(v, b, dt) == pytest.approx(d, abs=1e-9)
    assert brake_gap_m(v, b, dt) == pytest.approx(v * v / (2 * b) - v * dt / 2, abs=b * dt * dt)
    assert brake_gap_m(0.0, b, dt) == 0.0


@pytest.mark.slow
def test_the_ego_stops_before_a_red_stop_line_and_goes_at_green(signal_net):
    rows, s = _run(Scenario(network=str(signal_net), route="WJ,JE", duration_s=45.0, traffic=0))
    t, v = rows[:, Col.T_S], rows[:, Col.VX_MPS]
    assert s.completed and s.traffic_rules == "obeyed"
    assert s.red_light_violations == 0 and s.right_of_way_violations == 0 and s.traffic_violations == ""
    assert math.isnan(s.first_red_light_violation_s)
    stopped = v == 0.0
    assert stopped.any(), "the ego never came to rest"
    t_stop, t_go = t[stopped][0], t[stopped][-1]
    assert RED_S < t_stop < GREEN_S and GREEN_S - 0.02 <= t_go <= GREEN_S + 0.1  # it goes at green
    i = np.argmax(stopped)
    # at rest SUMO's stopping point, 1 m before the line (jmStoplineGap), the signal red
    assert rows[i, Col.NEXT_LINK_STATE] == STATE_CODES["red"]
    assert rows[i, Col.NEXT_LINK_M] == pytest.approx(1.0, abs=0.05)
    # braking no harder than SUMO's driver: the vType's decel per SUMO step
    assert np.diff(v).min() / 0.01 >= -DECEL - 1e-3
    # it drives on after the green: past the junction at the end
    assert rows[-1, Col.S_M] > 300.0 and v[-1] > 5.0
    # the plant followed the path through the stop and the start (a straight road: sub-mm)
    assert s.max_abs_e_y_m < 1e-3 and s.sumo_coupled


@pytest.mark.slow
def test_with_the_rules_off_the_same_run_reports_one_red_light_violation(signal_net):
    rows, s = _run(Scenario(network=str(signal_net), route="WJ,JE", duration_s=45.0, traffic=0,
                            ignore_traffic_rules=True))
    assert s.traffic_rules == "ignored"
    assert rows[:, Col.VX_MPS].min() > 13.0  # it did not brake
    assert s.red_light_violations == 1 and s.right_of_way_violations == 0
    assert RED_S < s.first_red_light_violation_s < GREEN_S
    assert "red" in s.traffic_violations and "junction J" in s.traffic_violations


@pytest.fixture(scope="module")
def priority_net(tmp_path_factory):
    """The crossing without a signal (NJ yields to WJ) and a foe on WJ timed to reach J with the ego."""
    d = tmp_path_factory.mktemp("priority")
    net = cross_net(d, junction="priority")
    foe = d / "foe.rou.xml"
    foe.write_text('<routes><vType id="foe_t" sigma="0" speedFactor="1" speedDev="0"/>'
                   '<vehicle id="foe" type="foe_t" depart="0" departPos="5" departSpeed="13.89">'
                   '<route edges="WJ JE"/></vehicle></routes>')
    return net, foe


class _Watch(SumoBackend):
    """Records where the foe is after every step: (t, its lane, its speed)."""

    def start(self, setup, pose0):
        self.foe_at = []
        super().start(setup, pose0)

    def step(self, t_s, pose, vx_mps, s_m):
        ctx = super().step(t_s, pose, vx_mps, s_m)
        if "foe" in self.api.vehicle.getIDList():
            self.foe_at.append((round(ctx.sumo_time_s, 2), self.api.vehicle.getLaneID("foe")))
        return ctx


@pytest.mark.slow
@pytest.mark.parametrize("ignore", [False, True])
def test_on_a_link_without_priority_the_ego_yields_to_an_approaching_foe(priority_net, ignore):
    net, foe = priority_net
    be = _Watch()
    # traffic=0: only the foe (a Scenario built here keeps the synthetic traffic's default of 20 beside
    # routes; one of those on NJ would lead the ego and make it brake whatever the rules)
    rows, s = _run(Scenario(network=str(net), route="NJ,JS", routes=str(foe), duration_s=30.0, traffic=0,
                            ignore_traffic_rules=ignore), be)
    assert be.leader_ids == set()
    t, v = rows[:, Col.T_S], rows[:, Col.VX_MPS]
    on_junction = [tt for tt, lane in be.foe_at if lane.startswith(":J")]
    assert on_junction, "the foe never crossed J (so the test tests nothing)"
    foe_in = on_junction[0]
    # the ego enters J on the step after the last one that still had J's link ahead (next_link_m finite)
    ego_in = float(t[np.nonzero(np.isfinite(rows[:, Col.NEXT_LINK_M]))[0][-1] + 1])
    assert s.collisions == 0
    v = v[t <= ego_in]  # the approach
    if ignore:
        assert v.min() > 13.0 and ego_in < foe_in  # straight through, ahead of the foe
        assert s.right_of_way_violations == 1 and "without priority (m)" in s.traffic_violations
        assert "foe approaching" in s.traffic_violations
    else:
        assert v.min() < 8.0  # it gave way: braked for the foe (SUMO's own driver brakes to 3.4 m/s here)
        assert ego_in > foe_in  # and entered after the foe
        assert s.right_of_way_violations == 0 and s.red_light_violations == 0
        assert np.diff(v).min() / 0.01 >= -DECEL - 1e-3
        # the state of its link meanwhile: yield (no priority)
        assert (rows[:, Col.NEXT_LINK_STATE] == STATE_CODES["yield"]).any()


@pytest.mark.slow
def test_a_route_without_signals_or_junction_conflicts_reads_no_links(tmp_path):
    """The paper track's kind of road (every junction a plain continuation, state M): nothing is watched,
    the columns stay NaN, the run is as before (no libsumo call added per step)."""
    from netgen import straight_net

    net = straight_net(tmp_path, length_m=400.0, n_edges=3)
    rows, s = _run(Scenario(network=str(net), route="e0,e1,e2", duration_s=5.0, traffic=0))
    assert np.isnan(rows[:, Col.NEXT_LINK_STATE]).all() and np.isnan(rows[:, Col.NEXT_LINK_M]).all()
    assert s.traffic_rules == "obeyed" and s.red_light_violations == 0


@pytest.fixture(scope="module")
def curve_signal_net(tmp_path_factory):
    """The signalised crossing with WJ ending in a 40 m left-hand curve: the ego stops at the red in it."""
    return cross_net(tmp_path_factory.mktemp("curve"), phases=PHASES, approach_radius_m=40.0)


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["st-smc", "afsmc-dob"])
def test_a_law_at_rest_steers_the_kinematic_curve_and_drives_off_on_the_path(curve_signal_net, controller):
    """Low speed (docs/model.md 1.2, Low speed): below 1 m/s the applied command is the path's kinematic
    steering atan(L kappa) (the law's integrators and observers stand still with the car), so the wheels
    stay on the curve while the ego waits at the red in it, and the law takes over again as it drives off:
    the lateral error stays what it is at speed."""
    from vehiclemodel.dynamics import V_KIN_LO_MPS
    from vehiclemodel.params import VehicleParams

    rows, s = _run(Scenario(network=str(curve_signal_net), route="WJ,JE", duration_s=45.0, traffic=0,
                            controller=controller, config="realistic"))
    v = rows[:, Col.VX_MPS]
    assert s.completed and s.red_light_violations == 0 and s.right_of_way_violations == 0
    slow = v < V_KIN_LO_MPS
    assert slow.sum() > 1000 and (v == 0.0).sum() > 1000  # it waited (more than 10 s) in the curve
    kappa = rows[slow, Col.KAPPA_1PM]
    assert np.abs(kappa).min() > 0.5 / 40.0  # (in the curve, not on the straight before it or past it)
    L = VehicleParams().lf_m + VehicleParams().lr_m
    np.testing.assert_allclose(rows[slow, Col.DELTA_CMD_RAD], np.arctan(L * kappa), atol=1e-4)
    # at rest the pose does not move, and after the start the error is as small as on the way in
    rest = v == 0.0
    assert np.ptp(rows[rest, Col.E_Y_M]) == 0.0 and np.ptp(rows[rest, Col.S_M]) == 0.0
    i_go = np.nonzero(rest)[0][-1]
    e_in = np.abs(rows[:i_go, Col.E_Y_M]).max()
    assert np.abs(rows[i_go:, Col.E_Y_M]).max() < max(2.0 * e_in, 0.05)
    assert s.max_abs_e_y_m < 0.3


@pytest.mark.slow
def test_at_a_stop_sign_the_ego_halts_before_it_drives_on(tmp_path):
    """NJ has a stop sign (``s``) and no foe comes: SUMO reports the link closed until the ego has halted
    (its waiting time, below SUMO's 0.1 m/s halting speed, MSLink::opened), so the ego comes to a halt
    before the line and then crosses, with no violation."""
    net = cross_net(tmp_path, junction="priority_stop")
    rows, s = _run(Scenario(network=str(net), route="NJ,JS", duration_s=30.0, traffic=0))
    v, state = rows[:, Col.VX_MPS], rows[:, Col.NEXT_LINK_STATE]
    assert (state == STATE_CODES["stop"]).any()
    i = int(np.argmin(v))
    assert v[i] < 0.1 and rows[i, Col.NEXT_LINK_STATE] == STATE_CODES["stop"] and rows[i, Col.NEXT_LINK_M] < 1.0
    assert np.isnan(rows[-1, Col.NEXT_LINK_M]) and rows[-1, Col.S_M] > rows[i, Col.S_M] + 20.0  # then through J
    assert s.completed and s.right_of_way_violations == 0 and s.red_light_violations == 0
