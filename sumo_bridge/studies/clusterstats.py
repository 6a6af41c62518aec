"""Statistics of a replicated, clustered comparison: law A against law B over test scenarios.

The design (docs/studies.md, "How the third edition compares laws"):

- a **cell** is (cluster, variant): a test scenario and one of its variants (noise off, noise on). The
  variants of one scenario repeat its road, plant and gains, so they are one **cluster**, never independent
  pairs; the pair is matched on the scenario;
- a **replicate** is one independent tuning of a law (an optimiser seed). A replicate's gains drive every
  scenario, so replicates are *crossed* with clusters, not nested in them;
- ``y[s, v, r] > 0`` is the metric (rms y_L) of replicate ``r`` in cell ``(s, v)`` and ``failed[s, v, r]``
  says the run did not complete (left the road, spun, ...). A failed run has no metric: its truncated rms
  never enters a ratio.

Two outcomes per comparison (:func:`compare`):

1. **The error, on log ratios.** A cell is *used* when every run of both laws in it completed. Per used
   cell ``d_sv = mean_i log yA[s,v,i] - mean_j log yB[s,v,j]``, per cluster ``d_s`` = the mean of its used
   cells, and ``theta = mean_s d_s``; ``exp(theta)`` is the geometric-mean ratio A/B. Its interval is a
   **two-level percentile bootstrap**: every draw resamples the clusters with replacement and, inside the
   draw, the replicates of A and those of B with replacement (one replicate draw for all clusters of the
   draw, since a replicate's gains are the same on every scenario; resampling them per cluster would
   treat one tuning's luck as independent from scenario to scenario and understate it). The test is the
   Wilcoxon signed-rank test of the cluster log ratios ``d_s`` (two-sided, ``scipy.stats.wilcoxon``).
   ``pair_ratios[i, j]`` is ``exp(mean_s d_s)`` for replicate i of A against replicate j of B alone: a
   verdict that flips with the optimiser's seed shows there.
2. **Failures, their own paired outcome.** Per cluster, the share of A's runs that failed and the share of
   B's (over its variants and replicates); a cluster where they differ is discordant, and the exact
   two-sided binomial test of "A fails more" against "B fails more" over the discordant clusters
   (``scipy.stats.binomtest``, p = 1/2) is McNemar's exact test at the cluster level.

:func:`holm` adjusts a family of p-values (Holm's step-down), and :func:`verdict` calls A "better" only
where the adjusted p is below alpha, the bootstrap interval (which carries the tuning luck) excludes 1,
and every replicate pair agrees. With one replicate, one variant and no failure the bootstrap is the plain
percentile bootstrap of the cluster log ratios, drawn exactly as ``scipy.stats.bootstrap(method=
"percentile")`` draws it (a test checks them equal). Every random draw comes from
``numpy.random.default_rng(seed)``: the same table and seed give the same numbers, byte for byte.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

N_BOOT = 4000
LEVEL = 0.95
ALPHA = 0.05


@dataclass(frozen=True)
class Comparison:
    """The result of :func:`compare` (ratios are A/B; NaN where the outcome has no data)."""

    n_clusters: int  # clusters with at least one used cell (the error outcome)
    n_cells: int  # used cells
    n_cells_total: int
    ratio: float  # exp(theta): geometric-mean ratio of the metric A/B over the used cells
    ci_lo: float
    ci_hi: float
    p: float  # Wilcoxon signed-rank p of the cluster log ratios (two-sided)
    pair_ratios: np.ndarray  # (R_A, R_B): the ratio for each replicate pair alone
    spread_a: float  # seed-to-seed factor of A: max / min over its replicates of the geometric-mean metric
    spread_b: float
    failed_a: int  # failed runs of A (all cells, all replicates)
    failed_b: int
    runs_a: int
    runs_b: int
    fail_discordant: int  # clusters where A's and B's failure shares differ
    fail_a_more: int  # ... of them, those where A fails more
    fail_p: float  # exact binomial (sign) test over the discordant clusters; 1.0 if none
    cluster_log_ratios: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))

    @property
    def pairs_below_1(self) -> int:
        return int(np.sum(self.pair_ratios < 1.0))

    @property
    def n_pairs(self) -> int:
        return int(np.sum(np.isfinite(self.pair_ratios)))


def percentile_interval(boot: np.ndarray, level: float = LEVEL) -> tuple[float, float]:
    """The percentile interval of bootstrap draws (linear quantiles, as ``scipy.stats.bootstrap``)."""
    a = (1.0 - level) / 2.0
    lo, hi = np.quantile(boot, [a, 1.0 - a])
    return float(lo), float(hi)


def cluster_bootstrap(values, n_boot: int = N_BOOT, level: float = LEVEL, seed: int = 0) -> tuple[float, float]:
    """Percentile interval of the mean of one value per cluster, clusters resampled with replacement.

    The one-level case of :func:`two_level_draws`; the same draws as ``scipy.stats.bootstrap((values,),
    np.mean, method="percentile", n_resamples=n_boot, rng=np.random.default_rng(seed))``.
    """
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, v.size, (n_boot, v.size))
    return percentile_interval(v[..., idx].mean(axis=-1), level)


def _replicate_means(logv: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """(B, S, V): the mean over a bootstrap draw's replicates (``counts`` (B, R): how often each is drawn)."""
    return np.einsum("br,svr->bsv", counts, logv) / logv.shape[2]


