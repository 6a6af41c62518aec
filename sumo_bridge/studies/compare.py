"""Compare runs you already have: ``lateral-study compare RUN_DIR... [--by COL] [--x t|s]``.

Each argument is

- a run folder (``timeseries.csv`` + ``summary.json``, as ``lateral-study run`` writes it);
- a batch folder (``runs.csv``): every run of it that produced results (``status = ok``);
- one run of a batch, ``BATCH/runs/<run_id>`` or ``BATCH/runs/<name>`` (the readable name of ``runs.csv``,
  e.g. ``BATCH/runs/st-smc_traffic=15_seed=0``; a trailing ``.csv`` or ``.json`` is allowed).

Outputs in ``OUT`` (default ``./lateral-study-out/compare``):

- ``compare.csv``: one row per run: ``label``, ``source``, the scenario fields that differ between the runs
  (flat names, :mod:`sumo_bridge.sim.flat`), the ``--by`` columns, then every summary metric of
  :data:`~sumo_bridge.sim.results.RUNS_METRICS`, read from the run's own summary (never recomputed);
- ``compare.md``: the same with the main metrics, as a markdown table (also printed);
- ``figures/<q>_vs_<x>.png`` for q in e_y_m, y_l_m, delta_rad, vx_mps: one line per run against time
  (``--x t``) or arc length (``--x s``), coloured by the ``--by`` value when given.

A run's label is its ``--by`` values (``controller=st-smc``), else the fields in which the runs differ, else its
folder name. Figures are drawn from the saved CSVs only.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from ..errors import UserError
from ..sim.flat import flat_scenario
from ..sim.results import (RUNS_METRICS, TIMESERIES_COLUMNS, TIMESERIES_UNITS, atomic_write_text, csv_text,
                           markdown_table)
from ..sim.scenario import SCENARIO_FIELDS, scenario_from_mapping

QUANTITIES: tuple[tuple[str, str], ...] = (
    ("e_y_m", "lateral error e_y (CG)"),
    ("y_l_m", "look-ahead error y_L"),
    ("delta_rad", "road-wheel angle delta"),
    ("vx_mps", "speed v_x"),
)
"""The overlaid time-series columns and their titles."""

X_AXES = {"t": ("t_s", "t [s]"), "s": ("s_m", "s [m]")}

MD_METRICS: tuple[str, ...] = (
    "completed", "end_reason", "t_end_s", "max_abs_e_y_m", "rms_e_y_m", "max_abs_y_l_m", "rms_y_l_m",
    "rms_delta_rad", "tv_delta_radps", "collisions",
)
"""The metrics of the markdown table (the CSV has all of RUNS_METRICS)."""


@dataclass
class RunRef:
    """One run to compare: where it came from, its flat scenario, its summary and its time series."""

    source: str
    flat: dict
    summary: dict
    ts_path: Path
    label: str = ""


# ------------------------------------------------------------------------------------------ finding runs
def _scenario_flat(stored: dict, where: str) -> dict:
    """Flat fields of a stored scenario (``scenario.json`` or a batch record's ``scenario``)."""
    d = {k: v for k, v in stored.items() if k in SCENARIO_FIELDS}
    try:
        return flat_scenario(scenario_from_mapping(d, where=where))
    except UserError:  # a scenario this version cannot rebuild (an old field value): what is stored
        return {k: v for k, v in stored.items() if not isinstance(v, dict)}


def _read_json(p: Path) -> dict:
    try:
        return json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        raise UserError(f"{p} cannot be read: {exc}") from None


def _run_folder(d: Path) -> RunRef:
    summ = _read_json(d / "summary.json")
    flat = _scenario_flat(_read_json(d / "scenario.json"), str(d)) if (d / "scenario.json").exists() else {}
    return RunRef(str(d), flat, summ, d / "timeseries.csv")


def _batch_record(batch: Path, run_id: str) -> RunRef:
    rec = _read_json(batch / "runs" / f"{run_id}.json")
    if rec.get("status") != "ok" or not rec.get("summary"):
        raise UserError(f"run {run_id} of {batch} has no results (status {rec.get('status')!r})")
    flat = _scenario_flat(rec.get("scenario") or {}, f"{batch}/runs/{run_id}.json")
    ts = batch / "runs" / f"{run_id}.csv"
    name = rec.get("name") or run_id
    return RunRef(f"{batch}/runs/{name}", flat, rec["summary"], ts)


def _runs_table(batch: Path):
    import pandas as pd

    try:
        return pd.read_csv(batch / "runs.csv", dtype={"run_id": str, "name": str})
    except (OSError, ValueError) as exc:
        raise UserError(f"{batch / 'runs.csv'} cannot be read: {exc}") from None


def resolve(arg: str) -> list[RunRef]:
    """The runs an argument names (see the module docstring); UserError if it names none."""
    p = Path(arg)
    if p.is_dir() and (p / "summary.json").is_file() and (p / "timeseries.csv").is_file():
        return [_run_folder(p)]
    if p.is_dir() and (p / "runs.csv").is_file():
        df = _runs_table(p)
        ok = df[df["status"] == "ok"] if "status" in df.columns else df
        refs = [_batch_record(p, rid) for rid in ok["run_id"]]
        if not refs:
            raise UserError(f"batch {p} has no run with results yet")
        return refs
    stem = p.name.removesuffix(".csv").removesuffix(".json")
    if p.parent.name == "runs" and (p.parent.parent / "runs.csv").is_file():
        batch = p.parent.parent
        if (p.parent / f"{stem}.json").is_file():
            return [_batch_record(batch, stem)]
        df = _runs_table(batch)
        if "name" in df.columns:
            hit = df[df["name"] == stem]
            if len(hit):
                return [_batch_record(batch, str(hit["run_id"].iloc[0]))]
        names = ", ".join(df["name"].astype(str).head(8)) if "name" in df.columns else ""
        raise UserError(f"{batch} has no run {stem!r} (neither a run id nor a name)"
                        + (f"; names: {names}{', ...' if len(df) > 8 else ''}" if names else ""))
    if not p.exists():
        raise UserError(f"{arg} does not exist")
    raise UserError(f"{arg} is neither a run folder (timeseries.csv + summary.json), a batch folder (runs.csv) "
                    "nor a batch run (BATCH/runs/<run_id or name>)")


# ----------------------------------------------------------------------------------------------- labels
def differing(refs: list[RunRef]) -> list[str]:
    """The flat scenario fields whose values are not the same in every run (in field order)."""
    keys: dict[str, None] = {}
    for r in refs:
        keys.update(dict.fromkeys(r.flat))

    def same(a, b):
        if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
            return True
        return a == b

    return [k for k in keys if not all(same(r.flat.get(k), refs[0].flat.get(k)) for r in refs[1:])]


def _value(r: RunRef, col: str):
    """A run's value of a flat scenario field or summary metric (None where it has none, e.g. a gain of
    another law)."""
    if col in r.flat:
        return r.flat[col]
    return r.summary.get(col)


def _fmt(v) -> str:
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return "nan" if v != v else f"{v:.4g}"
    return "-" if v is None else str(v)


def label_runs(refs: list[RunRef], by: list[str]) -> list[str]:
    """Set each run's label (see the module docstring); returns the columns the labels are made of."""
    if by:
        cols = by
    else:  # the scenario's own fields first; a law's gains only when nothing else tells the runs apart
        diff = differing(refs)
        cols = ([c for c in diff if "." not in c] or [c for c in diff if c.startswith("vehicle.")] or diff)[:3]
    for r in refs:
        r.label = ", ".join(f"{c}={_fmt(_value(r, c))}" for c in cols) if cols else Path(r.source).name
    seen: dict[str, int] = {}
    for r in refs:  # same label twice (e.g. --by controller over several seeds): number them
        seen[r.label] = seen.get(r.label, 0) + 1
    count: dict[str, int] = {}
    for r in refs:
        if seen[r.label] > 1:
            count[r.label] = count.get(r.label, 0) + 1
            r.label = f"{r.label} #{count[r.label]}"
    return cols


# ------------------------------------------------------------------------------------------------ table
def table(refs: list[RunRef], by: list[str]) -> tuple[list[str], list[list]]:
    """(columns, rows) of ``compare.csv``: label, source, the differing fields, the --by columns, the metrics."""
    fields = [c for c in [*differing(refs), *by] if c not in RUNS_METRICS]
    fields = list(dict.fromkeys(fields))
    cols = ["label", "source", *fields, *RUNS_METRICS]
    rows = []
    for r in refs:
        row = [r.label, r.source]
        row += [r.flat.get(c, r.summary.get(c)) for c in fields]
        row += [r.summary.get(m) for m in RUNS_METRICS]  # JSON null (NaN when written) -> nan
        rows.append([math.nan if v is None else v for v in row])
    return cols, rows


def markdown(cols: list[str], rows: list[list], fields: list[str] | None = None) -> str:
    """The markdown table: label, ``fields`` (default: the differing scenario fields but the gains), the
    main metrics (:data:`MD_METRICS`)."""
    if fields is None:
        fields = [c for c in cols if c not in RUNS_METRICS and c not in ("label", "source")
                  and not c.startswith("gains.")]
    keep = [i for i, c in enumerate(cols) if c == "label" or c in fields or c in MD_METRICS]
    return markdown_table([cols[i] for i in keep], ([_fmt(r[i]) for i in keep] for r in rows)) + "\n"


# ---------------------------------------------------------------------------------------------- figures
def overlay(refs: list[RunRef], x: str, by: list[str], folder: Path) -> list[Path]:
    """One figure per quantity of :data:`QUANTITIES`, every run one line (drawn from the saved CSVs)."""
    import matplotlib

    from ..sim.plots import subplots
    import pandas as pd

    xcol, xlabel = X_AXES[x]
    series = []
    for r in refs:
        try:
            df = pd.read_csv(r.ts_path, usecols=[xcol, *(q for q, _ in QUANTITIES)])
        except (OSError, ValueError) as exc:
            raise UserError(f"{r.ts_path} cannot be read as a time series: {exc}") from None
        series.append(df)
    groups = {}
    for r in refs:
        key = tuple(_fmt(_value(r, c)) for c in by) if by else (r.label,)
        groups.setdefault(key, len(groups))
    colours = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    styles = ["-", "--", ":", "-."]
    within: dict[tuple, int] = {}
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for q, title in QUANTITIES:
        fig, ax = subplots(figsize=(9, 4), constrained_layout=True)
        within.clear()
        for r, df in zip(refs, series):
            key = tuple(_fmt(_value(r, c)) for c in by) if by else (r.label,)
            g = groups[key]
            k = within.get(key, 0)
            within[key] = k + 1
            ax.plot(df[xcol], df[q], lw=0.9, color=colours[g % len(colours)], ls=styles[k % len(styles)],
                    label=r.label)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(f"{q} [{TIMESERIES_UNITS.get(q, '')}]")
        ax.set_title(f"{title}: {len(refs)} run(s)")
        ax.grid(alpha=0.3)
        if len(refs) <= 16:
            ax.legend(fontsize=7, loc="best")
        p = folder / f"{q}_vs_{x}.png"
        fig.savefig(p, dpi=110)
        out.append(p)
    return out


# ------------------------------------------------------------------------------------------------- main
def compare(args: list[str], out: Path, by: list[str] | None = None, x: str = "t", plot: bool = True) -> dict:
    """Resolve ``args``, write ``compare.csv``, ``compare.md`` and the overlay figures into ``out``;
    returns ``{"runs", "csv", "md", "markdown", "figures"}``."""
    if x not in X_AXES:
        raise UserError(f"--x must be one of {', '.join(X_AXES)}, got {x!r}")
    if not args:
        raise UserError("compare needs at least one run folder, batch folder or batch run")
    by = [b.strip() for b in (by or []) if b.strip()]
    refs = [ref for a in args for ref in resolve(a)]
    missing = [c for c in by if not any(c in r.flat or c in r.summary for r in refs)]
    if missing:
        avail = sorted({*refs[0].flat, *refs[0].summary})
        raise UserError(f"--by: no column {missing[0]!r} in the runs; available: {', '.join(avail)}")
    label_cols = label_runs(refs, by)
    cols, rows = table(refs, by)
    md = markdown(cols, rows, [c for c in cols if c not in RUNS_METRICS and c not in ("label", "source")
                               and (not c.startswith("gains.") or c in label_cols)])
    out = Path(out)
    for old in (out / "figures").glob("*_vs_*.png"):  # an earlier comparison's figures would mislead
        old.unlink()
    atomic_write_text(out / "compare.csv", csv_text(cols, rows))
    atomic_write_text(out / "compare.md", md)
    figs = overlay(refs, x, by, out / "figures") if plot else []
    return {"runs": refs, "csv": out / "compare.csv", "md": out / "compare.md", "markdown": md, "figures": figs}


assert set(q for q, _ in QUANTITIES) <= set(TIMESERIES_COLUMNS)
