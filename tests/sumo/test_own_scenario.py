"""Issue 16: your own SUMO scenario (demand files, .sumocfg), from/to routing, completion at the route's
end, safety measures and the GUI, against real SUMO on tiny networks built here."""

import json
import math

import pandas as pd
import pytest

from netgen import straight_net
from sumo_bridge.runner import run_to_dir
from sumo_bridge.sim.scenario import Scenario


@pytest.fixture(scope="module")
def short_road(tmp_path_factory):
    return straight_net(tmp_path_factory.mktemp("short"), length_m=400.0, n_edges=2)


def test_driving_to_the_end_of_an_open_route_completes_the_run(short_road, tmp_path):
    sc = Scenario(network=str(short_road), route="e0,e1", duration_s=60.0, traffic=0)
    summ = run_to_dir(sc, tmp_path, plot=False)
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["completed"] is True and saved["end_reason"] == "route_end" and saved["failure_reason"] == ""
    assert saved["failure_time_s"] is None  # NaN: nothing failed
    # it stopped at the route's end (1 m short of the path's end), well before the 60 s duration
    df = pd.read_csv(tmp_path / "timeseries.csv")
    assert df.s_m.iloc[-1] == pytest.approx(summ["route_length_m"] - 1.0, abs=0.5)
    assert summ["t_end_s"] < 30.0 and summ["sumo_coupled"]


def test_leaving_the_road_is_still_a_failure(short_road, tmp_path):
    # 2 m lateral offset on a 3.5 m lane: beyond the half width (1.75 m) at once
    sc = Scenario(network=str(short_road), route="e0,e1", duration_s=10.0, traffic=0, e_y0_m=2.0)
    summ = run_to_dir(sc, tmp_path, plot=False)
    assert summ["completed"] is False and summ["end_reason"] == "left_road"
    assert math.isfinite(summ["failure_time_s"])