def two_level_draws(log_a: np.ndarray, log_b: np.ndarray, used: np.ndarray, n_boot: int = N_BOOT,
                    seed: int = 0) -> np.ndarray:
    """Bootstrap draws of theta = mean_s d_s (see the module docstring).

    ``log_a`` (S, V, R_A), ``log_b`` (S, V, R_B): log metric; ``used`` (S, V): cells that enter (every
    cluster has at least one). Each draw resamples the S clusters, then the R_A replicates of A and the
    R_B of B, all with replacement; cells not used are NaN in the logs and weigh nothing.
    """
    s_n, _v_n, ra = log_a.shape
    rb = log_b.shape[2]
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, s_n, (n_boot, s_n))
    w = used.astype(float)
    la = np.where(used[:, :, None], log_a, 0.0)
    lb = np.where(used[:, :, None], log_b, 0.0)
    if ra == 1 and rb == 1:
        diff = (la - lb)[None, :, :, 0]
    else:
        ca = np.apply_along_axis(np.bincount, 1, rng.integers(0, ra, (n_boot, ra)), minlength=ra)
        cb = np.apply_along_axis(np.bincount, 1, rng.integers(0, rb, (n_boot, rb)), minlength=rb)
        diff = _replicate_means(la, ca) - _replicate_means(lb, cb)
    per_cluster = (diff * w).sum(axis=2) / w.sum(axis=1)  # (B or 1, S)
    per_cluster = np.broadcast_to(per_cluster, (n_boot, s_n))
    return np.take_along_axis(per_cluster, idx, axis=1).mean(axis=1)


def cluster_log_ratios(log_a: np.ndarray, log_b: np.ndarray, used: np.ndarray) -> np.ndarray:
    """d_s: per cluster, the mean over its used cells of mean_i log yA - mean_j log yB."""
    u = used[:, :, None]
    d = np.where(u, log_a, 0.0).mean(axis=2) - np.where(u, log_b, 0.0).mean(axis=2)  # every run of a used cell is finite
    w = used.astype(float)
    return (np.where(used, d, 0.0) * w).sum(axis=1) / w.sum(axis=1)


def signed_rank_p(d) -> float:
    """Two-sided Wilcoxon signed-rank p of values symmetric about 0 under the null (zeros dropped; 1.0 when
    every value is 0; NaN with fewer than 2 values)."""
    from scipy import stats

    d = np.asarray(d, dtype=float)
    if d.size < 2:
        return math.nan
    if np.all(d == 0):
        return 1.0
    return float(stats.wilcoxon(d, zero_method="wilcox", alternative="two-sided").pvalue)


def failure_test(failed_a: np.ndarray, failed_b: np.ndarray, present: np.ndarray | None = None
                 ) -> tuple[int, int, float]:
    """(discordant clusters, those where A fails more, exact two-sided binomial p) from failure masks
    ``(S, V, R)`` of A and B (the cluster is the first axis; ``present`` (S, V): the cells that exist)."""
    from scipy import stats

    pres = np.ones(failed_a.shape[:2], bool) if present is None else np.asarray(present, bool)

    def share(f):
        n = pres.sum(axis=1) * f.shape[2]
        return np.where(n > 0, (f & pres[:, :, None]).sum(axis=(1, 2)) / np.maximum(n, 1), 0.0)

    fa, fb = share(failed_a), share(failed_b)
    disc = fa != fb
    n = int(disc.sum())
    k = int((fa > fb).sum())
    return n, k, (float(stats.binomtest(k, n, 0.5).pvalue) if n else 1.0)


