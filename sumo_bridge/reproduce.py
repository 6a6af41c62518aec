"""``lateral-study reproduce``: the paper's three tests (model.md 5.2) as named scenarios, run with one command.

Tests (paper section 4; model.md 5.2 with its errata):

- ``1``  "low": plant m, C_f, C_r +15 % (+13 % for the conventional SMC), friction along the road
  mu in [0.8, 1] (``mu_profile = "paper-cos"``: per SUMO lane the mean of 0.9 + 0.1 cos(2 pi t/30) over
  the lane, t the paper time of the road position; the same values in SUMO's lanes and in the plant),
  no disturbance; smc (sign), smc-sat, st-smc, asmc-dob, afsmc-dob.
- ``1b``: +15 %, mu = 0.4; asmc-dob against afsmc-dob (Fig. 12).
- ``2``  "middle": +30 %, mu = 0.1; st-smc, asmc-dob, afsmc-dob (Figs. 13-15).
- ``3``  "high": +30 %, mu = 0.1, mismatched disturbance d(t) = sin(2 pi (t - 10)/20) for t >= 10 s on
  e_y_dot (model.md 4.2); st-smc, asmc-dob, afsmc-dob, and the standard DOB against DOB-FS (afsmc-dob
  with ``observer`` = 0 / 1) at l2 = :data:`L2_DOB_PAIR` (with the paper's l2 = 0 both observers are the
  same filter, model.md 3.7 #6).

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
(drawn from the CSVs only, :mod:`sumo_bridge.report_figures`) and ``report.md``.

Runs execute in a ``spawn`` process pool (libsumo allows one simulation per process; each worker runs its
jobs one after another), longest first, with a tqdm progress bar.
"""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .results import atomic_write_text, csv_text

L2_DOB_PAIR = 0.02
"""l2 of the DOB / DOB-FS pair of test 3. Larger l2 lets so much model error into d_hat
(d_hat -> d + (l2/l1)[(a - a_hat) + (b - b_hat) u], model.md 3.3) that the realistic configuration loses
the path at mu = 0.1 (0.05 already doubles max |y_L|; 0.2 leaves the road)."""

QUICK_DURATION_S = 5.0

#: road windows in paper time [s] (turned into road positions with paper_track.s_ref_m, so the feasible
#: variant, which drives them later, is measured on the same piece of road)
WINDOWS = {
    "50kmh": (0.0, 14.5),  # 50 km/h, first turn (rho = -0.03)
    "155kmh": (25.0, 40.0),  # 155 km/h, gentle S-bend
    "turn": (52.0, 58.0),  # the sharp turn rho = 0.05 at 50 km/h (paper Fig. 8)
}


@dataclass(frozen=True)
class Entry:
    """One controller of a test: table label, registry name, extra scenario fields, gains."""

    label: str
    controller: str
    gains: tuple = ()
    uncertainty: float | None = None  # None: the test's


@dataclass(frozen=True)
class TestSpec:
    name: str
    title: str
    base: dict
    entries: tuple[Entry, ...]
    paper: str = ""  # what the paper reports (model.md 5.2)


_DOB_PAIR = (
    Entry(f"afsmc-dob/DOB l2={L2_DOB_PAIR:g}", "afsmc-dob", (("l2", L2_DOB_PAIR), ("observer", 0.0))),
    Entry(f"afsmc-dob/DOB-FS l2={L2_DOB_PAIR:g}", "afsmc-dob", (("l2", L2_DOB_PAIR), ("observer", 1.0))),
)

