"""Figures (11)-(13) of ``lateral-study bench``: where a study's user waits, today's way against the old.

11. the offline 90 s realistic run, whole call (``runner.run_scenario(..., backend="none")``: set-up, run,
    summary; warm caches, this process) of st-smc, afsmc-dob and lqr, with the plant step of the
    configuration against the old one (RK4 at 0.1 ms for every state, ``plant_substeps = 10``,
    ``plant_integrator = "rk4"``) and the per-step loop (``LATERAL_STUDY_LOOP=per-step``); in core-seconds
    (``time.process_time``, so the shared machine's load moves it less) and simulated seconds per
    core-second. Goal: at least 3x for every law;
12. tuning throughput: ``lateral-study tune`` of afsmc-dob on the fair spec's training set (the feedback
    measure) with 2 workers, the whole command: candidates per minute, and worker time per training run
    (the command's CPU time, workers included, over the runs it started). Now: the spec's whole search
    (early stopping on); before: its first generation (the initial population and one generation of
    trials: the same candidates) with the old plant step, the per-step loop and ``--no-early-stop``.
    Goal: at least 4x;
13. the fair comparison from scratch (``lateral-study fair``), estimated: its tuning's candidates (the
    spec's ``(maxiter + 1) x popsize x gains`` per law, seed and budget, the most differential evolution
    evaluates, plus the polish) at (12)'s rate scaled by each law's own run cost (:func:`law_costs`: the
    MPC's run costs several times afsmc-dob's), plus the test, Monte Carlo and ablation runs at each law's
    cost on 2 workers. Goal: <= 90 min. Also printed: 100,000 runs of 90 s at (12)'s worker time per run.
"""

from __future__ import annotations

import dataclasses
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

from .errors import UserError

LAWS_11 = ("st-smc", "afsmc-dob", "lqr")
OLD_STEP = {"plant_substeps": 10, "plant_integrator": "rk4"}
"""The plant step before it was chosen for accuracy (RK4 at 0.1 ms for every state)."""

GOALS = {
    "offline_speedup": (">=", 3.0, "(11) offline 90 s realistic run, old / new core-seconds (slowest law)"),
    "tuning_speedup": (">=", 4.0, "(12) tuning candidates per minute, new / old, 2 workers"),
    "fair_from_scratch_min": ("<=", 90.0, "(13) fair comparison from scratch, estimated [min]"),
}


def _per_step(on: bool):
    """``LATERAL_STUDY_LOOP=per-step`` while ``on`` (the old loop), as a context manager."""
    import contextlib

    from .sim.loop import LOOP_ENV

    @contextlib.contextmanager
    def ctx():
        old = os.environ.get(LOOP_ENV)
        if on:
            os.environ[LOOP_ENV] = "per-step"
        try:
            yield
        finally:
            if on:
                if old is None:
                    os.environ.pop(LOOP_ENV, None)
                else:
                    os.environ[LOOP_ENV] = old
    return ctx()


def offline_call_s(sc, old: bool) -> tuple[float, float]:
    """(core-seconds, wall seconds) of one whole offline call of ``sc`` (the old plant step and loop if
    ``old``). The LQR's gain-schedule memo is emptied first: a single call builds its schedule."""
    from controllers import lqr

    from .runner import run_scenario

    if old:
        sc = dataclasses.replace(sc, **OLD_STEP)
    lqr._TABLES.clear()
    with _per_step(old):
        c0, t0 = time.process_time(), time.perf_counter()
        run_scenario(sc, backend="none")
        return time.process_time() - c0, time.perf_counter() - t0


