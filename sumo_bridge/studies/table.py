"""Grouped statistics of a batch: ``lateral-study table DIR --by controller,mu``.

Reads ``DIR/runs.csv`` and writes, for each group of the ``--by`` columns (in the order the groups first
appear in ``runs.csv``, i.e. the spec's order), the number of runs, the number that did not complete and,
for every metric of :data:`TABLE_METRICS` (lateral error, effort, chattering), the mean, standard
deviation, median, a seeded bootstrap 95 % interval of the mean, the 95th percentile and the maximum over
the runs that produced results (``status = ok``; a run that left the road keeps its metrics up to the
failure, so it counts, with its large error, and the ``n_failed`` column says how many did):

- ``DIR/table_<by>.csv`` (one row per group; columns ``<metric>_<stat>``),
- ``DIR/table_<by>.md`` (a terminal-wide markdown table of the ``--columns`` metrics, also printed),
- ``DIR/figures/<metric>_<by>.png`` (box plots of ``--metric`` per group),
- with ``--paired A,B``: ``DIR/paired_<A>_vs_<B>_<metric>.{csv,md}``, the matched comparison of two values
  of the first ``--by`` column (:func:`sumo_bridge.studies.stats.paired`); with ``--cluster COL`` (and
  optionally ``--replicate COL``) the clustered comparison of :mod:`sumo_bridge.studies.clusterstats`
  instead: the runs that share COL (e.g. the test scenario, whose noise variants repeat its road and plant)
  are one cluster, the geometric-mean ratio has a two-level bootstrap interval (clusters, replicates), the
  test is the signed-rank test of the cluster log ratios, and failed runs are counted as their own outcome
  (exact test) instead of entering the ratio.

Figures are drawn from the saved table only, never from inside a run.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..errors import UserError
from ..sim.results import RUNS_METRICS, atomic_write_text, csv_text, markdown_table
from .stats import LEVEL, describe, paired

LATERAL_METRICS: tuple[str, ...] = ("max_abs_e_y_m", "rms_e_y_m", "max_abs_y_l_m", "rms_y_l_m")
EFFORT_METRICS: tuple[str, ...] = ("rms_delta_rad", "rms_delta_rate_radps", "rms_delta_fb_rad",
                                   "rms_delta_fb_rate_radps", "tv_delta_radps", "saturated_fraction",
                                   "rate_limited_fraction")
CHATTER_METRICS: tuple[str, ...] = ("cmd_reversals_per_s", "mean_cmd_p2p_rad")
SAFETY_METRICS: tuple[str, ...] = ("min_ttc_s", "min_leader_gap_m")  # NaN (no leader) is left out of a group's stats
TABLE_METRICS: tuple[str, ...] = LATERAL_METRICS + EFFORT_METRICS + CHATTER_METRICS + SAFETY_METRICS
STATS: tuple[str, ...] = ("mean", "std", "median", "ci_lo", "ci_hi", "p95", "max")
DEFAULT_COLUMNS: tuple[str, ...] = ("rms_y_l_m", "max_abs_e_y_m", "rms_delta_fb_rate_radps")


def read_runs(d: Path):
    """``DIR/runs.csv`` as a DataFrame (``completed`` as bool); a missing or empty table is a UserError. A
    folder of run folders (``lateral-study run --out DIR/a``, the step API's ``Env(out=DIR/b)``) without a
    ``runs.csv`` gives the same table from their own summaries (:func:`run_folders_table`)."""
    import pandas as pd

    p = Path(d) / "runs.csv"
    if not p.exists() and run_folders(Path(d)):
        return run_folders_table(Path(d))
    if not p.exists():
        raise UserError(f"{p} does not exist; run `lateral-study batch SPEC --out {d}` first, or put run "
                        "folders in it")
    try:
        df = pd.read_csv(p, keep_default_na=True)
    except (OSError, ValueError) as exc:
        raise UserError(f"{p} cannot be read as CSV: {exc}") from None
    if df.empty:
        raise UserError(f"{p} has no runs yet")
    df["completed"] = df["completed"].astype(str).str.lower().eq("true")
    return df


def run_folders(d: Path) -> list[Path]:
    """The run folders (``timeseries.csv`` and ``summary.json``) directly inside ``d``, sorted by name."""
    if not d.is_dir():
        return []
    return sorted(c for c in d.iterdir() if (c / "summary.json").is_file() and (c / "timeseries.csv").is_file())


def run_folders_table(d: Path):
    """A runs.csv-like DataFrame of the run folders inside ``d``: ``name`` (the folder's name), the flat
    scenario fields and every summary metric, as ``compare`` reads them (``completed`` as bool)."""
    import pandas as pd

    from .compare import resolve

    rows = []
    for folder in run_folders(d):
        (ref,) = resolve(str(folder))
        rows.append({"run_id": folder.name, "name": folder.name, "status": "ok", **ref.flat,
                     **{m: ref.summary.get(m) for m in RUNS_METRICS}, "controller": ref.summary.get(
                         "controller", ref.flat.get("controller"))})
    df = pd.DataFrame(rows)
    df["completed"] = df["completed"].astype(str).str.lower().eq("true")
    return df


def _check_columns(df, cols) -> None:
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise UserError(f"runs.csv has no column(s) {missing}; available: {', '.join(df.columns)}")


def groups_in_order(df, by: list[str]):
    """[(key tuple, sub-frame)] in the order each group first appears in the table."""
    out = []
    for key, g in df.groupby(by, dropna=False, sort=False):
        out.append((key if isinstance(key, tuple) else (key,), g))
    return out


def group_stats(df, by: list[str], metrics=TABLE_METRICS, seed: int = 0):
    """(columns, rows): per group ``by`` values, ``n_runs``, ``n_failed``, ``completion_rate`` and
    ``<metric>_<stat>`` for every metric present in the table."""
    import numpy as np

    _check_columns(df, by)
    metrics = [m for m in metrics if m in df.columns]
    rows = []
    for key, g in groups_in_order(df, by):
        ok = g[g["status"] == "ok"] if "status" in g.columns else g
        row = [*key, len(g), int((~g["completed"]).sum()), float(g["completed"].mean())]
        for m in metrics:
            v = ok[m].to_numpy(dtype=float)
            v = v[np.isfinite(v)]
            d = describe(v, seed=seed)
            p95 = float(np.percentile(v, 95)) if v.size else math.nan
            mx = float(v.max()) if v.size else math.nan
            row += [d["mean"], d["std"], d["median"], d["ci_lo"], d["ci_hi"], p95, mx]
        rows.append(row)
    cols = [*by, "n_runs", "n_failed", "completion_rate", *(f"{m}_{s}" for m in metrics for s in STATS)]
    return cols, rows


def _g(v) -> str:
    if isinstance(v, float):
        return "nan" if v != v else f"{v:.3g}"
    return str(v)


def markdown(cols, rows) -> str:
    """The markdown table of ``rows`` (floats to 3 significant digits), with a final newline."""
    return markdown_table(cols, ([_g(v) for v in r] for r in rows)) + "\n"


def compact_markdown(cols, rows, by: list[str], columns) -> str:
    """The chosen metrics as ``mean ± std [95 % CI]`` cells, so the table fits a terminal."""
    ix = {c: i for i, c in enumerate(cols)}
    head = [*by, "n", "failed", *columns]
    out = []
    for r in rows:
        cells = [_g(r[ix[b]]) for b in by] + [str(r[ix["n_runs"]]), str(r[ix["n_failed"]])]
        for m in columns:
            if f"{m}_mean" not in ix:
                cells.append("-")
                continue
            mean, std, lo, hi = (r[ix[f"{m}_{s}"]] for s in ("mean", "std", "ci_lo", "ci_hi"))
            cells.append(f"{_g(mean)} ± {_g(std)} [{_g(lo)}, {_g(hi)}]")
        out.append(cells)
    note = f"\nmean ± std [{LEVEL:.0%} bootstrap interval of the mean] over the runs with results.\n"
    return markdown(head, out) + note


def plot_groups(df, by: list[str], path: Path, metric: str = "max_abs_e_y_m") -> Path:
    """Box plots of ``metric`` per group (status ok runs), one box per group, in table order."""
    from ..sim.plots import subplots
    import numpy as np

    ok = df[df["status"] == "ok"] if "status" in df.columns else df
    labels, data = [], []
    for key, g in groups_in_order(ok, by):
        v = g[metric].to_numpy(dtype=float)
        labels.append("\n".join(f"{b}={k}" for b, k in zip(by, key)))
        data.append(v[np.isfinite(v)])
    fig, ax = subplots(figsize=(max(4.0, 1.2 * len(data) + 2.0), 4.0), constrained_layout=True)
    ax.boxplot(data, showmeans=True)
    ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=8)
    ax.set_ylabel(metric)
    ax.set_title(f"{metric} per {', '.join(by)} ({len(ok)} runs)")
    if all(v.size and np.all(v > 0) for v in data) and max(v.max() for v in data) > 30 * min(v.min() for v in data):
        ax.set_yscale("log")  # mm-level and m-level groups both readable
    ax.grid(True, axis="y", alpha=0.3)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    return path


PAIR_EXCLUDE = ("run_id", "status", "completed", "failure_reason", "failure_time_s", "sumo_faults",
                "warnings", "end_reason")


def pair_key(df, col: str, a, b, metrics) -> list[str]:
    """The columns that identify a matched pair of A and B runs: every non-metric column whose set of
    values is the same in A's and B's runs (scenario, draw, seed, noise, road, ...); columns that differ
    between the two groups as a whole (the controller, its gains) are not part of the key."""
    ga, gb = df[df[col] == a], df[df[col] == b]
    out = []
    for c in df.columns:
        if c == col or c in metrics or c in PAIR_EXCLUDE:
            continue
        if set(ga[c].astype(str)) == set(gb[c].astype(str)):
            out.append(c)
    return out


def paired_table(df, col: str, a: str, b: str, metric: str, seed: int = 0, on: list[str] | None = None) -> dict:
    """Matched comparison of ``col == a`` against ``col == b`` on ``metric`` (see the module docstring)."""
    from ..sim.results import SUMMARY_METRICS

    _check_columns(df, [col, metric])
    values = set(df[col].astype(str))
    for v in (a, b):
        if v not in values:
            raise UserError(f"--paired: {col} has no value {v!r}; values: {', '.join(sorted(values))}")
    df = df.assign(**{col: df[col].astype(str)})
    key = on if on is not None else pair_key(df, col, a, b, set(SUMMARY_METRICS))
    _check_columns(df, key)
    ga = df[df[col] == a].set_index(key)[metric] if key else df[df[col] == a][metric].reset_index(drop=True)
    gb = df[df[col] == b].set_index(key)[metric] if key else df[df[col] == b][metric].reset_index(drop=True)
    if key and (not ga.index.is_unique or not gb.index.is_unique):
        raise UserError(f"--paired: the columns {key} do not identify one run of {a} and one of {b}; "
                        "give them with --pair-on")
    joined = ga.to_frame("a").join(gb.to_frame("b"), how="inner")
    res = paired(joined["a"].to_numpy(), joined["b"].to_numpy(), seed=seed)
    return {"a": a, "b": b, "column": col, "metric": metric, "pair_on": key, **res}


def clustered_table(df, col: str, a: str, b: str, metric: str, cluster: str, replicate: str | None = None,
                    on: list[str] | None = None, seed: int = 0) -> dict:
    """The clustered comparison of ``col == a`` against ``col == b`` (see the module docstring): runs are
    matched on ``on`` (default: the pair key, without ``replicate``), grouped into clusters by ``cluster``."""
    from ..sim.results import SUMMARY_METRICS
    from .clusterstats import compare, failure_verdict, verdict

    _check_columns(df, [col, metric, cluster, *([replicate] if replicate else [])])
    values = set(df[col].astype(str))
    for v in (a, b):
        if v not in values:
            raise UserError(f"--paired: {col} has no value {v!r}; values: {', '.join(sorted(values))}")
    df = df.assign(**{col: df[col].astype(str)})
    key = on if on is not None else pair_key(df, col, a, b, set(SUMMARY_METRICS))
    variant = [k for k in key if k not in (cluster, replicate)]
    _check_columns(df, variant)
    df = df.copy().assign(pair_variant=["|".join(map(str, r)) for r in zip(*(df[v].tolist() for v in variant))]
                   if variant else "")
    from .clusterstats import arrays_from_frame

    ya, yb, fa, fb, present, clusters = arrays_from_frame(df, col, a, b, metric, cluster, "pair_variant", replicate)
    c = compare(ya, yb, fa, fb, present, seed=seed)
    return {"a": a, "b": b, "column": col, "metric": metric, "cluster": cluster, "replicate": replicate or "",
            "variant_on": variant, "n_clusters": c.n_clusters, "n_cells": c.n_cells, "ratio": c.ratio,
            "ratio_ci_lo": c.ci_lo, "ratio_ci_hi": c.ci_hi, "log_ratio_wilcoxon_p": c.p,
            "replicate_pairs_below_1": c.pairs_below_1, "replicate_pairs": c.n_pairs, "failed_a": c.failed_a,
            "failed_b": c.failed_b, "runs_a": c.runs_a, "runs_b": c.runs_b, "fail_discordant": c.fail_discordant,
            "fail_a_more": c.fail_a_more, "fail_exact_p": c.fail_p, "verdict": verdict(c, c.p),
            "failure_verdict": failure_verdict(c, c.fail_p)}


def make_table(d: Path, by: list[str], plot: bool = True, metric: str = "max_abs_e_y_m", columns=None,
               paired_with: tuple[str, str] | None = None, pair_on: list[str] | None = None,
               seed: int = 0, cluster: str | None = None, replicate: str | None = None) -> dict:
    """Compute and write the grouped table of batch folder ``d``; returns the paths and the markdown."""
    d = Path(d)
    by = [b.strip() for b in by if b.strip()]
    if not by:
        raise UserError("--by needs at least one column, e.g. --by controller,mu")
    df = read_runs(d)
    columns = list(columns) if columns else list(DEFAULT_COLUMNS)
    _check_columns(df, [metric, *columns])
    cols, rows = group_stats(df, by, seed=seed)
    tag = "_".join(by)
    md = compact_markdown(cols, rows, by, columns)
    out = {"csv": d / f"table_{tag}.csv", "md": d / f"table_{tag}.md", "markdown": md}
    atomic_write_text(out["csv"], csv_text(cols, rows))
    atomic_write_text(out["md"], md)
    if plot:
        out["png"] = plot_groups(df, by, d / "figures" / f"{metric}_{tag}.png", metric)
    if replicate and not cluster:
        raise UserError("--replicate needs --cluster (the replicates are resampled within the clustered comparison)")
    if paired_with:
        a, b = paired_with
        if cluster:
            res = clustered_table(df, by[0], a, b, metric, cluster, replicate, on=pair_on, seed=seed)
        else:
            res = paired_table(df, by[0], a, b, metric, seed=seed, on=pair_on)
        keys = list(res)
        vals = [";".join(res[k]) if isinstance(res[k], list) else res[k] for k in keys]
        name = f"paired_{a}_vs_{b}_{metric}".replace("/", "_")
        atomic_write_text(d / f"{name}.csv", csv_text(keys, [vals]))
        pmd = clustered_markdown(res) if cluster else paired_markdown(res)
        atomic_write_text(d / f"{name}.md", pmd)
        out.update(paired=res, paired_md=pmd, paired_csv=d / f"{name}.csv")
    return out


def paired_markdown(res: dict) -> str:
    return (f"{res['a']} against {res['b']} on {res['metric']} over {res['n_pairs']} matched runs "
            f"(matched on {', '.join(res['pair_on']) or 'row order'}): median ratio {_g(res['median_ratio'])} "
            f"[{LEVEL:.0%} CI {_g(res['ratio_ci_lo'])}, {_g(res['ratio_ci_hi'])}], {res['a']} smaller in "
            f"{_g(100 * res['a_smaller_fraction'])} % of pairs, Wilcoxon signed-rank p = {_g(res['wilcoxon_p'])}\n")


def clustered_markdown(res: dict) -> str:
    rep = f", replicates {res['replicate']} resampled with them" if res["replicate"] else ""
    return (f"{res['a']} against {res['b']} on {res['metric']}: {res['n_clusters']} clusters ({res['cluster']}"
            f"{rep}; {res['n_cells']} cells matched on {', '.join(res['variant_on']) or res['cluster']}): "
            f"geometric-mean ratio {_g(res['ratio'])} [{LEVEL:.0%} CI {_g(res['ratio_ci_lo'])}, "
            f"{_g(res['ratio_ci_hi'])}], signed-rank p of the cluster log ratios = {_g(res['log_ratio_wilcoxon_p'])} "
            f"({res['verdict']}); failed runs {res['failed_a']} of {res['runs_a']} against {res['failed_b']} of "
            f"{res['runs_b']}, exact p = {_g(res['fail_exact_p'])} over {res['fail_discordant']} discordant clusters "
            f"(failed runs never enter the ratio)\n")
