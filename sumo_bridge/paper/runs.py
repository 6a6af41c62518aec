"""``lateral-study reproduce``: the paper's tests (:mod:`sumo_bridge.paper.specs`) run with one command.

Before the runs, each test's route is checked for feasibility (largest v^2 |kappa| over the part of the
route the run reaches, against mu g, with the lane-limit "as-stated" speed profile). A feasible test runs
once (``variant = as-stated``); an infeasible one twice: ``as-stated`` and ``feasible`` (the speed profile
capped at sqrt(0.8 mu g / |kappa|), errata E2). Every test x variant runs in both configurations
(``paper`` and ``realistic``). Traffic is 0 and the seed fixed (0): the reproduction is about the lateral
control, and a leader would make the speed (hence the test) depend on traffic.

Outputs in ``DIR``: ``table.csv`` (one row per test x variant x configuration x controller; deterministic,
rerunning regenerates it byte for byte), ``feasibility.csv``, ``timing.csv`` (wall times: not
deterministic, so kept out of the table), ``road.csv`` (the reference path, for the map figure),
``runs/<name>.csv`` (one time series per run, every ``runs_every``-th SUMO step), ``figures/*.png``
(drawn from the CSVs only, :mod:`sumo_bridge.paper.figures`) and ``report.md`` (:mod:`sumo_bridge.paper.report`).

Runs execute in the worker pool of :mod:`sumo_bridge.studies.pool` (one SUMO per spawned process; a
worker that dies loses only its run, which is retried once), longest first, with a tqdm progress bar.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from controllers import registry as _registry
from vehiclemodel.params import G_MPS2
from vehiclemodel.path import PathCol, ReferencePath

from ..runner import prepare, run_scenario, summary_record
from ..sim.loop import TRACE_COLUMNS, NullBackend, run_episode
from ..sim.results import Col, atomic_write_text, csv_text
from ..sim.scenario import Scenario
from ..sim.setup import feasibility, loop_gain_e4, reachable
from ..studies.pool import run_process_pool
from .report import report
from .specs import (
    CONFIG_ORDER, FEAS_COLUMNS, KAPPA_CHECK, QUICK_DURATION_S, RUN_COLUMNS, SENS_COLUMNS, SENSITIVITY_TAU_S,
    SENSITIVITY_TS_S, TABLE_COLUMNS, TESTS, TRACE_WINDOW, TRACED, WINDOWS, Entry, TestSpec,
)
from .track.profiles import DEFAULT_SPEC, s_ref_m


def _safe(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in name).strip("_")


@dataclass
class Job:
    index: int
    name: str
    test: str
    variant: str
    config: str
    label: str
    scenario: dict
    cost: float = 1.0
    extra: dict = field(default_factory=dict)


def scenario_kwargs(test: TestSpec, entry: Entry, variant: str, config: str, duration_s: float) -> dict:
    kw = dict(network="paper_track", controller=entry.controller, config=config, duration_s=duration_s,
              traffic=0, seed=0, speed_profile=variant, gains=tuple(sorted(entry.gains)))
    kw.update(test.base)
    if entry.uncertainty is not None:
        kw["uncertainty"] = entry.uncertainty
    return kw


def check_feasibility(test: TestSpec, duration_s: float) -> dict:
    """The as-stated route's largest v^2 |kappa| against mu g (and the feasible variant's)."""
    out = {"test": test.name}
    for variant in ("as-stated", "feasible"):
        kw = scenario_kwargs(test, test.entries[0], variant, "realistic", duration_s)
        su = prepare(Scenario(**kw))
        demand, ok = feasibility(su.path, su.start_s_m, duration_s)
        if variant == "as-stated":
            m = reachable(su.path, su.start_s_m, duration_s)
            v = su.path.col(PathCol.VREF_MPS)
            ay = v[m] ** 2 * np.abs(su.path.col(PathCol.KAPPA_1PM)[m])
            mug = su.path.col(PathCol.MU)[m] * G_MPS2
            ratio = ay / mug
            k = int(np.argmax(ratio))
            out.update(mu=test.base.get("mu", "profile [0.8, 1]" if test.base.get("mu_profile") else "lanes"),
                       max_v2_kappa_as_stated_mps2=demand, mu_g_there_mps2=float(mug[k]),
                       demand_over_mu_g=float(ratio[k]), feasible_as_stated=ok)
        else:
            out["max_v2_kappa_feasible_mps2"] = demand
    out["variants"] = "as-stated" if out["feasible_as_stated"] else "as-stated;feasible"
    return out


def build_jobs(duration_s: float, feas: dict[str, dict]) -> list[Job]:
    jobs: list[Job] = []
    for test in TESTS:
        variants = feas[test.name]["variants"].split(";")
        if test.name == "1":
            variants = variants + [f"kappa-{KAPPA_CHECK:g}"]
        for variant in variants:
            for config in CONFIG_ORDER:
                for entry in test.entries:
                    extra = {}
                    if variant.startswith("kappa-"):
                        extra = {"kappa_scale": KAPPA_CHECK}
                        kw = scenario_kwargs(test, entry, "as-stated", config, duration_s)
                    else:
                        kw = scenario_kwargs(test, entry, variant, config, duration_s)
                    t0, dur = TRACE_WINDOW[config]
                    if test.name == "1" and variant == "feasible" and entry.label in TRACED and t0 < duration_s:
                        kw.update(trace_start_s=t0, trace_duration_s=dur)
                    name = _safe(f"t{test.name}_{variant}_{config}_{entry.label}")
                    unc = kw.get("uncertainty", 0.0)
                    cost = (1.0 if config == "realistic" else 4.0 * (2.0 if unc >= 0.3 - 1e-12 else 1.0))
                    jobs.append(Job(len(jobs), name, test.name, variant, config, entry.label, kw, cost, extra))
    return jobs


def sensitivity_jobs(duration_s: float, start: int) -> list[Job]:
    """The literal-gain sensitivity runs (specs.SENSITIVITY_TS_S, SENSITIVITY_TAU_S), numbered from ``start``."""
    test = TESTS[0]
    jobs: list[Job] = []
    paper = (("c_1ps", 5.0), ("k1_mps2", 1e4), ("k2_mps2", 1e4), ("alpha", 15.0))  # Table 2
    for ts in SENSITIVITY_TS_S:
        kw = scenario_kwargs(test, Entry("afsmc-dob", "afsmc-dob"), "feasible", "paper", duration_s)
        kw["dt_control_s"] = ts
        name = _safe(f"sens_ts_{ts:g}_afsmc-dob")
        jobs.append(Job(start + len(jobs), name, "sens", "ts", "paper", "afsmc-dob", kw,
                        cost=min(8.0, 1e-5 / ts * 4.0), extra={"sweep": "ts"}))
    for tau in SENSITIVITY_TAU_S:
        for ctrl in ("afsmc-dob", "st-smc"):
            gains = paper if ctrl == "afsmc-dob" else ()
            kw = scenario_kwargs(test, Entry(ctrl, ctrl, gains), "feasible", "realistic", min(duration_s, 20.0))
            kw.update(dt_control_s=1e-5, actuator_tau_s=tau)
            name = _safe(f"sens_tau_{tau:g}_{ctrl}")
            jobs.append(Job(start + len(jobs), name, "sens", "tau", "realistic", ctrl, kw, cost=8.0,
                            extra={"sweep": "tau"}))
    return jobs


def decimate(rows: np.ndarray, every: int) -> np.ndarray:
    """Every ``every``-th row (and the last) in the columns of specs.RUN_COLUMNS; the command's envelope
    columns hold the min / max over the rows each kept row stands for."""
    n = len(rows)
    idx = list(range(0, n, every))
    if n and (n - 1) % every:
        idx.append(n - 1)
    cols = [int(Col[c.upper()]) for c in RUN_COLUMNS]
    out = rows[idx][:, cols]
    lo, hi = RUN_COLUMNS.index("delta_cmd_min_rad"), RUN_COLUMNS.index("delta_cmd_max_rad")
    for k in range(1, len(idx)):
        block = rows[idx[k - 1] + 1: idx[k] + 1]
        with np.errstate(all="ignore"):
            out[k, lo] = np.nanmin(block[:, Col.DELTA_CMD_MIN_RAD]) if np.any(np.isfinite(block[:, Col.DELTA_CMD_MIN_RAD])) else np.nan
            out[k, hi] = np.nanmax(block[:, Col.DELTA_CMD_MAX_RAD]) if np.any(np.isfinite(block[:, Col.DELTA_CMD_MAX_RAD])) else np.nan
    return out


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    m = np.isfinite(a) & np.isfinite(b)
    if m.sum() < 3 or np.std(a[m]) == 0 or np.std(b[m]) == 0:
        return math.nan
    return float(np.corrcoef(a[m], b[m])[0, 1])


def series_metrics(rows: np.ndarray, sc: Scenario) -> dict:
    """The table's metrics that come from the time series (see specs.TABLE_COLUMNS)."""
    out = {}
    cs, cy, ce = Col.S_M, Col.Y_L_M, Col.E_Y_M
    win = _window_s(sc.duration_s)
    for w, col in (("50kmh", cy), ("155kmh", cy), ("turn", cy), ("early", cy), ("late", cy)):
        out[f"max_abs_y_l_{w}_m"] = _max_in(rows, cs, col, *win[w])
    out["max_abs_e_y_155kmh_m"] = _max_in(rows, cs, ce, *win["155kmh"])
    out["max_abs_e_y_turn_m"] = _max_in(rows, cs, ce, *win["turn"])
    r = rows[1:]
    out["corr_delta_kappa"] = _corr(r[:, Col.DELTA_RAD], r[:, Col.KAPPA_1PM])
    d, dh = rows[:, Col.D_TRUE], rows[:, Col.D_HAT]
    fin = np.isfinite(d)
    out["rms_d_mps"] = float(np.sqrt(np.mean(d[fin] ** 2))) if fin.any() else math.nan
    dhf = dh[np.isfinite(dh)]
    out["max_abs_d_hat_mps"] = float(np.max(np.abs(dhf))) if dhf.size else math.nan
    derr = (d - dh)[np.isfinite(d - dh)]
    out["rms_d_err_mps"] = float(np.sqrt(np.mean(derr**2))) if derr.size else math.nan
    out["max_abs_d_err_mps"] = float(np.max(np.abs(derr))) if derr.size else math.nan
    t = rows[:, Col.T_S]
    big = np.nonzero(np.abs(rows[:, cy]) > FOLLOWING_LIMIT_M)[0]
    t_end = float(t[big[0]]) if big.size else float(t[-1])
    phase = (t >= sc.d_t0_s) & (t < t_end) if big.size else (t >= sc.d_t0_s)
    following = sc.disturbance != "none" and phase.sum() >= 3
    out["corr_y_l_d"] = _corr(rows[phase, cy], d[phase]) if following else math.nan
    out["max_abs_y_l_following_m"] = float(np.max(np.abs(rows[phase, cy]))) if following else math.nan
    out["following_end_s"] = t_end if following else math.nan
    return out


