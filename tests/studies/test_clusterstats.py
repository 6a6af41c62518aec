"""The third edition's statistics (sumo_bridge.studies.clusterstats) on hand-made tables: the cluster
bootstrap and the log-ratio test against scipy, the noise variants as one cluster, the two-level bootstrap
against a brute-force loop, failures as their own outcome, Holm's adjustment and the replicate rule."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from sumo_bridge.studies.clusterstats import (arrays_from_frame, cluster_bootstrap, compare, failure_verdict, holm,
                                              two_level_draws, verdict)

# eight scenarios, the rms y_L [m] of two laws (one tuning each, one variant): errors span three decades,
# as on a real test set, and A is smaller on six of them
A8 = np.array([9.1e-5, 0.0012, 0.041, 0.0035, 0.14, 0.0462, 0.0283, 0.251])
B8 = np.array([8.8e-5, 0.0015, 0.044, 0.0133, 0.326, 0.0476, 0.0306, 0.392])


def _scipy_percentile(values, seed, n=4000):
    res = stats.bootstrap((np.asarray(values),), np.mean, n_resamples=n, method="percentile",
                          rng=np.random.default_rng(seed), vectorized=True)
    return res.confidence_interval.low, res.confidence_interval.high


def test_the_cluster_bootstrap_draws_as_scipy_does():
    d = np.log(A8 / B8)
    for seed in (0, 3, 11):
        lo, hi = cluster_bootstrap(d, seed=seed)
        slo, shi = _scipy_percentile(d, seed)
        assert lo == pytest.approx(slo, rel=1e-13, abs=1e-15) and hi == pytest.approx(shi, rel=1e-13, abs=1e-15)


def test_one_tuning_one_variant_is_the_log_ratio_test_of_scipy():
    """With one replicate and one variant, compare() is the geometric-mean ratio, scipy's percentile bootstrap
    of the log ratios and scipy's Wilcoxon signed-rank test of the log ratios (not of the raw differences)."""
    c = compare(A8[:, None, None], B8[:, None, None], seed=5)
    d = np.log(A8 / B8)
    assert c.ratio == pytest.approx(math.exp(d.mean()), rel=1e-12)
    slo, shi = _scipy_percentile(d, 5)
    assert c.ci_lo == pytest.approx(math.exp(slo), rel=1e-12) and c.ci_hi == pytest.approx(math.exp(shi), rel=1e-12)
    assert c.p == pytest.approx(stats.wilcoxon(d).pvalue, rel=1e-12)
    # on raw differences the 0.25 m scenario would dominate; on log ratios each scenario weighs the same
    assert stats.wilcoxon(A8 - B8).pvalue != pytest.approx(c.p)
    assert c.n_clusters == 8 and c.n_cells == 8 and c.failed_a == 0 and c.fail_p == 1.0


def test_the_noise_variants_of_a_scenario_are_one_cluster():
    """Two variants per scenario (noise off, on): the test has 8 clusters, not 16 pairs; each cluster's log
    ratio is the mean of its two cells', and the interval resamples those 8."""
    rng = np.random.default_rng(1)
    on_a, on_b = A8 * rng.lognormal(0, 0.05, 8), B8 * rng.lognormal(0, 0.05, 8)
    ya = np.stack([A8, on_a], axis=1)[:, :, None]
    yb = np.stack([B8, on_b], axis=1)[:, :, None]
    c = compare(ya, yb, seed=2)
    d = 0.5 * (np.log(A8 / B8) + np.log(on_a / on_b))
    assert c.n_clusters == 8 and c.n_cells == 16
    assert np.allclose(c.cluster_log_ratios, d, rtol=1e-12)
    assert c.p == pytest.approx(stats.wilcoxon(d).pvalue, rel=1e-12)
    slo, shi = _scipy_percentile(d, 2)
    assert c.ci_lo == pytest.approx(math.exp(slo), rel=1e-12) and c.ci_hi == pytest.approx(math.exp(shi), rel=1e-12)
    as_pairs = stats.wilcoxon(np.concatenate([np.log(A8 / B8), np.log(on_a / on_b)])).pvalue
    assert as_pairs < c.p  # 16 "independent" pairs would claim more than the 8 scenarios hold


