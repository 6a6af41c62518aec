"""Early stopping in `tune` changes no decision of the search: the same tuned gains, the same accepted
candidates with the same costs, fewer runs (sumo_bridge/studies/early_stop.py, docs/studies.md)."""

from __future__ import annotations

import csv
import json
import math

import pytest

from sumo_bridge.studies.tune import load_tune_spec, run_tune

pytestmark = pytest.mark.slow  # real tunes, twice

SPEC = """
[study]
name = "es"
[scenario]
network = "paper_track"
traffic = 0
duration_s = 8.0
[tune]
controllers = ["smc-sat", "lqr"]
seed = 5
maxiter = 5
popsize = 5
[[tune.measure]]
name = "fb"
metric = "rms_delta_fb_rate_radps"
budget = 0.01
[tune.bounds.smc-sat]
k_mps2 = [0.3, 100.0]
phi_mps = [0.005, 1.0]
[tune.bounds.lqr]
q_ey = [0.001, 100.0]
q_epsi = [0.01, 100.0]
[[tune.train]]
name = "a"
uncertainty = 0.15
mu = 0.9
[[tune.train]]
name = "offset"
uncertainty = 0.3
mu = 0.8
e_y0_m = 0.5
"""


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_early_stopping_keeps_every_decision_of_the_search(tmp_path):
    p = tmp_path / "spec.toml"
    p.write_text(SPEC)
    spec = load_tune_spec(p)
    full = run_tune(spec, tmp_path / "full", workers=2, progress=False, early_stop=False)
    fast = run_tune(spec, tmp_path / "fast", workers=2, progress=False, early_stop=True)
    for c in spec.controllers:
        a, b = full["results"][c], fast["results"][c]
        assert a["best"]["gains"] == b["best"]["gains"] and a["best"]["cost"] == b["best"]["cost"]
        assert a["n_evals"] == b["n_evals"] and a["de_message"] == b["de_message"]
        stopped = 0
        for ea, eb in zip(a["evals"], b["evals"]):
            assert ea["gains"] == eb["gains"]  # the same candidates, in the same order
            if eb["skipped"].startswith("stopped early"):
                stopped += 1
                assert eb["cost"] <= ea["cost"]  # a lower bound of the cost it would have had
            else:
                assert ea["cost"] == eb["cost"]
        assert stopped > 0, c
    assert (tmp_path / "full" / "fb" / "tuned.csv").read_text() == (tmp_path / "fast" / "fb" / "tuned.csv").read_text()
    n_full = sum(1 for _ in open(tmp_path / "full" / "fb" / "runs.jsonl"))
    recs = [json.loads(line)["summary"] for line in open(tmp_path / "fast" / "fb" / "runs.jsonl")]
    assert sum(1 for r in recs if r.get("end_reason") == "stopped") > 0
    assert len(recs) < n_full  # fewer runs started, and some of those cut short
    ev = _rows(tmp_path / "fast" / "fb" / "evaluations.csv")
    assert any(r["skipped"].startswith("stopped early") for r in ev)
    assert all(math.isfinite(float(r["cost"])) for r in ev)
