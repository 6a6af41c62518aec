"""Statistics for controller comparisons: seeded bootstrap intervals and paired tests.

- :func:`describe`: n, mean, std (ddof 1), median and a percentile-bootstrap 95 % interval of the mean
  (``scipy.stats.bootstrap``, ``method="percentile"``);
- :func:`paired`: matched runs of two controllers (the same scenario, draw and seed): the median of the
  per-pair ratio A/B with a bootstrap interval, the fraction of pairs where A is smaller, and the
  Wilcoxon signed-rank p-value of A - B (``scipy.stats.wilcoxon``, two-sided).

Every random draw comes from ``numpy.random.default_rng(seed)``: the same data and seed give the same
intervals, byte for byte.
"""

from __future__ import annotations

import math

import numpy as np

N_BOOT = 4000
LEVEL = 0.95


def _finite(values) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    return v[np.isfinite(v)]


def bootstrap_ci(values, stat=np.mean, n_boot: int = N_BOOT, level: float = LEVEL,
                 seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of ``stat`` over the finite values (``scipy.stats.bootstrap``).

    Parameters
    ----------
    values : array_like
        The sample; NaN and infinite values are dropped.
    stat : callable
        A reduction that takes ``axis`` (``np.mean``, ``np.median``).
    n_boot : int
        Number of resamples.
    level : float
        Confidence level of the two-sided interval.
    seed : int
        Seed of ``numpy.random.default_rng``: the same values and seed give the same interval.

    Returns
    -------
    (float, float)
        The interval's ends; ``(v, v)`` for one value, NaN for none.
    """
    from scipy.stats import bootstrap

    v = _finite(values)
    if v.size == 0:
        return math.nan, math.nan
    if v.size == 1:
        return float(v[0]), float(v[0])
    res = bootstrap((v,), stat, n_resamples=n_boot, confidence_level=level, method="percentile",
                    vectorized=True, rng=np.random.default_rng(seed))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def describe(values, seed: int = 0) -> dict:
    """n, mean, std, median and the 95 % bootstrap interval of the mean of the finite values."""
    v = _finite(values)
    if v.size == 0:
        return {"n": 0, "mean": math.nan, "std": math.nan, "median": math.nan, "ci_lo": math.nan,
                "ci_hi": math.nan}
    lo, hi = bootstrap_ci(v, np.mean, seed=seed)
    return {"n": int(v.size), "mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1 else 0.0,
            "median": float(np.median(v)), "ci_lo": lo, "ci_hi": hi}


def paired(a, b, seed: int = 0) -> dict:
    """Matched samples ``a[i]`` against ``b[i]`` (pairs with a non-finite member are dropped).

    Returns ``n_pairs``, ``median_ratio`` (median of a/b over pairs with b > 0) with its bootstrap
    interval ``ratio_ci_lo``/``ratio_ci_hi``, ``a_smaller_fraction`` and ``wilcoxon_p`` (two-sided; 1.0
    when every difference is zero; NaN with fewer than 2 pairs).
    """
    from scipy import stats

    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = a[ok], b[ok]
    out = {"n_pairs": int(a.size), "median_ratio": math.nan, "ratio_ci_lo": math.nan, "ratio_ci_hi": math.nan,
           "a_smaller_fraction": math.nan, "wilcoxon_p": math.nan}
    if a.size == 0:
        return out
    pos = b > 0
    if np.any(pos):
        r = a[pos] / b[pos]
        out["median_ratio"] = float(np.median(r))
        out["ratio_ci_lo"], out["ratio_ci_hi"] = bootstrap_ci(r, np.median, seed=seed)
    d = a - b
    out["a_smaller_fraction"] = float(np.mean(d < 0))
    if a.size >= 2:
        if np.all(d == 0):
            out["wilcoxon_p"] = 1.0
        else:
            out["wilcoxon_p"] = float(stats.wilcoxon(a, b, zero_method="wilcox", alternative="two-sided").pvalue)
    return out


__all__ = ["bootstrap_ci", "describe", "paired", "N_BOOT", "LEVEL"]