def offline_figures(repeats: int, duration_s: float) -> dict:
    """(11): per law, the medians of interleaved repeats (after one untimed call of each)."""
    from .sim.scenario import Scenario

    out = {}
    for law in LAWS_11:
        sc = Scenario(network="paper_track", controller=law, traffic=0, duration_s=duration_s)
        offline_call_s(sc, False), offline_call_s(sc, True)
        new, old = [], []
        for _ in range(repeats):
            new.append(offline_call_s(sc, False))
            old.append(offline_call_s(sc, True))
        cn, co = statistics.median(c for c, _w in new), statistics.median(c for c, _w in old)
        out[law] = {"new_cpu_s": cn, "old_cpu_s": co, "new_wall_s": statistics.median(w for _c, w in new),
                    "old_wall_s": statistics.median(w for _c, w in old), "speedup": co / cn,
                    "sim_s_per_core_s_new": duration_s / cn, "sim_s_per_core_s_old": duration_s / co}
    return out


def _spec_text(old: bool, maxiter: int, duration_s: float | None = None) -> str:
    """The shipped fair spec as one search: one seed, one budget, no polish, with ``maxiter`` (and, ``old``,
    the old plant step in its ``[scenario]``; ``duration_s``: shorter runs, for ``--quick``)."""
    import re

    from .package_data import studies_dir

    text = (studies_dir() / "fair_comparison.toml").read_text()
    text, n = re.subn(r"(?m)^maxiter = \d+", f"maxiter = {maxiter}", text)
    if duration_s is not None:
        text, m = re.subn(r"(?m)^duration_s = [0-9.]+", f"duration_s = {float(duration_s)!r}", text, count=1)
        n = n if m == 1 else 0
    if n != 1:
        raise UserError("bench: fair_comparison.toml has no single 'maxiter = N' (or [scenario] duration_s) line")
    # one differential evolution of the law (the spec's first seed, its reference budget, no polish): the
    # throughput of one search, which the replicated tuning repeats per seed and budget ((13) counts them)
    text = re.sub(r"(?m)^seeds = \[(\d+)[^\]]*\]", r"seeds = [\1]", text)
    text = re.sub(r"(?m)^budgets = \[[^\]]*\]\n", "", text)
    text = re.sub(r"(?m)^polish_maxfev = \d+", "polish_maxfev = 0", text)
    if old:
        text = text.replace("[scenario]\n", "[scenario]\nplant_substeps = 10\nplant_integrator = \"rk4\"\n", 1)
    return text


def tune_figure(work: Path, old: bool, maxiter: int, env_of, law: str = "afsmc-dob", workers: int = 2,
                duration_s: float | None = None) -> dict:
    """(12): one timed ``lateral-study tune`` command (``old``: the old plant step, per-step loop, no early
    stop); candidates, runs started, runs stopped early, wall and CPU (the command and its workers).
    ``env_of(**extra)``: the subprocess environment (this checkout on the path)."""
    tag = "old" if old else "new"
    spec = work / f"bench_tune_{tag}.toml"
    spec.write_text(_spec_text(old, maxiter, duration_s))
    out = work / f"bench_tune_{tag}"
    import shutil

    shutil.rmtree(out, ignore_errors=True)  # a repeat starts afresh
    cmd = [sys.executable, "-m", "sumo_bridge.cli", "tune", str(spec), "--controllers", law, "--measure",
           "feedback", "--workers", str(workers), "--quiet", "--out", str(out)] + (["--no-early-stop"] if old else [])
    env = env_of(**({"LATERAL_STUDY_LOOP": "per-step"} if old else {}))
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=work, capture_output=True, text=True, env=env, timeout=7200)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode != 0:
        raise UserError(f"bench: tune failed: {(r.stderr.strip().splitlines() or ['?'])[-1]}")
    import csv
    import json

    with open(out / "feedback" / "evaluations.csv", newline="") as fh:
        evals = list(csv.DictReader(fh))
    runs = [json.loads(line)["summary"] for line in open(out / "feedback" / "runs.jsonl")]
    cpu = (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime)
    return {"candidates": len(evals), "stopped_candidates": sum(1 for e in evals if e["skipped"].startswith("stopped")),
            "runs": len(runs), "runs_cut_short": sum(1 for s in runs if s.get("end_reason") == "stopped"),
            "wall_s": wall, "cpu_s": cpu, "per_min": len(evals) / wall * 60.0, "cpu_per_run_s": cpu / max(len(runs), 1)}