TESTS: tuple[TestSpec, ...] = (
    TestSpec(
        "1", 'test 1 "low": +15 % (SMC +13 %), mu in [0.8, 1] along the road, d = 0',
        dict(uncertainty=0.15, mu_profile="paper-cos", disturbance="none"),
        (Entry("smc", "smc", uncertainty=0.13), Entry("smc-sat", "smc-sat", uncertainty=0.13),
         Entry("st-smc", "st-smc"), Entry("asmc-dob", "asmc-dob"), Entry("afsmc-dob", "afsmc-dob")),
        "SMC sign: chattering, stops at 21 s; SMC sat: grows with speed to ~1.4 m; ST peak ~2e-3 m in the "
        "sharp turn; DOB controllers smaller",
    ),
    TestSpec(
        "1b", "test 1b: +15 %, mu = 0.4, d = 0",
        dict(uncertainty=0.15, mu=0.4, disturbance="none"),
        (Entry("asmc-dob", "asmc-dob"), Entry("afsmc-dob", "afsmc-dob")),
        "AFSMC-DOB 'significantly' smaller error than ASMC-DOB (Fig. 12)",
    ),
    TestSpec(
        "2", 'test 2 "middle": +30 %, mu = 0.1, d = 0',
        dict(uncertainty=0.30, mu=0.1, disturbance="none"),
        (Entry("st-smc", "st-smc"), Entry("asmc-dob", "asmc-dob"), Entry("afsmc-dob", "afsmc-dob")),
        "ST clearly larger; AFSMC-DOB converges to 0, ASMC-DOB to a small non-zero value (Figs. 13-15)",
    ),
    TestSpec(
        "3", 'test 3 "high": +30 %, mu = 0.1, d(t) = sin(2 pi (t - 10)/20) m/s on e_y_dot',
        dict(uncertainty=0.30, mu=0.1, disturbance="sine", d_amp_mps=1.0, d_t0_s=10.0, d_period_s=20.0),
        (Entry("st-smc", "st-smc"), Entry("asmc-dob", "asmc-dob"), Entry("afsmc-dob", "afsmc-dob"))
        + _DOB_PAIR,
        "ST > 0.3 m following d; DOB controllers stabilise; DOB-FS smaller estimation error (Figs. 16-18)",
    ),
)

CONFIG_ORDER = ("paper", "realistic")

TABLE_COLUMNS: tuple[str, ...] = (
    "test", "variant", "config", "controller",
    "rms_e_y_m", "max_abs_e_y_m", "rms_y_l_m", "max_abs_y_l_m",
    "rms_delta_rad", "max_abs_delta_rad", "rms_delta_rate_radps", "tv_delta_radps", "saturated_fraction",
    "completed", "failure_time_s", "failure_reason", "t_end_s",
    "max_abs_y_l_50kmh_m", "max_abs_y_l_155kmh_m", "max_abs_e_y_155kmh_m",
    "max_abs_y_l_turn_m", "max_abs_e_y_turn_m",
    "rms_d_err_mps", "max_abs_d_err_mps",
    "uncertainty", "mu", "dt_control_s", "tyre", "loop_gain_e4",
    "max_lateral_demand_mps2", "feasible", "max_abs_ay_mps2", "max_abs_beta_rad", "max_sumo_drift_m",
    "duration_s", "run",
)
"""``table.csv``. Whole-run statistics (rms/max of e_y, y_L, delta, delta rate, the steering total
variation per second ``tv_delta_radps`` = the chattering measure) are at the control rate (the kernel's);
the window maxima (``*_50kmh``: paper t in [0, 14.5] s, ``*_155kmh``: [25, 40] s, ``*_turn``: the sharp
turn [52, 58] s; windows are road positions, so a slower variant is measured on the same road) and the
disturbance-estimation error ``d - d_hat`` are from the time series at the SUMO step (100 Hz).
``loop_gain_e4`` = k1 alpha Ts b/b_hat with b the plant's b1 at mu = 1 (errata E4; stable below 2).
No wall time here: see ``timing.csv``."""

