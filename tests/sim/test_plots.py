"""The run figure's title (issue 27): times to 0.01 s, and a long failure reason wrapped inside the figure."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from sumo_bridge.sim.plots import plot_run, run_title
from sumo_bridge.sim.results import TIMESERIES_COLUMNS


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
