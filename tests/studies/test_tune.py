"""Equal-effort tuning (lateral-study tune) and the fair-comparison pipeline on short scenarios."""

from __future__ import annotations

import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from sumo_bridge.runner import RunTask, execute_task
from sumo_bridge.sim.scenario import scenario_from_mapping
from sumo_bridge.studies.tune import KEEP, candidate_cost, load_tune_spec, most_candidates, run_tune, train_scenarios

pytestmark = pytest.mark.slow  # the whole module: its tests run real studies (pytest -m "not slow" skips it)

REPO = Path(__file__).resolve().parents[2]

SPEC = """
[study]
name = "t"
[scenario]
network = "paper_track"
traffic = 0
duration_s = {dur}
[tune]
controllers = {ctrls}
seed = 3
maxiter = {maxiter}
popsize = {popsize}
[[tune.measure]]
name = "fb"
metric = "rms_delta_fb_rate_radps"
budget = {budget}
[tune.bounds.smc-sat]
k_mps2 = [0.3, 100.0]
phi_mps = [0.005, 1.0]
[tune.bounds.stanley]
k = [0.1, 30.0]
[[tune.train]]
name = "a"
uncertainty = 0.15
mu = 0.9
{extra}
"""


def _spec(tmp_path, name="spec.toml", dur=12.0, ctrls='["smc-sat"]', maxiter=8, popsize=6, budget=0.01, extra=""):
    p = tmp_path / name
    p.write_text(SPEC.format(dur=dur, ctrls=ctrls, maxiter=maxiter, popsize=popsize, budget=budget, extra=extra))
    return p


def _grid_cost(spec, k, phi):
    m = spec.measures[0]
    scs = train_scenarios(spec, m, "smc-sat", {"k_mps2": k, "phi_mps": phi})
    summ = []
    for sc in scs:
        res = execute_task(RunTask("g", sc, sumo="auto", rows=False))
        summ.append({key: res.summary[key] for key in KEEP})
    return candidate_cost(spec, m, summ, math.nan)["cost"]