def _spread(logv: np.ndarray, used: np.ndarray) -> float:
    """max / min over replicates of exp(mean over the used cells of log y)."""
    g = np.array([np.mean(logv[:, :, r][used]) for r in range(logv.shape[2])]) if used.any() else np.array([])
    return float(np.exp(g.max() - g.min())) if g.size else math.nan


def compare(y_a, y_b, failed_a=None, failed_b=None, present=None, n_boot: int = N_BOOT, level: float = LEVEL,
            seed: int = 0) -> Comparison:
    """A against B: ``y_a`` (S, V, R_A) and ``y_b`` (S, V, R_B) of one metric (> 0), matched on cluster s and
    variant v; ``failed_*`` the runs that did not complete (default: none); ``present`` (S, V) the cells
    that exist for both laws (default: all). See the module docstring."""
    y_a, y_b = np.asarray(y_a, dtype=float), np.asarray(y_b, dtype=float)
    if y_a.ndim != 3 or y_b.ndim != 3 or y_a.shape[:2] != y_b.shape[:2]:
        raise ValueError(f"y_a and y_b must be (clusters, variants, replicates) alike, got {y_a.shape}, {y_b.shape}")
    fa = np.zeros(y_a.shape, bool) if failed_a is None else np.asarray(failed_a, bool)
    fb = np.zeros(y_b.shape, bool) if failed_b is None else np.asarray(failed_b, bool)
    ok_a = ~fa & np.isfinite(y_a) & (y_a > 0)
    ok_b = ~fb & np.isfinite(y_b) & (y_b > 0)
    pres = np.ones(y_a.shape[:2], bool) if present is None else np.asarray(present, bool)
    fa, fb = fa & pres[:, :, None], fb & pres[:, :, None]
    used = ok_a.all(axis=2) & ok_b.all(axis=2) & pres
    keep = used.any(axis=1)
    n_disc, n_more, fail_p = failure_test(fa, fb, pres)
    ra, rb = y_a.shape[2], y_b.shape[2]
    common = dict(n_cells_total=int(pres.sum()), failed_a=int(fa.sum()), failed_b=int(fb.sum()),
                  runs_a=int(pres.sum()) * ra, runs_b=int(pres.sum()) * rb, fail_discordant=n_disc, fail_a_more=n_more,
                  fail_p=fail_p)
    if not keep.any():
        return Comparison(0, 0, ratio=math.nan, ci_lo=math.nan, ci_hi=math.nan, p=math.nan,
                          pair_ratios=np.full((ra, rb), math.nan), spread_a=math.nan, spread_b=math.nan, **common)
    with np.errstate(divide="ignore", invalid="ignore"):
        la = np.where(used[:, :, None], np.log(np.where(ok_a, y_a, 1.0)), np.nan)[keep]
        lb = np.where(used[:, :, None], np.log(np.where(ok_b, y_b, 1.0)), np.nan)[keep]
    u = used[keep]
    d = cluster_log_ratios(la, lb, u)
    boot = two_level_draws(la, lb, u, n_boot=n_boot, seed=seed)
    lo, hi = percentile_interval(boot, level)
    pairs = np.array([[math.exp(float(np.mean(cluster_log_ratios(la[:, :, i:i + 1], lb[:, :, j:j + 1], u))))
                       for j in range(rb)] for i in range(ra)])
    return Comparison(int(keep.sum()), int(u.sum()), ratio=float(np.exp(d.mean())), ci_lo=math.exp(lo),
                      ci_hi=math.exp(hi), p=signed_rank_p(d), pair_ratios=pairs, spread_a=_spread(la, u),
                      spread_b=_spread(lb, u), cluster_log_ratios=d, **common)


