"""Error-against-effort fronts of tuned laws on the test set, and their comparison at matched effort.

Every tuning end point (a law, a budget, an optimiser seed; the differential-evolution end point and its
polish) runs on every test scenario. On an **axis** (an effort measure and the noise variant it is read
on: the feedback rate ``rms_delta_fb_rate_radps`` with the sensor noise off, the steering rate
``rms_delta_rate_radps`` with it on) an end point is one point: x = the median over the test scenarios of
its effort, y = the median of its error (``rms_y_l_m``), both over the runs that completed (the failures
are counted beside it). A law's **front** is its end points at the budgets (one curve per replicate); its
median front takes, budget by budget, the median over the replicates, with their range as the spread.

**Matched effort.** Laws A and B are compared at one test-set effort E*: the geometric mean of their
median fronts' efforts at the reference budget, moved into the range both median fronts cover (never
extrapolated). Each replicate is read at E* on its own front: with budgets b_k < b_k+1 whose efforts
bracket E*, w = (log E* - log x_k) / (log x_k+1 - log x_k), and in every test scenario
log y = (1 - w) log y_k + w log y_k+1; the run counts as failed if either bracketing end point failed
there (a failed run has no error to interpolate). A replicate whose front does not reach E* is left out
and counted; with fewer than :data:`MIN_REPLICATES` left, the pair is "not comparable at matched effort".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MIN_REPLICATES = 3


@dataclass(frozen=True)
class Axis:
    """An effort axis of the fronts: ``effort`` read on the runs with sensor noise ``noise`` ("off"/"on")."""

    name: str
    effort: str
    noise: str
    error: str = "rms_y_l_m"


AXES = (Axis("feedback", "rms_delta_fb_rate_radps", "off"), Axis("noisy", "rms_delta_rate_radps", "on"))


def _median(v) -> float:
    v = np.asarray(v, dtype=float)
    v = v[np.isfinite(v)]
    return float(np.median(v)) if v.size else math.nan


def endpoint_points(runs, endpoints, axis: Axis):
    """One row per end point on ``axis``: the end point's columns, x (median effort), y (median error),
    ``n_runs`` and ``n_failed`` over the test scenarios. ``runs``: the test table (``gains_id``, ``test``,
    ``noise``, ``completed``, the metrics); ``endpoints``: one row per end point with its ``gains_id``."""
    import pandas as pd

    sub = runs[runs.noise.astype(str) == axis.noise]
    by = {gid: g for gid, g in sub.groupby("gains_id", sort=False)}
    rows = []
    for ep in endpoints.itertuples(index=False):
        g = by.get(ep.gains_id)
        if g is None:
            continue
        ok = g[g.completed]
        rows.append({**ep._asdict(), "x": _median(ok[axis.effort]), "y": _median(ok[axis.error]),
                     "sat": _median(ok["saturated_fraction"]) if "saturated_fraction" in ok else math.nan,
                     "rate": _median(ok["rate_limited_fraction"]) if "rate_limited_fraction" in ok else math.nan,
                     "n_runs": len(g), "n_failed": int((~g.completed).sum())})
    return pd.DataFrame(rows)


def median_front(points, law: str, kind: str = "polished") -> list[dict]:
    """Budget by budget (ascending): the median over the replicates of x and y, with their min and max."""
    p = points[(points.controller == law) & (points.kind == kind)]
    out = []
    for b, g in sorted(p.groupby("budget"), key=lambda t: t[0]):
        x, y = g.x.to_numpy(float), g.y.to_numpy(float)
        out.append({"budget": float(b), "n": len(g), "x": _median(x), "x_min": float(np.nanmin(x)),
                    "x_max": float(np.nanmax(x)), "y": _median(y), "y_min": float(np.nanmin(y)),
                    "y_max": float(np.nanmax(y)), "sat": _median(g.sat), "rate": _median(g.rate),
                    "failed": int(g.n_failed.sum())})
    return out


def matched_level(front_a: list[dict], front_b: list[dict], ref_budget: float) -> float | None:
    """E*: the geometric mean of the two median fronts' efforts at ``ref_budget``, moved into the range
    both cover (None if they do not overlap or lack the reference budget)."""
    def at_ref(f):
        return next((r["x"] for r in f if math.isclose(r["budget"], ref_budget, rel_tol=1e-9)), math.nan)

    xa, xb = at_ref(front_a), at_ref(front_b)
    xs_a = [r["x"] for r in front_a if r["x"] > 0]
    xs_b = [r["x"] for r in front_b if r["x"] > 0]
    if not (xa > 0 and xb > 0 and xs_a and xs_b):
        return None
    lo, hi = max(min(xs_a), min(xs_b)), min(max(xs_a), max(xs_b))
    if lo > hi:
        return None
    return float(min(max(math.sqrt(xa * xb), lo), hi))


def bracket(xs: list[float], level: float) -> tuple[int, float] | None:
    """(k, w) with ``xs[k]``, ``xs[k+1]`` bracketing ``level`` (log-linear weight w in [0, 1]); the first such
    segment in budget order; None if no segment reaches it."""
    for k in range(len(xs) - 1):
        a, b = xs[k], xs[k + 1]
        if not (a > 0 and b > 0):
            continue
        if min(a, b) <= level <= max(a, b):
            w = 0.0 if a == b else (math.log(level) - math.log(a)) / (math.log(b) - math.log(a))
            return k, float(min(max(w, 0.0), 1.0))
    if len(xs) == 1 and xs[0] > 0 and math.isclose(xs[0], level, rel_tol=1e-12):
        return 0, 0.0
    return None


def at_effort(runs, points, axis: Axis, law: str, level: float, tests: list[str], kind: str = "polished"):
    """The law's replicates read at test effort ``level`` (see the module docstring).

    Returns ``(y, failed, replicates, left_out)``: ``y`` and ``failed`` of shape (len(tests), 1, R) for
    :func:`sumo_bridge.studies.clusterstats.compare`, the seeds used and the seeds whose front does not
    reach the level.
    """
    p = points[(points.controller == law) & (points.kind == kind)]
    sub = runs[runs.noise.astype(str) == axis.noise]
    cell = {(gid, t): (float(m), bool(c)) for gid, t, m, c in
            zip(sub.gains_id, sub.test.astype(str), sub[axis.error], sub.completed)}
    ys, fs, used, left = [], [], [], []
    for seed, g in sorted(p.groupby("seed"), key=lambda t: t[0]):
        g = g.sort_values("budget")
        br = bracket(list(g.x.to_numpy(float)), level)
        if br is None:
            left.append(seed)
            continue
        k, w = br
        ends = [(g.gains_id.iloc[k], 1.0 - w)] + ([(g.gains_id.iloc[k + 1], w)] if w > 0 else [])
        y, f = [], []
        for t in tests:
            missing = [gid for gid, _w in ends if (gid, t) not in cell]
            if missing:
                raise ValueError(f"the test table has no run of end point {missing[0]} on {t} (noise {axis.noise})")
            vals = [cell[(gid, t)] for gid, _w in ends]
            failed = any(not c for _m, c in vals)
            logy = sum(wt * math.log(m) for (m, _c), (_g, wt) in zip(vals, ends)) if not failed and all(
                m > 0 for m, _c in vals) else math.nan
            y.append(math.exp(logy) if logy == logy else math.nan)
            f.append(failed)
        ys.append(y)
        fs.append(f)
        used.append(seed)
    if not ys:
        return np.zeros((len(tests), 1, 0)), np.zeros((len(tests), 1, 0), bool), used, left
    y = np.array(ys, dtype=float).T[:, None, :]
    f = np.array(fs, dtype=bool).T[:, None, :]
    return y, f, used, left


def plot_fronts(points_by_axis: dict, laws: list[str], path, ref_budget: float | None = None):
    """One panel per axis: each law's replicate end points (dots), its median front (line) and the
    replicates' range at each budget (bars), log-log."""
    from matplotlib.figure import Figure

    axes = list(points_by_axis)
    fig = Figure(figsize=(6.2 * len(axes), 4.8), constrained_layout=True)
    cmap = __import__("matplotlib").colormaps["tab10"]
    for i, name in enumerate(axes):
        ax = fig.add_subplot(1, len(axes), i + 1)
        pts, axis = points_by_axis[name]
        for j, law in enumerate(laws):
            col = cmap(j % 10)
            mine = pts[(pts.controller == law) & (pts.kind == "polished")]
            ax.plot(mine.x, mine.y, ".", color=col, ms=3, alpha=0.5)
            fr = median_front(pts, law)
            if not fr:
                continue
            x = np.array([r["x"] for r in fr])
            y = np.array([r["y"] for r in fr])
            ax.errorbar(x, y, xerr=[x - [r["x_min"] for r in fr], np.array([r["x_max"] for r in fr]) - x],
                        yerr=[y - [r["y_min"] for r in fr], np.array([r["y_max"] for r in fr]) - y],
                        color=col, lw=1.2, capsize=2, label=law, marker="o", ms=4)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(f"test-set median {axis.effort} (sensor noise {axis.noise})")
        ax.set_ylabel(f"test-set median {axis.error} (noise {axis.noise}) [m]")
        ax.set_title(f"axis `{name}`: replicates (dots), median front and range")
        ax.grid(True, which="both", alpha=0.25)
        ax.legend(fontsize=7)
    fig.savefig(path, dpi=110)
    return path


__all__ = ["Axis", "AXES", "endpoint_points", "median_front", "matched_level", "bracket", "at_effort",
           "plot_fronts", "MIN_REPLICATES"]