FOLLOWING_LIMIT_M = 0.5
"""|y_L| beyond which a run under the disturbance is no longer following it but diverging [m]."""


def _window_s(duration_s: float) -> dict[str, tuple[float, float]]:
    out = {}
    for k, (t0, t1) in WINDOWS.items():
        s0, s1 = s_ref_m(np.array([t0, t1]))
        out[k] = (float(s0) + DEFAULT_SPEC.start_s_m, float(s1) + DEFAULT_SPEC.start_s_m)
    return out


def _max_in(rows, col_s, col_v, lo, hi) -> float:
    s = rows[:, col_s]
    m = (s >= lo) & (s <= hi)
    if not np.any(m):
        return math.nan
    v = np.abs(rows[m, col_v])
    v = v[np.isfinite(v)]
    return float(v.max()) if v.size else math.nan


def _loop_gain(setup) -> float:
    """Errata E4's k1 alpha Ts (1 + l2) b/b_hat of the run (b: the plant's b1 at mu = 1)."""
    return loop_gain_e4(setup.scenario, setup.gains, setup.vehicle, setup.plant_vehicle)


def _run_kappa_scaled(sc, scale: float):
    """The errata's curvature-scaled check variant, offline (NullBackend) on the network's path x scale."""
    su = prepare(sc)
    g = su.path.grid.copy()
    g[PathCol.KAPPA_1PM] *= scale
    g[PathCol.DKAPPA_DS_1PM2] *= scale
    path = ReferencePath(su.path.ds_m, g, su.path.closed, dict(su.path.info))
    # the path keeps the lanes' mu; the feasibility window is taken from the route's start
    su2 = prepare(dataclasses.replace(sc, mu_profile="none"), path=path, start_s_m=su.start_s_m)
    rows, summ = run_episode(su2, NullBackend())
    return su2, rows, summary_record(sc, su2, summ)