FEAS_COLUMNS = ("test", "mu", "max_v2_kappa_as_stated_mps2", "mu_g_there_mps2", "demand_over_mu_g",
                "feasible_as_stated", "max_v2_kappa_feasible_mps2", "variants")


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
    from .loop import feasibility, prepare
    from .scenario import Scenario
    from vehiclemodel.path import PathCol

    out = {"test": test.name}
    for variant in ("as-stated", "feasible"):
        kw = scenario_kwargs(test, test.entries[0], variant, "realistic", duration_s)
        su = prepare(Scenario(**kw))
        demand, ok = feasibility(su.path, su.start_s_m, duration_s)
        if variant == "as-stated":
            s = su.path.s_m
            v = su.path.col(PathCol.VREF_MPS)
            reach = su.start_s_m + duration_s * float(np.max(v)) + 50.0
            m = (s >= su.start_s_m - 1.0) & (s <= reach)
            ay = v[m] ** 2 * np.abs(su.path.col(PathCol.KAPPA_1PM)[m])
            mug = su.path.col(PathCol.MU)[m] * 9.81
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
        for variant in variants:
            for config in CONFIG_ORDER:
                for entry in test.entries:
                    kw = scenario_kwargs(test, entry, variant, config, duration_s)
                    name = _safe(f"t{test.name}_{variant}_{config}_{entry.label}")
                    unc = kw.get("uncertainty", 0.0)
                    cost = (1.0 if config == "realistic" else 4.0 * (2.0 if unc >= 0.3 - 1e-12 else 1.0))
                    jobs.append(Job(len(jobs), name, test.name, variant, config, entry.label, kw, cost))
    return jobs


def _window_s(duration_s: float) -> dict[str, tuple[float, float]]:
    from .paper_track import DEFAULT_SPEC, s_ref_m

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
    from controllers.smc_dob_fuzzy import reaching_loop_gain

    g = setup.gains
    if not hasattr(g, "k1_mps2"):
        return math.nan
    sc = setup.scenario
    v = setup.vehicle
    pv = v.perturbed(sc.uncertainty)

    def b1(veh):
        return veh.cf_n_per_rad / veh.mass_kg + sc.lookahead_m * veh.lf_m * veh.cf_n_per_rad / veh.yaw_inertia_kgm2

    eff = (1.0 + g.l2) if hasattr(g, "l2") else 1.0  # d_hat = p + l1 x1 + l2 x2 enters sigma
    return reaching_loop_gain(g, sc.resolved_dt_control_s, eff * b1(pv) / b1(v))


def run_job(args) -> tuple[int, dict, dict]:
    """Worker: one run. Never raises: an exception becomes ``completed = false`` with its reason."""
    job, out_dir, runs_every = args
    t0 = time.perf_counter()
    row: dict = {"test": job.test, "variant": job.variant, "config": job.config, "controller": job.label,
                 "run": job.name, "duration_s": job.scenario["duration_s"],
                 "uncertainty": job.scenario.get("uncertainty", 0.0)}
    try:
        from .loop import COL
        from .results import write_timeseries
        from .runner import run_scenario
        from .scenario import Scenario

        sc = Scenario(**job.scenario)
        setup, rows, summ = run_scenario(sc, backend="libsumo")
        for k in TABLE_COLUMNS:
            if k in summ and k not in row:
                row[k] = summ[k]
        row["mu"] = sc.mu if sc.mu is not None else sc.mu_profile
        row["loop_gain_e4"] = _loop_gain(setup)
        cs, cy, ce = COL["s_m"], COL["y_l_m"], COL["e_y_m"]
        win = _window_s(sc.duration_s)
        row["max_abs_y_l_50kmh_m"] = _max_in(rows, cs, cy, *win["50kmh"])
        row["max_abs_y_l_155kmh_m"] = _max_in(rows, cs, cy, *win["155kmh"])
        row["max_abs_e_y_155kmh_m"] = _max_in(rows, cs, ce, *win["155kmh"])
        row["max_abs_y_l_turn_m"] = _max_in(rows, cs, cy, *win["turn"])
        row["max_abs_e_y_turn_m"] = _max_in(rows, cs, ce, *win["turn"])
        derr = rows[:, COL["d_true"]] - rows[:, COL["d_hat"]]
        derr = derr[np.isfinite(derr)]
        row["rms_d_err_mps"] = float(np.sqrt(np.mean(derr**2))) if derr.size else math.nan
        row["max_abs_d_err_mps"] = float(np.max(np.abs(derr))) if derr.size else math.nan
        keep = rows[::runs_every]
        if len(rows) and (len(rows) - 1) % runs_every:
            keep = np.vstack([keep, rows[-1:]])
        write_timeseries(Path(out_dir) / "runs" / f"{job.name}.csv", keep)
    except Exception as exc:  # a broken run is a row of the table, not a crash of the reproduction
        row.update(completed=False, failure_reason=f"error: {type(exc).__name__}: {exc}".replace("\n", " "),
                   failure_time_s=math.nan)
    wall = time.perf_counter() - t0
    return job.index, row, {"run": job.name, "wall_s": wall, "worker": os.getpid()}


