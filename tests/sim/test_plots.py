"""The run's figure: its title (issue 27: times to 0.01 s, a long failure reason wrapped inside the figure);
on a route with signals or junctions to yield at, a fourth panel with the speed over the next link's state
(issue 25); elsewhere the three panels as before."""

from __future__ import annotations

import json

import matplotlib.image as mpimg
import numpy as np
import pandas as pd

from sumo_bridge.sim.plots import plot_run, run_title
from sumo_bridge.sim.results import TIMESERIES_COLUMNS, Col, write_timeseries


def test_a_failed_runs_title_rounds_the_time_and_fits_the_figure(tmp_path):
    t = np.arange(0, 44.18, 0.01)
    df = pd.DataFrame({c: np.zeros(len(t)) for c in TIMESERIES_COLUMNS})
    df["t_s"] = t
    df.to_csv(tmp_path / "timeseries.csv", index=False)
    summ = {"controller": "afsmc-dob", "config": "realistic", "network": "sumocfg /a/long/path/to/my/own/scenario.sumocfg",
            "completed": False, "failure_time_s": 44.178000000000004,
            "failure_reason": "left the road (|e_y| beyond the lane) after the sharp turn of the loop, in traffic"}
    (tmp_path / "summary.json").write_text(json.dumps(summ))
    title = run_title(summ)
    assert "t = 44.18 s" in title and "44.178" not in title and title.count("\n") >= 1
    assert all(len(line) <= 95 for line in title.splitlines())
    out = plot_run(tmp_path)
    import matplotlib.image as mpimg

    img = mpimg.imread(out)
    top = img[:6]  # the title starts below the figure's top edge: no text is cut there
    assert np.allclose(top[..., :3], 1.0)
    assert run_title({"controller": "st-smc", "config": "paper", "network": "paper_track", "completed": True}) \
        == "st-smc [paper] on paper_track"


def _run_dir(tmp_path, states):
    n = len(states)
    rows = np.zeros((n, len(TIMESERIES_COLUMNS)))
    rows[:, Col.T_S] = np.arange(n) * 0.01
    rows[:, Col.VX_MPS] = np.linspace(10.0, 0.0, n)
    rows[:, Col.NEXT_LINK_STATE] = states
    rows[:, Col.NEXT_LINK_M] = np.where(np.isnan(states), np.nan, 50.0)
    write_timeseries(tmp_path / "timeseries.csv", rows)
    return tmp_path


def test_a_run_with_link_states_gets_the_speed_panel_over_them(tmp_path):
    states = np.r_[np.full(100, np.nan), np.zeros(100), np.full(100, 3.0), np.full(200, 4.0)]
    with_links = mpimg.imread(plot_run(_run_dir(tmp_path / "a", states)))
    without = mpimg.imread(plot_run(_run_dir(tmp_path / "b", np.full(500, np.nan))))
    assert with_links.shape[0] == 1100 and without.shape[0] == 825  # 10 and 7.5 inches at 110 dpi
    # the red band of the last 200 steps is drawn in the bottom panel
    bottom = with_links[800:1050, :, :3]
    assert ((bottom[..., 0] > 0.9) & (bottom[..., 1] < 0.85) & (bottom[..., 1] > 0.7)).sum() > 1000