def test_the_two_level_bootstrap_equals_a_brute_force_loop():
    """Each draw resamples the scenarios, then A's and B's replicates (one draw for all scenarios)."""
    rng = np.random.default_rng(4)
    s, v, ra, rb = 6, 2, 3, 4
    la, lb = rng.normal(-3, 1, (s, v, ra)), rng.normal(-3, 1, (s, v, rb))
    used = np.ones((s, v), bool)
    used[2, 1] = False
    la[2, 1], lb[2, 1] = np.nan, np.nan
    n = 300
    fast = two_level_draws(la, lb, used, n_boot=n, seed=9)
    g = np.random.default_rng(9)
    idx = g.integers(0, s, (n, s))
    ia, ib = g.integers(0, ra, (n, ra)), g.integers(0, rb, (n, rb))
    slow = []
    for k in range(n):
        per = []
        for c in idx[k]:
            cells = [np.mean(la[c, j, ia[k]]) - np.mean(lb[c, j, ib[k]]) for j in range(v) if used[c, j]]
            per.append(np.mean(cells))
        slow.append(np.mean(per))
    assert np.allclose(fast, slow, rtol=1e-12, atol=1e-12)


def test_tuning_luck_widens_the_interval():
    """Law A's five tunings land 0.7-1.4x apart (seed luck), everything else equal: the two-level interval is
    wider than the interval of the scenarios alone; with identical tunings the two coincide."""
    rng = np.random.default_rng(6)
    base = rng.lognormal(-4, 1, 12)
    luck = np.array([0.7, 0.85, 1.0, 1.2, 1.4])
    ya = (base[:, None] * 0.9)[:, None, :] * luck[None, None, :] * rng.lognormal(0, 0.02, (12, 1, 5))
    yb = base[:, None, None] * rng.lognormal(0, 0.02, (12, 1, 5))
    two = compare(ya, yb, seed=1)
    d = two.cluster_log_ratios
    one_lo, one_hi = cluster_bootstrap(d, seed=1)
    assert (math.log(two.ci_hi) - math.log(two.ci_lo)) > 1.5 * (one_hi - one_lo)
    assert two.spread_a == pytest.approx(2.0, rel=0.05) and two.spread_b < 1.1
    same = compare(np.repeat(ya[:, :, :1], 5, axis=2), np.repeat(yb[:, :, :1], 5, axis=2), seed=1)
    single = compare(ya[:, :, :1], yb[:, :, :1], seed=1)
    assert same.ci_lo == pytest.approx(single.ci_lo, rel=1e-12) and same.ci_hi == pytest.approx(single.ci_hi, rel=1e-12)


def test_a_failure_is_counted_as_a_failure_and_never_enters_the_ratio():
    """A lane exit truncates a run's rms (here 1e-6 m after 0.3 s): it is a failure of A in that scenario, its
    rms does not enter the ratio, and the cell leaves the error outcome for both laws."""
    ya, yb = A8.copy(), B8.copy()
    fa = np.zeros(8, bool)
    ya[4], fa[4] = 1e-6, True  # the truncated rms of a run that left the road
    c = compare(ya[:, None, None], yb[:, None, None], fa[:, None, None], seed=0)
    keep = np.arange(8) != 4
    ref = compare(A8[keep, None, None], B8[keep, None, None], seed=0)
    assert c.ratio == pytest.approx(ref.ratio, rel=1e-12) and c.p == pytest.approx(ref.p, rel=1e-12)
    assert c.n_clusters == 7 and c.failed_a == 1 and c.failed_b == 0
    assert (c.fail_discordant, c.fail_a_more) == (1, 1) and c.fail_p == 1.0  # one discordant scenario
    assert c.ratio > 0.5  # the truncated 1e-6 m would have made A look 1e5 times better there


