"""Grouped statistics of a batch: ``lateral-study table DIR --by controller,mu``.

Reads ``DIR/runs.csv`` and writes, for each group of the ``--by`` columns, the number of runs, the
completion rate (``completed`` over every recorded run, crashed ones included) and the mean, median, 95th
percentile and maximum of the lateral-error metrics over the runs that produced results
(``status = ok``; a run that left the road keeps its metrics up to the failure, so it counts, with its
large error):

- ``DIR/table_<by>.csv`` (one row per group; columns ``<metric>_<stat>``),
- ``DIR/table_<by>.md`` (the same as a markdown table, also printed),
- ``DIR/figures/max_abs_e_y_<by>.png`` (box plots of max |e_y| per group).

The figure is drawn from the saved table only, never from inside a run.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import UserError
from ..sim.results import atomic_write_text, csv_text

LATERAL_METRICS: tuple[str, ...] = ("max_abs_e_y_m", "rms_e_y_m", "max_abs_y_l_m", "rms_y_l_m")
STATS: tuple[str, ...] = ("mean", "median", "p95", "max")


def _read_runs(d: Path):
    import pandas as pd

    p = Path(d) / "runs.csv"
    if not p.exists():
        raise UserError(f"{p} does not exist; run `lateral-study batch SPEC --out {d}` first")
    try:
        df = pd.read_csv(p, keep_default_na=True)
    except (OSError, ValueError) as exc:
        raise UserError(f"{p} cannot be read as CSV: {exc}") from None
    if df.empty:
        raise UserError(f"{p} has no runs yet")
    df["completed"] = df["completed"].astype(str).str.lower().eq("true")
    return df


def group_stats(df, by: list[str], metrics=LATERAL_METRICS):
    """One row per group: ``by`` values, ``n_runs``, ``completion_rate``, ``<metric>_<stat>``."""
    import numpy as np

    missing = [c for c in [*by, *metrics] if c not in df.columns]
    if missing:
        raise UserError(f"runs.csv has no column(s) {missing}; available: {', '.join(df.columns)}")
    rows = []
    for key, g in df.groupby(by, dropna=False, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        ok = g[g["status"] == "ok"] if "status" in g.columns else g
        row = [*key, len(g), float(g["completed"].mean())]
        for m in metrics:
            v = ok[m].to_numpy(dtype=float)
            v = v[np.isfinite(v)]
            if v.size == 0:
                row += [float("nan")] * len(STATS)
            else:
                row += [float(v.mean()), float(np.median(v)), float(np.percentile(v, 95)), float(v.max())]
        rows.append(row)
    cols = [*by, "n_runs", "completion_rate", *(f"{m}_{s}" for m in metrics for s in STATS)]
    return cols, rows


def markdown(cols, rows) -> str:
    def f(v):
        if isinstance(v, float):
            return "nan" if v != v else f"{v:.4g}"
        return str(v)

    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    lines += ["| " + " | ".join(f(v) for v in r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def plot_groups(df, by: list[str], path: Path, metric: str = "max_abs_e_y_m") -> Path:
    """Box plots of ``metric`` per group (status ok runs), one box per group."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    ok = df[df["status"] == "ok"] if "status" in df.columns else df
    labels, data = [], []
    for key, g in ok.groupby(by, dropna=False, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        v = g[metric].to_numpy(dtype=float)
        labels.append("\n".join(f"{b}={k}" for b, k in zip(by, key)))
        data.append(v[np.isfinite(v)])
    fig, ax = plt.subplots(figsize=(max(4.0, 1.2 * len(data) + 2.0), 4.0), constrained_layout=True)
    ax.boxplot(data, showmeans=True)
    ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=8)
    ax.set_ylabel(f"{metric.replace('_m', '')} [m]")
    ax.set_title(f"{metric} per {', '.join(by)} ({len(ok)} runs)")
    ax.grid(True, axis="y", alpha=0.3)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def make_table(d: Path, by: list[str], plot: bool = True) -> dict:
    """Compute and write the grouped table of batch folder ``d``; returns the paths and the markdown."""
    d = Path(d)
    by = [b.strip() for b in by if b.strip()]
    if not by:
        raise UserError("--by needs at least one column, e.g. --by controller,mu")
    df = _read_runs(d)
    cols, rows = group_stats(df, by)
    tag = "_".join(by)
    md = markdown(cols, rows)
    out = {"csv": d / f"table_{tag}.csv", "md": d / f"table_{tag}.md", "markdown": md}
    atomic_write_text(out["csv"], csv_text(cols, rows))
    atomic_write_text(out["md"], md)
    if plot:
        out["png"] = plot_groups(df, by, d / "figures" / f"max_abs_e_y_{tag}.png")
    return out