def write_road(out: Path, duration_s: float) -> None:
    """The reference path (lane-0 centre line) every 1 m, for the map figure."""
    from .loop import prepare
    from .scenario import Scenario
    from vehiclemodel.path import PathCol

    su = prepare(Scenario(network="paper_track", traffic=0, duration_s=duration_s))
    p = su.path
    step = max(1, int(round(1.0 / p.ds_m)))
    cols = ("s_m", "x_m", "y_m", "psi_rad", "kappa_1pm", "half_width_m")
    data = np.column_stack([p.s_m, p.col(PathCol.X_M), p.col(PathCol.Y_M), p.col(PathCol.PSI_RAD),
                            p.col(PathCol.KAPPA_1PM), p.col(PathCol.HALF_WIDTH_M)])[::step]
    atomic_write_text(out / "road.csv", csv_text(cols, data))


def reproduce(out: Path, quick: bool = False, workers: int | None = None, progress: bool = True,
              runs_every: int = 1, figures: bool = True) -> dict:
    """Run every test; write DIR/table.csv, feasibility.csv, timing.csv, road.csv, runs/, figures/, report.md."""
    import multiprocessing as mp

    from tqdm import tqdm

    out = Path(out)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    duration = QUICK_DURATION_S if quick else 90.0
    wall0 = time.perf_counter()
    feas = {t.name: check_feasibility(t, 90.0) for t in TESTS}  # the full test, also for --quick
    atomic_write_text(out / "feasibility.csv",
                      csv_text(FEAS_COLUMNS, [[feas[t.name][c] for c in FEAS_COLUMNS] for t in TESTS]))
    write_road(out, duration)
    jobs = build_jobs(duration, feas)
    order = sorted(jobs, key=lambda j: (-j.cost, j.index))
    n_workers = max(1, min(workers or os.cpu_count() or 1, len(jobs)))
    rows: dict[int, dict] = {}
    timing: dict[int, dict] = {}
    ctx = mp.get_context("spawn")
    bar = tqdm(total=len(jobs), unit="run", desc="reproduce", file=sys.stderr, disable=not progress,
               mininterval=0.5)
    try:
        with ctx.Pool(n_workers) as pool:
            for idx, row, tim in pool.imap_unordered(run_job, [(j, str(out), runs_every) for j in order]):
                rows[idx] = row
                timing[idx] = tim
                bar.set_postfix_str(row["run"][:40], refresh=False)
                bar.update(1)
    finally:
        bar.close()
    table = [[rows[j.index].get(c, math.nan) for c in TABLE_COLUMNS] for j in jobs]
    atomic_write_text(out / "table.csv", csv_text(TABLE_COLUMNS, table))
    total = time.perf_counter() - wall0
    trows = [[timing[j.index]["run"], timing[j.index]["wall_s"], timing[j.index]["worker"]] for j in jobs]
    trows.append(["TOTAL", total, n_workers])
    atomic_write_text(out / "timing.csv", csv_text(("run", "wall_s", "worker"), trows))
    res = {"table": out / "table.csv", "n_runs": len(jobs), "wall_s": total, "workers": n_workers,
           "n_failed": sum(1 for j in jobs if not rows[j.index].get("completed", False))}
    if figures:
        res.update(report(out))
    return res


def report(out: Path) -> dict:
    """Figures and report.md from DIR's CSVs only (no simulation)."""
    from . import report_figures

    out = Path(out)
    figs = report_figures.make_figures(out)
    md = write_report(out, figs)
    return {"figures": figs, "report": md}


def write_report(out: Path, figs: list[Path]) -> Path:
    """report.md from table.csv and feasibility.csv (placeholder until the claims section is written)."""
    import pandas as pd

    t = pd.read_csv(out / "table.csv")
    md = "# Paper reproduction\n\n" + t.to_string() + "\n"
    p = out / "report.md"
    atomic_write_text(p, md)
    return p
