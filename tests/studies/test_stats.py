"""The comparison statistics: bootstrap intervals that cover, paired tests that see a planted difference
and not a null one, and the grouped table of a runs.csv."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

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


def test_monte_carlo_section_of_a_batch_spec_draws_the_same_for_every_controller(tmp_path):
    from sumo_bridge.errors import UserError
    from sumo_bridge.studies.spec import load_study, param_value

    spec = tmp_path / "mc.toml"
    spec.write_text("""
[scenario]
traffic = 0
duration_s = 5.0
[sweep]
controller = ["st-smc", "afsmc-dob"]
[monte_carlo]
n = 4
seed = 11
[monte_carlo.sample]
"plant.mass_kg" = { uniform = [0.8, 1.2] }
mu = { normal = [0.8, 0.05] }
""")
    st = load_study(spec)
    assert st.n_runs == 8 and st.param_keys[-3:] == ("plant.mass_kg", "mu", "draw")
    by = {}
    for r in st.runs:
        by.setdefault(param_value(r, "draw"), set()).add((r.scenario.plant, r.scenario.mu))
    assert sorted(by) == [0, 1, 2, 3] and all(len(v) == 1 for v in by.values())  # paired: one draw, one plant
    again = load_study(spec)
    assert [r.run_id for r in again.runs] == [r.run_id for r in st.runs]  # seeded
    masses = [dict(r.scenario.plant)["mass_kg"] for r in st.runs[:4]]
    assert all(0.8 <= m <= 1.2 for m in masses) and len(set(masses)) == 4
    spec.write_text(spec.read_text().replace('mu = { normal = [0.8, 0.05] }', 'mu = { lognormal = [0, 1] }'))
    with pytest.raises(UserError, match=r"normal = \[mean, std\]"):
        load_study(spec)


def test_tuned_gains_at_a_search_bound_are_flagged():
    """The fair report flags a tuned gain at the edge of its range (the optimum may lie beyond it); log-scaled
    gains are judged on their log10 range."""
    from sumo_bridge.studies.fair_report import at_bounds
    from sumo_bridge.studies.tune import Bound

    bounds = (Bound("c_1ps", 1.0, 20.0, log=True), Bound("k", 0.0, 10.0, log=False))
    assert at_bounds("c_1ps=19.9;k=5", bounds) == ["c_1ps (upper 20)"]
    assert at_bounds("c_1ps=1.01;k=0.1", bounds) == ["c_1ps (lower 1)", "k (lower 0)"]
    assert at_bounds("c_1ps=4.6;k=9.7", bounds) == []  # 9.7 is 3 % of the range from 10
    assert at_bounds("c_1ps=18.2;other=1", bounds) == []  # log10(20/18.2) is 3 % of log10(20)


def test_an_ablation_is_compared_with_the_same_seeds_gains():
    """The distance of an ablation variant from the proposed law pairs each test scenario and seed (the variant
    runs with that seed's tuned gains), and leaves out pairs where either run failed."""
    import pandas as pd

    from sumo_bridge.studies.fair_report import FUZZY_OFF
    from sumo_bridge.studies.fair_sections import variant_distance

    rows = []
    for seed, (fa, fo) in enumerate([(1.0, 1.01), (2.0, 2.2), (4.0, 3.98)]):
        rows += [{"variant": "afsmc-dob", "test": "a", "tune_seed": seed, "rms_y_l_m": fa, "completed": True},
                 {"variant": FUZZY_OFF, "test": "a", "tune_seed": seed, "rms_y_l_m": fo, "completed": True}]
    rows += [{"variant": "afsmc-dob", "test": "b", "tune_seed": 0, "rms_y_l_m": 1.0, "completed": True},
             {"variant": FUZZY_OFF, "test": "b", "tune_seed": 0, "rms_y_l_m": 1e-6, "completed": False}]
    dist, n = variant_distance(pd.DataFrame(rows), "afsmc-dob", FUZZY_OFF)
    assert n == 3 and abs(dist - 0.01) < 1e-12  # |ratio - 1| = 0.01, 0.1, 0.005: median 0.01; the failure left out