@dataclass(frozen=True)
class JobTask:
    """One reproduction run for the worker pool: the job, the output folder and the rows' decimation."""

    run_id: str
    job: Job
    out: str
    runs_every: int
    attempt: int = 1


@dataclass(frozen=True)
class JobResult:
    """A finished job: its index among the jobs, its table row and its timing row."""

    index: int
    row: dict
    timing: dict


def run_job(task: JobTask) -> JobResult:
    """Worker (:func:`sumo_bridge.studies.pool.run_process_pool`): one run, retried once if it raised.
    Never raises: an exception becomes ``completed = false`` with its reason."""
    t0 = time.perf_counter()
    idx, row, tim = _run_job_once(task.job, task.out, task.runs_every)
    attempts = 1
    if str(row.get("failure_reason", "")).startswith("error:"):
        idx, row, tim = _run_job_once(task.job, task.out, task.runs_every)
        attempts = 2
    tim.update(wall_s=time.perf_counter() - t0, attempts=attempts)
    return JobResult(idx, row, tim)


def _run_job_once(job, out_dir, runs_every) -> tuple[int, dict, dict]:
    t0 = time.perf_counter()
    row: dict = {"test": job.test, "variant": job.variant, "config": job.config, "controller": job.label,
                 "in_paper": _registry.CONTROLLERS[job.scenario["controller"]].in_paper, "run": job.name, "duration_s": job.scenario["duration_s"],
                 "uncertainty": job.scenario.get("uncertainty", 0.0)}
    try:
        sc = Scenario(**job.scenario)
        trace: list = []
        if job.extra.get("kappa_scale"):
            setup, rows, summ = _run_kappa_scaled(sc, job.extra["kappa_scale"])
        else:
            setup, rows, summ = run_scenario(sc, backend="libsumo", trace=trace)
        cols = SENS_COLUMNS if job.test == "sens" else TABLE_COLUMNS
        for k in cols:
            if k in summ and k not in row:
                row[k] = summ[k]
        row["mu"] = sc.mu if sc.mu is not None else sc.mu_profile
        row["loop_gain_e4"] = _loop_gain(setup)
        if job.test == "sens":
            row.update(sweep=job.extra["sweep"], actuator_tau_s=sc.actuator.tau_s if sc.actuator.mode == "rate"
                       else math.nan)
        else:
            row.update(series_metrics(rows, sc))
            write_csv(Path(out_dir) / "runs" / f"{job.name}.csv", RUN_COLUMNS, decimate(rows, runs_every))
            if sc.trace_duration_s > 0:
                write_csv(Path(out_dir) / "runs" / f"{job.name}.trace.csv", TRACE_COLUMNS, trace)
    except Exception as exc:  # a broken run is a row of the table, not a crash of the reproduction
        row.update(completed=False, failure_reason=f"error: {type(exc).__name__}: {exc}".replace("\n", " "),
                   failure_time_s=math.nan)
    wall = time.perf_counter() - t0
    return job.index, row, {"run": job.name, "wall_s": wall, "worker": os.getpid()}