def fair_run_counts() -> dict:
    """The shipped fair spec's sizes (third edition: replicated tunings). Tuning candidates: per law, seed
    and budget the most differential evolution evaluates, (maxiter + 1) x popsize x gains, plus the
    Nelder-Mead polish's ``polish_maxfev``; end points: a DE and a polished one per law, seed and budget.
    Batch runs: every end point on every test without and with noise, the Monte Carlo draws per law and
    Monte Carlo ablation for each seed at the reference budget, each ablation variant per seed on the tests
    (and its own scenarios). ``per_law``: the same per controller that runs them (an ablation variant
    counts for the law it runs)."""
    from .package_data import studies_dir
    from .sim.scenario import read_toml

    doc, _ = read_toml(studies_dir() / "fair_comparison.toml", "fair spec")
    t = doc["tune"]
    laws = t["controllers"]
    seeds = len(t.get("seeds", [t.get("seed", 0)]))
    budgets = sum(len(m.get("budgets", [m["budget"]])) for m in t["measure"])
    polish = int(t.get("polish_maxfev", 0))
    tests = len(doc["evaluate"]["test"]) * 2
    n_mc = doc["monte_carlo"]["n"]
    abl = doc.get("ablation", [])
    abl = abl if isinstance(abl, list) else []
    per_law = {}
    for c in laws:
        cands = seeds * budgets * ((t["maxiter"] + 1) * t["popsize"] * len(t["bounds"][c]) + polish)
        endpoints = seeds * budgets * (2 if polish else 1)
        per_law[c] = {"tune_candidates": cands, "batch_runs": endpoints * tests + n_mc * seeds}
    for a in abl:
        law = a.get("controller", "")
        row = per_law.setdefault(law, {"tune_candidates": 0, "batch_runs": 0})
        row["batch_runs"] += seeds * (tests + len(a.get("scenario", [])) + (n_mc if a.get("monte_carlo") else 0))
    return {"tune_candidates": sum(r["tune_candidates"] for r in per_law.values()),
            "train_runs_per_candidate": len(t["train"]),
            "batch_runs": sum(r["batch_runs"] for r in per_law.values()), "per_law": per_law}


def law_costs(duration_s: float, laws) -> dict:
    """Each law's core-seconds for one whole offline call of the fair spec's first training scenario
    (``duration_s``, realistic, warm; the median of three): what (13) prices each law's runs at, relative
    to afsmc-dob, whose tuning (12) measures."""
    from .sim.scenario import Scenario

    out = {}
    for law in laws:
        sc = Scenario(network="paper_track", controller=law, traffic=0, duration_s=duration_s, uncertainty=0.15,
                      mu_profile="paper-cos", start_state="steady")
        offline_call_s(sc, False)
        out[law] = statistics.median(offline_call_s(sc, False)[0] for _ in range(3))
    return out


def _check(name: str, value: float) -> dict:
    op, bound, what = GOALS[name]
    met = value <= bound if op == "<=" else value >= bound
    return {"goal": name, "what": what, "value": value, "op": op, "bound": bound, "met": bool(met)}


