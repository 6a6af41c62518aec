"""The comparison statistics: bootstrap intervals that cover, paired tests that see a planted difference
and not a null one, and the grouped table of a runs.csv."""

from __future__ import annotations

import numpy as np
import pandas as pd

from sumo_bridge.studies.stats import bootstrap_ci, describe, paired
from sumo_bridge.studies.table import make_table


def test_bootstrap_interval_covers_the_true_mean_about_95_percent():
    rng = np.random.default_rng(1)
    hits = 0
    trials = 300
    for k in range(trials):
        x = rng.normal(3.0, 2.0, size=30)
        lo, hi = bootstrap_ci(x, np.mean, n_boot=1000, seed=k)
        hits += lo <= 3.0 <= hi
    assert 0.88 <= hits / trials <= 0.99  # percentile bootstrap at n = 30: slightly under 95 %


def test_bootstrap_is_seeded():
    x = np.random.default_rng(0).lognormal(size=40)
    assert bootstrap_ci(x, seed=5) == bootstrap_ci(x, seed=5)
    assert bootstrap_ci(x, seed=5) != bootstrap_ci(x, seed=6)
    d = describe(x, seed=3)
    assert d["n"] == 40 and d["ci_lo"] < d["mean"] < d["ci_hi"]


def test_paired_test_detects_a_planted_difference_and_not_a_null_one():
    rng = np.random.default_rng(2)
    base = rng.lognormal(-4.0, 0.8, size=30)  # per-scenario difficulty, shared by both laws
    noise = lambda: rng.lognormal(0.0, 0.05, size=30)  # noqa: E731
    a_better = base * 0.8 * noise()  # 20 % smaller on every scenario
    b = base * noise()
    r = paired(a_better, b, seed=0)
    assert r["wilcoxon_p"] < 1e-4
    assert r["ratio_ci_lo"] <= 0.8 <= r["ratio_ci_hi"] and r["ratio_ci_hi"] < 0.9
    assert r["a_smaller_fraction"] > 0.9
    null = paired(base * noise(), base * noise(), seed=0)
    assert null["wilcoxon_p"] > 0.05
    assert null["ratio_ci_lo"] < 1.0 < null["ratio_ci_hi"]


def test_table_groups_in_spec_order_with_intervals_and_a_paired_comparison(tmp_path):
    rng = np.random.default_rng(3)
    rows = []
    for ctrl, scale in (("zeta", 1.0), ("alpha", 0.5)):  # spec order is not alphabetical
        for draw in range(12):
            difficulty = 0.01 * (1 + draw)
            rows.append({"run_id": f"{ctrl}{draw}", "status": "ok", "controller": ctrl, "draw": draw,
                         "gains": f"k={scale}", "completed": draw != 0,
                         "rms_y_l_m": difficulty * scale * rng.lognormal(0, 0.02),
                         "max_abs_e_y_m": 0.1, "rms_delta_fb_rate_radps": 0.02 * scale})
    pd.DataFrame(rows).to_csv(tmp_path / "runs.csv", index=False)
    res = make_table(tmp_path, ["controller"], plot=True, metric="rms_y_l_m", paired_with=("alpha", "zeta"))
    t = pd.read_csv(res["csv"])
    assert list(t.controller) == ["zeta", "alpha"]
    assert list(t.n_runs) == [12, 12] and list(t.n_failed) == [1, 1]
    assert (t.rms_y_l_m_ci_lo < t.rms_y_l_m_mean).all() and (t.rms_y_l_m_mean < t.rms_y_l_m_ci_hi).all()
    p = res["paired"]
    assert p["pair_on"] == ["draw"] and p["n_pairs"] == 12  # gains differ: not a pairing key
    assert abs(p["median_ratio"] - 0.5) < 0.02 and p["wilcoxon_p"] < 0.01
    assert "±" in res["markdown"] and res["png"].is_file()