def write_road(out: Path, duration_s: float) -> None:
    """The reference path (lane-0 centre line) every 1 m, for the map figure."""
    su = prepare(Scenario(network="paper_track", traffic=0, duration_s=duration_s))
    p = su.path
    step = max(1, int(round(1.0 / p.ds_m)))
    cols = ("s_m", "x_m", "y_m", "psi_rad", "kappa_1pm", "half_width_m")
    data = np.column_stack([p.s_m, p.col(PathCol.X_M), p.col(PathCol.Y_M), p.col(PathCol.PSI_RAD),
                            p.col(PathCol.KAPPA_1PM), p.col(PathCol.HALF_WIDTH_M)])[::step]
    atomic_write_text(out / "road.csv", csv_text(cols, data))


def reproduce(out: Path, quick: bool = False, workers: int | None = None, progress: bool = True,
              runs_every: int = 1, figures: bool = True, fair: Path | None = None) -> dict:
    """Run every test; write DIR/table.csv, feasibility.csv, timing.csv, road.csv, runs/, figures/, report.md."""
    from tqdm import tqdm

    out = Path(out)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    duration = QUICK_DURATION_S if quick else 90.0
    wall0 = time.perf_counter()
    feas = {t.name: check_feasibility(t, 90.0) for t in TESTS}  # the full test, also for --quick
    atomic_write_text(out / "feasibility.csv",
                      csv_text(FEAS_COLUMNS, [[feas[t.name][c] for c in FEAS_COLUMNS] for t in TESTS]))
    write_road(out, duration)
    table_jobs = build_jobs(duration, feas)
    sens_jobs = sensitivity_jobs(duration, len(table_jobs))
    jobs = table_jobs + sens_jobs
    keep = {f"{j.name}.csv" for j in jobs} | {f"{j.name}.trace.csv" for j in jobs}
    for f in (out / "runs").glob("*.csv"):  # a previous run's leftovers would be mistaken for results
        if f.name not in keep:
            f.unlink()
    order = sorted(jobs, key=lambda j: (-j.cost, j.index))
    n_workers = max(1, min(workers or os.cpu_count() or 1, len(jobs)))
    rows: dict[int, dict] = {}
    timing: dict[int, dict] = {}
    bar = tqdm(total=len(jobs), unit="run", desc="reproduce", file=sys.stderr, disable=not progress,
               mininterval=0.5)

    def on_result(task: JobTask, res: JobResult) -> bool:
        rows[res.index] = res.row
        timing[res.index] = res.timing
        bar.set_postfix_str(res.row["run"][:40], refresh=False)
        bar.update(1)
        return False

    def on_crash(task: JobTask, reason) -> bool:
        if task.attempt < 2:
            return True
        j = task.job  # a run whose worker died twice is a row of the table, not a crash
        rows[j.index] = {"test": j.test, "variant": j.variant, "config": j.config, "controller": j.label,
                         "run": j.name, "completed": False, "failure_reason": f"error: {reason}"}
        timing[j.index] = {"run": j.name, "wall_s": math.nan, "worker": 0, "attempts": task.attempt}
        bar.update(1)
        return False

    tasks = [JobTask(j.name, j, str(out), runs_every) for j in order]
    try:
        run_process_pool(tasks, n_workers, on_result, on_crash, work=run_job)
    finally:
        bar.close()
    table = [[rows[j.index].get(c, math.nan) for c in TABLE_COLUMNS] for j in table_jobs]
    atomic_write_text(out / "table.csv", csv_text(TABLE_COLUMNS, table))
    sens = [[rows[j.index].get(c, math.nan) for c in SENS_COLUMNS] for j in sens_jobs]
    atomic_write_text(out / "sensitivity.csv", csv_text(SENS_COLUMNS, sens))
    total = time.perf_counter() - wall0
    trows = [[timing[j.index]["run"], timing[j.index]["wall_s"], timing[j.index]["worker"],
              timing[j.index]["attempts"]] for j in jobs]
    trows.append(["TOTAL", total, n_workers, 0])
    atomic_write_text(out / "timing.csv", csv_text(("run", "wall_s", "worker", "attempts"), trows))
    res = {"table": out / "table.csv", "n_runs": len(jobs), "wall_s": total, "workers": n_workers,
           "n_failed": sum(1 for j in jobs if not rows[j.index].get("completed", False))}
    if figures:
        res.update(report(out, fair=fair))
    return res


def write_csv(path: Path, columns, rows) -> None:
    atomic_write_text(path, csv_text(columns, rows))