def study_figures(b, work: Path, env_of) -> None:
    """(11)-(13) into the bench ``b`` (:class:`sumo_bridge.bench._Bench`); ``env_of``: see :func:`tune_figure`."""
    res, say = b.res, b.progress
    f11 = offline_figures(b.reps, b.dur)
    res["11_offline"] = f11
    for law, f in f11.items():
        say(f"(11) offline {b.dur:g} s realistic, whole call, {law:9s}: {f['new_cpu_s']:.3f} core-s "
            f"({f['sim_s_per_core_s_new']:.0f} sim s per core-s) against the old step {f['old_cpu_s']:.3f} core-s "
            f"({f['sim_s_per_core_s_old']:.0f}): {f['speedup']:.1f}x  [wall {f['new_wall_s']:.3f} / {f['old_wall_s']:.3f} s]")
    slowest = min(f["speedup"] for f in f11.values())
    if not b.quick:
        b.goals.append(_check("offline_speedup", slowest))
    new_it, old_it = (1, 1) if b.quick else (None, 1)
    dur = b.dur if b.quick else None
    from .sim.scenario import read_toml
    from .package_data import studies_dir

    if new_it is None:
        new_it = read_toml(studies_dir() / "fair_comparison.toml", "fair spec")[0]["tune"]["maxiter"]
    reps = b.r2
    news = [tune_figure(work, False, new_it, env_of, duration_s=dur) for _ in range(reps)]
    olds = [tune_figure(work, True, old_it, env_of, duration_s=dur) for _ in range(reps)]
    new = dict(news[0], per_min=statistics.median(x["per_min"] for x in news),
               cpu_per_run_s=statistics.median(x["cpu_per_run_s"] for x in news))
    old = dict(olds[0], per_min=statistics.median(x["per_min"] for x in olds),
               cpu_per_run_s=statistics.median(x["cpu_per_run_s"] for x in olds))
    res["12_tuning"] = {"new": new, "old": old, "new_runs": news, "old_runs": olds, "speedup": new["per_min"] / old["per_min"]}
    say(f"(12) tune afsmc-dob, fair training set, 2 workers: {new['per_min']:.0f} candidates/min ({new['candidates']} "
        f"candidates, {new['stopped_candidates']} stopped early; {new['runs']} runs, {new['runs_cut_short']} cut short; "
        f"{new['cpu_per_run_s']:.3f} core-s per run) against the old {old['per_min']:.0f}/min ({old['candidates']} "
        f"candidates, {old['cpu_per_run_s']:.3f} core-s per run): {new['per_min'] / old['per_min']:.1f}x")
    if not b.quick:
        b.goals.append(_check("tuning_speedup", new["per_min"] / old["per_min"]))
    counts = fair_run_counts()
    costs = law_costs(b.dur, counts["per_law"])
    ref = costs["afsmc-dob"]
    # each law's candidates at (12)'s afsmc-dob rate scaled by its own run's cost; its batch runs at its
    # own cost on 2 workers (early stopping, which (12) includes, is assumed to save as much for every law)
    tune_min = sum(r["tune_candidates"] / new["per_min"] * costs[law] / ref for law, r in counts["per_law"].items())
    batch_min = sum(r["batch_runs"] * costs[law] for law, r in counts["per_law"].items()) / 2 / 60.0
    res["13_fair"] = {**counts, "law_cost_s": costs, "tune_min": tune_min, "batch_min": batch_min,
                      "total_min": tune_min + batch_min, "runs_100k_min": 1e5 * new["cpu_per_run_s"] / 2 / 60.0}
    dear = max(costs, key=costs.get)
    say(f"(13) fair comparison from scratch, estimated: {counts['tune_candidates']} tuning candidates = {tune_min:.1f} min "
        f"+ {counts['batch_runs']} test/Monte Carlo/ablation runs = {batch_min:.1f} min: {tune_min + batch_min:.1f} min "
        f"(each law's runs at its own cost: a {b.dur:g} s run {ref:.3f} core-s for afsmc-dob, {costs[dear]:.3f} for "
        f"{dear}); 100,000 runs of {b.dur:g} s at {new['cpu_per_run_s']:.3f} core-s on 2 workers: "
        f"{res['13_fair']['runs_100k_min']:.0f} min")
    if not b.quick:
        b.goals.append(_check("fair_from_scratch_min", tune_min + batch_min))


__all__ = ["study_figures", "offline_figures", "tune_figure", "fair_run_counts", "law_costs", "GOALS"]
