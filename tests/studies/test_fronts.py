"""Error-against-effort fronts and the reading of replicates at matched test-set effort, on hand-made tables."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from sumo_bridge.studies.fronts import Axis, at_effort, bracket, endpoint_points, matched_level, median_front

AX = Axis("feedback", "rms_delta_fb_rate_radps", "off")
TESTS = ["t1", "t2", "t3"]


def _tables(laws):
    """Per law a dict seed -> [(effort, error factor), ...] at budgets 0.5, 1, 2: every test scenario has the
    law's effort and error factor x its own difficulty (t1 1, t2 10, t3 100)."""
    eps, runs = [], []
    for law, seeds in laws.items():
        for seed, pts in seeds.items():
            for b, (x, yf) in zip((0.5, 1.0, 2.0), pts):
                gid = f"{law}-{seed}-{b}"
                eps.append({"measure": "fb", "controller": law, "budget": b, "seed": seed, "kind": "polished",
                            "gains_id": gid})
                for k, t in enumerate(TESTS):
                    for noise in ("off", "on"):
                        runs.append({"gains_id": gid, "test": t, "noise": noise, "completed": True,
                                     "rms_delta_fb_rate_radps": x, "rms_y_l_m": yf * 10.0 ** k})
    return pd.DataFrame(runs), pd.DataFrame(eps)


def test_bracket_is_log_linear_and_never_extrapolates():
    k, w = bracket([0.01, 0.02, 0.04], 0.02 * math.sqrt(2))
    assert k == 1 and w == pytest.approx(0.5)
    assert bracket([0.01, 0.02, 0.04], 0.05) is None and bracket([0.01, 0.02, 0.04], 0.005) is None
    assert bracket([0.01, 0.02, 0.04], 0.01) == (0, 0.0)


def test_matched_level_is_the_geometric_mean_inside_both_fronts():
    runs, eps = _tables({"a": {s: [(0.01, 4.0), (0.02, 2.0), (0.04, 1.0)] for s in (1, 2, 3)},
                         "b": {s: [(0.02, 3.0), (0.04, 1.5), (0.08, 1.0)] for s in (1, 2, 3)}})
    pts = endpoint_points(runs, eps, AX)
    fa, fb = median_front(pts, "a"), median_front(pts, "b")
    assert [r["x"] for r in fa] == [0.01, 0.02, 0.04] and fa[0]["y"] == pytest.approx(40.0)  # median over t1-t3
    level = matched_level(fa, fb, 1.0)
    assert level == pytest.approx(math.sqrt(0.02 * 0.04))
    far, _ = _tables({"c": {1: [(1.0, 1.0), (2.0, 1.0), (4.0, 1.0)]}})
    assert matched_level(fa, median_front(endpoint_points(far, _, AX), "c"), 1.0) is None  # no overlap


def test_replicates_are_read_at_the_level_and_a_failure_spreads_to_the_interpolated_run():
    runs, eps = _tables({"a": {1: [(0.01, 4.0), (0.02, 2.0), (0.04, 1.0)], 2: [(0.01, 8.0), (0.02, 4.0), (0.04, 2.0)],
                               9: [(0.001, 1.0), (0.002, 1.0), (0.004, 1.0)]}})
    runs.loc[(runs.gains_id == "a-2-2.0") & (runs.test == "t2") & (runs.noise == "off"), "completed"] = False
    pts = endpoint_points(runs, eps, AX)
    level = 0.02 * math.sqrt(2)  # half way (in log) between budgets 1 and 2
    y, f, used, left = at_effort(runs, pts, AX, "a", level, TESTS)
    assert used == [1, 2] and left == [9]  # seed 9's front never reaches the level
    assert y.shape == (3, 1, 2)
    assert y[0, 0, 0] == pytest.approx(math.sqrt(2.0 * 1.0)) and y[2, 0, 0] == pytest.approx(100 * math.sqrt(2.0))
    assert f[1, 0, 1] and math.isnan(y[1, 0, 1])  # seed 2 failed at budget 2 on t2: no interpolated error there
    assert y[0, 0, 1] == pytest.approx(math.sqrt(4.0 * 2.0)) and not f[0, 0, 1]
    pts_fail = pts[pts.controller == "a"]
    assert int(pts_fail[pts_fail.gains_id == "a-2-2.0"].n_failed.iloc[0]) == 1
