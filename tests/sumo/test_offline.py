"""The offline fast path: without traffic, a run without SUMO gives the lateral errors of the co-simulated
run (SUMO only mirrors the ego then), so studies without traffic may skip SUMO (``backend = auto``)."""

from __future__ import annotations

import numpy as np
import pytest

from netgen import circle_arc_net
from sumo_bridge.runner import backend_for, run_scenario
from sumo_bridge.sim.results import TRAFFIC_COLUMNS, Col
from sumo_bridge.sim.scenario import Scenario

MODEL_COLS = [c for c in Col if c.name.lower() not in (*TRAFFIC_COLUMNS, "v_cap_mps")]  # the model's columns


@pytest.fixture(scope="module")
def arc_net(tmp_path_factory):
    return circle_arc_net(tmp_path_factory.mktemp("arc"), radius_m=100.0)


@pytest.mark.parametrize("controller, config", [("st-smc", "realistic"), ("asmc-dob", "paper")])
def test_offline_and_sumo_give_the_same_lateral_errors_without_traffic(arc_net, controller, config):
    sc = Scenario(network=str(arc_net), route="e0,e1,e2,e3", controller=controller, config=config, traffic=0,
                  duration_s=4.0 if config == "realistic" else 0.5, e_y0_m=0.3)
    _, rows_sumo, s_sumo = run_scenario(sc, backend="libsumo")
    _, rows_off, s_off = run_scenario(sc, backend="none")
    assert s_sumo["completed"] and s_off["completed"]
    assert s_sumo["max_sumo_drift_m"] < 1e-9  # SUMO did mirror the ego
    assert np.max(np.abs(rows_sumo[:, Col.E_Y_M] - rows_off[:, Col.E_Y_M])) <= 1e-9
    assert np.max(np.abs(rows_sumo[:, Col.Y_L_M] - rows_off[:, Col.Y_L_M])) <= 1e-9
    # in fact the whole model side is the same to the last bit
    assert np.array_equal(rows_sumo[:, MODEL_COLS], rows_off[:, MODEL_COLS], equal_nan=True)
    assert np.all(np.isnan(rows_off[1:, Col.SUMO_X_M]))  # offline: no SUMO columns
    for k in ("max_abs_e_y_m", "rms_e_y_m", "max_abs_y_l_m", "rms_delta_rad"):
        assert s_sumo[k] == s_off[k]


def test_auto_runs_offline_only_without_traffic(arc_net):
    assert backend_for(Scenario(traffic=0), "auto") == "none"
    assert backend_for(Scenario(traffic=5), "auto") == "libsumo"
    assert backend_for(Scenario(traffic=0), "traci") == "traci"
    sc = Scenario(network=str(arc_net), route="e0,e1,e2,e3", traffic=0, duration_s=0.5)
    _, _, summ = run_scenario(sc, backend="auto")  # as `lateral-study run --backend auto`
    assert summ["completed"] and summ["max_sumo_drift_m"] != summ["max_sumo_drift_m"]  # NaN: no SUMO