def test_two_gain_tune_reaches_the_grid_optimum(tmp_path, capsys):
    """smc-sat (k, phi) on 12 s of the paper track (the first turn) under a binding effort budget: the
    tuner ends within 10 % of the best of a 12 x 12 log grid, at the budget (the grid's best uses 87 % of
    it; effort grows with k/phi, the error falls with it). The budget, 0.006 rad/s, is below the effort of
    the unconstrained grid optimum (0.0074 rad/s at k = 100, phi = 0.056), so it binds."""
    spec = load_tune_spec(_spec(tmp_path, budget=0.006))
    grid = [(k, phi, _grid_cost(spec, k, phi)) for k in np.geomspace(0.3, 100.0, 12)
            for phi in np.geomspace(0.005, 1.0, 12)]
    best_grid = min(c for _k, _p, c in grid)
    res = run_tune(spec, tmp_path / "out", workers=2, progress=True)
    bar = capsys.readouterr().err.replace("\r", "\n").strip().splitlines()[-1]
    best = res["results"]["smc-sat"]["best"]
    assert best["cost"] <= 1.1 * best_grid, (best, best_grid)
    budget = spec.measures[0].budget
    assert 0.8 * budget <= best["effort"] <= 1.01 * budget  # more gain would help: the budget binds
    assert (tmp_path / "out" / "fb" / "gains" / "smc-sat.toml").is_file()
    with open(tmp_path / "out" / "fb" / "evaluations.csv") as fh:  # the progress bar's total bounds the search
        n = sum(1 for _ in fh) - 1
    total = most_candidates(spec, spec.measures[0], ("smc-sat",))
    assert 0 < n <= total and f" {n}/{total} " in bar, bar  # and the bar counts the evaluations, no more
    sc_file = tmp_path / "out" / "fb" / "gains" / "smc-sat.toml"
    r = subprocess.run([sys.executable, "-m", "sumo_bridge.cli", "run", "--scenario", str(sc_file), "--traffic", "0",
                        "--duration", "2", "--out", str(tmp_path / "run"), "--quiet", "--no-plot"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr  # run --scenario accepts the tuned gains file
    assert "smc-sat" in r.stdout


def test_the_most_candidates_of_the_shipped_fair_spec_are_the_benchs_count():
    """The tune bar's total (studies/tune.most_candidates) and bench (13)'s count (bench_studies.
    fair_run_counts), computed apart, agree on the shipped spec: 5 seeds x 3 budgets x, per law,
    (maxiter + 1) x popsize x gains + the polish."""
    from sumo_bridge.bench_studies import fair_run_counts
    from sumo_bridge.package_data import studies_dir

    spec = load_tune_spec(studies_dir() / "fair_comparison.toml")
    m = spec.measure(None)
    assert most_candidates(spec, m, spec.controllers) == fair_run_counts()["tune_candidates"]
    n_gains = len(spec.bounds["afsmc-dob"])
    assert most_candidates(spec, m, ("afsmc-dob",)) == 5 * 3 * ((spec.maxiter + 1) * spec.popsize * n_gains
                                                                + spec.polish_maxfev)


def _tune_cli(spec, out, *extra):
    return subprocess.Popen([sys.executable, "-m", "sumo_bridge.cli", "tune", str(spec), "--out", str(out),
                             "--workers", "2", "--quiet", *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def test_a_resumed_tune_equals_an_uninterrupted_one(tmp_path):
    spec = _spec(tmp_path, dur=6.0, ctrls='["smc-sat", "stanley"]', maxiter=3, popsize=3)
    full = _tune_cli(spec, tmp_path / "full")
    assert full.wait(timeout=300) == 0, full.stderr.read()
    p = _tune_cli(spec, tmp_path / "cut")
    journal = tmp_path / "cut" / "fb" / "runs.jsonl"
    t0 = time.monotonic()
    while time.monotonic() - t0 < 200:
        if journal.exists() and journal.read_text().count("\n") >= 12:
            break
        time.sleep(0.05)
    os.kill(p.pid, signal.SIGKILL)  # as a crash or the OOM killer would: no clean-up
    p.wait(timeout=30)
    assert not (tmp_path / "cut" / "fb" / "gains" / "stanley.toml").exists()  # it was cut before the end
    again = _tune_cli(spec, tmp_path / "cut")
    assert again.wait(timeout=300) != 0  # the folder holds a tune: refused without --resume
    resumed = _tune_cli(spec, tmp_path / "cut", "--resume")
    assert resumed.wait(timeout=300) == 0, resumed.stderr.read()
    for f in ("evaluations.csv", "tuned.csv", "gains/smc-sat.toml", "gains/stanley.toml"):
        assert (tmp_path / "cut" / "fb" / f).read_bytes() == (tmp_path / "full" / "fb" / f).read_bytes(), f


def test_tune_with_traffic_runs_through_sumo(tmp_path):
    """A training scenario with traffic runs co-simulated (libsumo), not offline."""
    spec = load_tune_spec(_spec(tmp_path, dur=3.0, ctrls='["stanley"]', maxiter=1, popsize=2, budget=0.5,
                                extra="traffic = 2"))
    res = run_tune(spec, tmp_path / "out", workers=1, progress=False)
    best = res["results"]["stanley"]["best"]
    assert best["n_failed"] == 0 and best["effort"] < 0.5
    sc = scenario_from_mapping({**spec.base, **spec.train[0][1], "controller": "stanley"})
    assert sc.traffic == 2  # so execute_task used libsumo for it (backend_for: traffic > 0)
    tuned = (tmp_path / "out" / "fb" / "tuned.csv").read_text()
    assert tuned.endswith(",false\n")  # the offline_runs column says the training runs were not offline
    import json

    drifts = [json.loads(line)["summary"]["max_sumo_drift_m"]
              for line in (tmp_path / "out" / "fb" / "runs.jsonl").read_text().splitlines()]
    assert drifts and all(0.0 <= d < 0.01 for d in drifts)  # SUMO ran (offline runs have no drift: NaN)


def test_bad_tune_specs_are_one_line(tmp_path):
    bad = {
        "budget = 0.01": "budget = -1",
        'controllers = ["smc-sat"]': 'controllers = ["nope"]',
        "k_mps2 = [0.3, 100.0]": "k_mps2 = [100.0, 0.3]",
        "phi_mps = [0.005, 1.0]": "phi = [0.005, 1.0]",
    }
    for old, new in bad.items():
        p = _spec(tmp_path)
        p.write_text(p.read_text().replace(old, new))
        r = subprocess.run([sys.executable, "-m", "sumo_bridge.cli", "tune", str(p), "--out", str(tmp_path / "o")],
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and r.stderr.startswith("error: ") and "Traceback" not in r.stderr, (new, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1


QUICK = """
[study]
name = "quick"
description = "A shortened fair comparison."
[scenario]
network = "paper_track"
traffic = 0
duration_s = 4.0
[tune]
controllers = ["afsmc-dob", "asmc-dob", "mpc"]
seeds = [1, 2, 3]
maxiter = 1
popsize = 1
polish_maxfev = 6
reference = "lqr"
[[tune.measure]]
name = "feedback"
metric = "rms_delta_fb_rate_radps"
budget = 0.015
budgets = [0.0075, 0.015]
[tune.bounds.afsmc-dob]
k1_mps2 = [0.1, 300.0]
alpha = [0.1, 100.0]
[tune.bounds.asmc-dob]
k1_mps2 = [0.1, 300.0]
alpha = [0.1, 100.0]
[tune.bounds.mpc]
q_yl = [1.0, 10000.0]
r_delta = [0.01, 100.0]
[[tune.train]]
name = "a"
uncertainty = 0.15
[[tune.train]]
name = "b"
uncertainty = 0.3
e_y0_m = 0.3
[evaluate]
proposed = "afsmc-dob"
noise = { noise_e_y_m = 0.02 }
[[evaluate.test]]
name = "t1"
mu = 0.5
[[evaluate.test]]
name = "t2"
network = "bremen_ramp"
[monte_carlo]
n = 2
seed = 7
[monte_carlo.sample]
mu = { uniform = [0.5, 1.0] }
[[ablation]]
name = "afsmc-dob"
controller = "afsmc-dob"
monte_carlo = true
[[ablation]]
name = "afsmc-dob, fuzzy off (asmc-dob with its gains)"
controller = "asmc-dob"
gains_from = "afsmc-dob"
monte_carlo = true
"""


def _fair(spec, out, *extra):
    return subprocess.run([sys.executable, "-m", "sumo_bridge.cli", "fair", str(spec), "--out", str(out),
                           "--workers", "2", "--quiet", *extra], capture_output=True, text=True, timeout=1200)


def test_fair_pipeline_quick_and_resumable_by_stage(tmp_path):
    """The whole pipeline on a shortened spec: every end point (3 laws, the MPC among them, x 2 budgets x 3
    seeds, DE and polished) on the test set, the reference budget's seeds on the draws and in the ablations, the report;
    a stage run again with --resume reruns nothing and rewrites the same tables."""
    import pandas as pd

    spec = tmp_path / "quick.toml"
    spec.write_text(QUICK)
    r = _fair(spec, tmp_path / "f")
    assert r.returncode == 0, r.stderr[-2000:]
    ep = pd.read_csv(tmp_path / "f" / "tune" / "feedback" / "endpoints.csv")
    assert len(ep) == 3 * 2 * 3 * 2 and set(ep.kind) == {"de", "polished"} and "mpc" in set(ep.controller)
    assert (ep[ep.kind == "polished"].cost.to_numpy() <= ep[ep.kind == "de"].cost.to_numpy()).all()
    test = pd.read_csv(tmp_path / "f" / "test" / "outcomes.csv")
    assert set(test.gains_id) == set(ep.gains_id) and len(test) == 2 * 2 * ep.gains_id.nunique()
    mc = pd.read_csv(tmp_path / "f" / "monte_carlo" / "outcomes.csv")
    assert len(mc) == 3 * 3 * 2  # laws x seeds x draws
    mpc_ids = set(ep[ep.controller == "mpc"].gains_id)  # every MPC end point on the test set, like the others
    assert mpc_ids and set(test[test.controller == "mpc"].gains_id) == mpc_ids
    abl = pd.read_csv(tmp_path / "f" / "ablations" / "outcomes.csv")
    assert set(abl.tune_seed) == {1, 2, 3} and sorted(abl[abl.test.str.startswith("mc-draw-")].test.unique()) == [
        "mc-draw-000", "mc-draw-001"]
    rep = (tmp_path / "f" / "report.md").read_text()
    assert "## Headline" in rep and "matched test-set effort" in rep and "tuning luck" in rep
    v = pd.read_csv(tmp_path / "f" / "verdicts.csv")
    assert set(v.section) == {"matched", "monte_carlo"} and set(v.axis) >= {"feedback", "noisy"}
    before = {p: (tmp_path / "f" / p).read_bytes() for p in ("test/outcomes.csv", "report.md", "verdicts.csv")}
    (tmp_path / "f" / "report.md").unlink()
    again = _fair(spec, tmp_path / "f", "--resume", "--stages", "test,report")
    assert again.returncode == 0, again.stderr[-2000:]
    assert "test: 0 of" not in again.stdout and "recorded" in again.stdout
    for p, b in before.items():
        assert (tmp_path / "f" / p).read_bytes() == b, p
    man = __import__("json").loads((tmp_path / "f" / "test" / "manifest.json").read_text())
    assert man["sessions"][-1]["to_run"] == 0  # the resumed stage had nothing left to run


COMMITTED = REPO / "results" / "fair_comparison"


@pytest.mark.xfail(not (COMMITTED / "verdicts.csv").exists(), strict=True,
                   reason="results/fair_comparison still holds the second edition: it needs regenerating with the "
                          "third edition's pipeline (the lead runs it from scratch)")
def test_committed_fair_comparison_regenerates_from_its_files(tmp_path):
    """results/fair_comparison/report.md and verdicts.csv are redrawn, byte for byte, from the committed tables
    alone (end points, outcomes; the git-ignored run records, batch tables and tune journals left out)."""
    dst = tmp_path / "fair_comparison"
    shutil.copytree(COMMITTED, dst, ignore=shutil.ignore_patterns("runs", "runs.jsonl", "runs.csv", "report.md",
                                                                  "verdicts.csv", "figures"))
    r = subprocess.run([sys.executable, "-m", "sumo_bridge.cli", "fair",
                        str(REPO / "networks" / "studies" / "fair_comparison.toml"), "--out", str(dst),
                        "--stages", "report", "--quiet"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    for f in ("report.md", "verdicts.csv"):
        assert (dst / f).read_text() == (COMMITTED / f).read_text(), f
    assert sorted(p.name for p in (dst / "figures").iterdir()) == sorted(p.name for p in (COMMITTED / "figures").iterdir())