def holm(pvalues) -> np.ndarray:
    """Holm's step-down adjusted p-values (NaN stays NaN and is not counted in the family)."""
    p = np.asarray(pvalues, dtype=float)
    out = np.full(p.shape, math.nan)
    ok = np.flatnonzero(np.isfinite(p))
    m = ok.size
    order = ok[np.argsort(p[ok], kind="stable")]
    running = 0.0
    for k, i in enumerate(order):
        running = max(running, min(1.0, (m - k) * p[i]))
        out[i] = running
    return out


def verdict(c: Comparison, p_adjusted: float, alpha: float = ALPHA) -> str:
    """"better" (A's metric smaller), "worse" or "not separable": the Holm-adjusted p below ``alpha``, the
    bootstrap interval on one side of 1 and every replicate pair's ratio on that side too."""
    if not (p_adjusted == p_adjusted and p_adjusted < alpha and c.n_pairs):
        return "not separable"
    finite = c.pair_ratios[np.isfinite(c.pair_ratios)]
    if c.ci_hi < 1.0 and np.all(finite < 1.0):
        return "better"
    if c.ci_lo > 1.0 and np.all(finite > 1.0):
        return "worse"
    return "not separable"


def failure_verdict(c: Comparison, p_adjusted: float, alpha: float = ALPHA) -> str:
    """"fails less", "fails more" or "no difference" (Holm-adjusted exact test of the discordant clusters)."""
    if not (p_adjusted == p_adjusted and p_adjusted < alpha and c.fail_discordant):
        return "no difference"
    return "fails more" if 2 * c.fail_a_more > c.fail_discordant else "fails less"


def arrays_from_frame(df, law_col: str, a: str, b: str, metric: str, cluster: str, variant: str | None = None,
                      replicate: str | None = None):
    """``(y_a, y_b, failed_a, failed_b, present, clusters)`` from a long table (one row per run) for
    :func:`compare`.

    Rows are matched on ``cluster`` (and ``variant``); ``replicate`` names each law's tunings (absent:
    one). A cell that one law lacks (or lacks a replicate of) is not ``present``: it enters neither
    outcome. ``completed`` (bool) marks the failures.
    """
    def cube(sub, reps):
        cells = {}
        n = len(sub)
        cl = sub[cluster].astype(str).tolist()
        va = sub[variant].astype(str).tolist() if variant else [""] * n
        rp = sub[replicate].astype(str).tolist() if replicate else [""] * n
        for c, v, r, m, done in zip(cl, va, rp, sub[metric].tolist(), sub["completed"].tolist()):
            cells.setdefault((c, v), {})[r] = (float(m), not bool(done))
        return cells

    ga, gb = df[df[law_col].astype(str) == a], df[df[law_col].astype(str) == b]
    reps_a = sorted({str(x) for x in ga[replicate]}) if replicate else [""]
    reps_b = sorted({str(x) for x in gb[replicate]}) if replicate else [""]
    ca, cb = cube(ga, reps_a), cube(gb, reps_b)
    keys = [k for k in ca if k in cb and set(ca[k]) == set(reps_a) and set(cb[k]) == set(reps_b)]
    clusters = list(dict.fromkeys(k[0] for k in keys))
    variants = list(dict.fromkeys(k[1] for k in keys))
    shape = (len(clusters), len(variants))
    y_a, y_b = np.full((*shape, len(reps_a)), np.nan), np.full((*shape, len(reps_b)), np.nan)
    f_a, f_b = np.ones(y_a.shape, bool), np.ones(y_b.shape, bool)
    present = np.zeros(shape, bool)
    for (c, v) in keys:
        i, j = clusters.index(c), variants.index(v)
        present[i, j] = True
        for r, rep in enumerate(reps_a):
            y_a[i, j, r], f_a[i, j, r] = ca[(c, v)][rep]
        for r, rep in enumerate(reps_b):
            y_b[i, j, r], f_b[i, j, r] = cb[(c, v)][rep]
    f_a[~present], f_b[~present] = False, False
    return y_a, y_b, f_a, f_b, present, clusters


__all__ = ["Comparison", "compare", "cluster_bootstrap", "two_level_draws", "cluster_log_ratios", "signed_rank_p",
           "failure_test", "holm", "verdict", "failure_verdict", "arrays_from_frame", "N_BOOT", "LEVEL", "ALPHA"]