def test_the_failure_outcome_is_an_exact_test_over_scenarios():
    """Per scenario, the share of failed runs (variants x tunings); the discordant scenarios go to scipy's exact
    binomial test."""
    s, v, r = 10, 2, 3
    fa, fb = np.zeros((s, v, r), bool), np.zeros((s, v, r), bool)
    for k in range(7):  # A fails more in 7 scenarios (one run out of six, or more)
        fa[k, k % 2, : 1 + k % 3] = True
    fb[8, 0, 0] = True  # B fails more in one
    fa[9, 0, 0] = fb[9, 1, 2] = True  # a tie: not discordant
    y = np.full((s, v, r), 0.01)
    c = compare(y, y, fa, fb)
    assert (c.fail_discordant, c.fail_a_more) == (8, 7)
    assert c.fail_p == pytest.approx(stats.binomtest(7, 8, 0.5).pvalue, rel=1e-12)
    assert c.failed_a == int(fa.sum()) and c.failed_b == 2 and c.runs_a == s * v * r
    assert failure_verdict(c, c.fail_p) == "no difference"  # p = 0.07: not significant
    assert failure_verdict(c, 0.01) == "fails more"


def test_holm_step_down():
    p = [0.01, 0.04, 0.03, 0.005, math.nan]
    # m = 4: 0.005 x 4 = 0.02; 0.01 x 3 = 0.03; 0.03 x 2 = 0.06; 0.04 x 1, raised to the running max 0.06
    assert np.allclose(holm(p)[:4], [0.03, 0.06, 0.06, 0.02]) and math.isnan(holm(p)[4])
    assert holm([0.9, 0.8])[0] == 1.0  # capped at 1


def test_better_needs_every_tuning_pair():
    """A beats B by 20 % on every scenario with four of its five tunings; the fifth is 1.5x worse than one
    of B's: the interval and p alone would say "better", the replicate rule says not separable."""
    rng = np.random.default_rng(8)
    base = rng.lognormal(-4, 1, 16)
    luck_a = np.array([0.8, 0.8, 0.8, 0.8, 1.25])
    ya = base[:, None, None] * luck_a[None, None, :] * rng.lognormal(0, 0.01, (16, 1, 5))
    yb = base[:, None, None] * np.array([1.0, 1.0, 1.0, 1.0, 0.83])[None, None, :] * rng.lognormal(0, 0.01, (16, 1, 5))
    c = compare(ya, yb, seed=0)
    assert c.p < 1e-3 and c.ratio < 1.0
    assert c.pairs_below_1 < c.n_pairs == 25
    assert verdict(c, c.p) == "not separable"
    good = compare(ya[:, :, :4], yb[:, :, :4], seed=0)
    assert verdict(good, good.p) == "better" and verdict(compare(yb[:, :, :4], ya[:, :, :4]), good.p) == "worse"
    assert verdict(good, 0.2) == "not separable"  # after Holm, not significant


def test_arrays_from_a_long_table():
    rows = []
    for law, reps in (("a", (1, 2)), ("b", (7, 8, 9))):
        for s in ("road1", "road2", "road3"):
            for noise in ("off", "on"):
                for rep in reps:
                    rows.append({"controller": law, "test": s, "noise": noise, "seed": rep,
                                 "rms_y_l_m": 0.01 * (2 if law == "b" else 1), "completed": not (
                                     law == "a" and s == "road2" and noise == "on" and rep == 2)})
    df = pd.DataFrame(rows[:-1])  # b's last run (road3, on, seed 9) is missing: that cell is not present
    ya, yb, fa, fb, present, clusters = arrays_from_frame(df, "controller", "a", "b", "rms_y_l_m", "test", "noise",
                                                          "seed")
    assert ya.shape == (3, 2, 2) and yb.shape == (3, 2, 3) and clusters == ["road1", "road2", "road3"]
    assert present.sum() == 5 and not present[2, 1]
    c = compare(ya, yb, fa, fb, present)
    assert c.failed_a == 1 and c.n_cells == 4 and c.ratio == pytest.approx(0.5)
