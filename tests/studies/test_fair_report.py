"""The fair comparison's report (third edition) on hand-made tables, and its pre-registered test set.

The tables are written by hand (no simulation): a law 20 % better than another at every budget and seed,
a law that leaves the road in one scenario, fronts that do not overlap; the report must find each, and
regenerate byte for byte.
"""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sumo_bridge.studies.fair import load_fair_spec
from sumo_bridge.studies.fair_report import HEADLINE, write_fair_report
from sumo_bridge.studies.replicates import ENDPOINT_COLS

REPO = Path(__file__).resolve().parents[2]
SPEC = REPO / "networks" / "studies" / "fair_comparison.toml"

SMALL = """
[study]
name = "hand"
description = "Hand-made tables."
[scenario]
network = "paper_track"
traffic = 0
duration_s = 5.0
[tune]
controllers = ["afsmc-dob", "asmc-dob", "stanley", "lqr"]
seeds = [1, 2, 3, 4, 5]
polish_maxfev = 10
[[tune.measure]]
name = "feedback"
metric = "rms_delta_fb_rate_radps"
budget = 0.01
budgets = [0.005, 0.01, 0.02]
[tune.bounds.afsmc-dob]
k1_mps2 = [0.1, 300.0]
[tune.bounds.asmc-dob]
k1_mps2 = [0.1, 300.0]
[tune.bounds.stanley]
k = [0.1, 30.0]
[tune.bounds.lqr]
q_ey = [0.001, 100.0]
[[tune.train]]
name = "a"
[evaluate]
proposed = "afsmc-dob"
noise = { noise_e_y_m = 0.02 }
""" + "".join(f'[[evaluate.test]]\nname = "t{k}"\nmu = {0.5 + 0.05 * k}\n' for k in range(8))

TESTS = [f"t{k}" for k in range(8)]
LAW = {  # effort factor (the test-set effort is budget x factor) and error factor of each law
    "afsmc-dob": (2.0, 0.8), "asmc-dob": (2.0, 1.0), "stanley": (2.0, 3.0), "lqr": (40.0, 1.0)}


def _folder(tmp_path: Path) -> Path:
    rng = np.random.default_rng(0)
    d = tmp_path / "fair"
    (d / "tune" / "feedback").mkdir(parents=True)
    (d / "test").mkdir()
    (tmp_path / "spec.toml").write_text(SMALL)
    eps, runs = [], []
    difficulty = np.geomspace(1e-3, 0.3, len(TESTS))  # errors span 2.5 decades
    for law, (ef, yf) in LAW.items():
        for seed in range(1, 6):
            luck = 1.0 + 0.02 * (seed - 3)  # the seeds land 4 % apart at most
            for b in (0.005, 0.01, 0.02):
                for kind in ("de", "polished"):
                    gid = f"{law}-{seed}-{b}-{kind}"
                    eps.append([law, b, seed, kind, gid, "k=1", 0.01, 0.01, b, 1.0, 0.0, 0.0, 0.1, 0, 50])
                    for k, t in enumerate(TESTS):
                        for noise in ("off", "on"):
                            y = yf * luck * difficulty[k] * (0.01 / b) * rng.lognormal(0, 0.01)
                            done = not (law == "stanley" and t == "t5" and noise == "off" and seed == 2)
                            runs.append(["feedback", law, gid, t, noise, done, "duration" if done else "left_road",
                                         math.nan if done else 3.0, 5.0 if done else 3.0,
                                         1e-6 if not done else y, y, y, y, b * ef, 0.3 * b * ef, 0.0, 0.01, 1.0])
    cols = ["measure", "controller", "gains_id", "test", "noise", "completed", "end_reason", "failure_time_s",
            "t_end_s", "rms_y_l_m", "max_abs_y_l_m", "rms_e_y_m", "max_abs_e_y_m", "rms_delta_fb_rate_radps",
            "rms_delta_rate_radps", "saturated_fraction", "rate_limited_fraction", "cmd_reversals_per_s"]
    pd.DataFrame(runs, columns=cols).to_csv(d / "test" / "outcomes.csv", index=False)
    pd.DataFrame(eps, columns=list(ENDPOINT_COLS)).to_csv(d / "tune" / "feedback" / "endpoints.csv", index=False)
    return d


@pytest.mark.slow  # scipy.stats, matplotlib and 24 bootstraps: about 3 s
def test_the_report_finds_the_planted_differences_and_regenerates(tmp_path):
    d = _folder(tmp_path)
    spec = load_fair_spec(tmp_path / "spec.toml")
    write_fair_report(spec, d)
    v = pd.read_csv(d / "verdicts.csv", keep_default_na=False, na_values=["nan"])
    fb = v[(v.section == "matched") & (v.axis == "feedback")].set_index(["a", "b"])
    row = fb.loc[("afsmc-dob", "asmc-dob")]
    assert row.verdict == "better" and row.ratio == pytest.approx(0.8, rel=0.02) and row.pairs_below_1 == 25
    assert fb.loc[("asmc-dob", "stanley")].verdict == "better"
    # lqr's test efforts are 20x the others': no overlap, no comparison at matched effort
    assert fb.loc[("afsmc-dob", "lqr")].verdict == "not comparable"
    # stanley's lane exit (seed 2, t5, noise off) is a failure of its own: counted, never in the ratio
    st = fb.loc[("afsmc-dob", "stanley")]
    assert st.failed_b >= 1 and st.failed_a == 0 and st.ratio == pytest.approx(0.8 / 3.0, rel=0.03)
    rep = (d / "report.md").read_text()
    assert HEADLINE in rep and "afsmc-dob better" in rep and "not comparable" in rep
    assert "not pre-registered" in rep  # the hand-made spec names no commit
    first = rep
    write_fair_report(spec, d)
    assert (d / "report.md").read_text() == first  # the same tables give the same report, byte for byte


def _test_set(doc: dict) -> tuple:
    ev = doc.get("evaluate", {})
    return ev.get("test"), ev.get("noise")


def test_the_test_set_is_the_one_committed_before_its_results():
    """The spec names the commit that fixed its test set; the [[evaluate.test]] tables and the noise are the
    ones committed there (nothing added after results were seen)."""
    import tomllib

    doc = tomllib.loads(SPEC.read_text())
    commit = doc["evaluate"]["test_set_commit"]
    if shutil.which("git") is None or not (REPO / ".git").exists():
        pytest.skip("not a git checkout")
    r = subprocess.run(["git", "-C", str(REPO), "show", f"{commit}:networks/studies/fair_comparison.toml"],
                       capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"commit {commit} is not in this clone ({r.stderr.strip()})")
    assert _test_set(tomllib.loads(r.stdout)) == _test_set(doc)


def test_the_test_set_is_broad():
    spec = load_fair_spec(SPEC)
    roads = {o.get("network", "paper_track") for _n, o in spec.tests}
    assert len(spec.tests) >= 16 and len(roads) >= 6
    from sumo_bridge.sumo.network import catalogue

    cat = catalogue()
    assert all(r in cat for r in roads)
    assert any(cat[r].kind == "catalogue-osm" for r in roads)  # an OpenStreetMap import among them
    assert not {n for n, _ in spec.tests} & {n for n, _ in spec.tune.train}


def headline_block(report_text: str) -> list[str]:
    """The bullet lines of a report's "## Headline" section ([] if it has none)."""
    lines = report_text.splitlines()
    if HEADLINE not in lines:
        return []
    i = lines.index(HEADLINE) + 1
    out = []
    for ln in lines[i:]:
        if ln.startswith("## "):
            break
        if ln.strip():
            out.append(ln)
    return out


def test_the_readme_repeats_the_committed_reports_headline():
    """The README's comparison section holds the committed report's headline verbatim, between its markers
    (both empty while results/fair_comparison predates the third edition)."""
    readme = (REPO / "README.md").read_text().splitlines()
    start = next(i for i, ln in enumerate(readme) if ln.startswith("<!-- fair-comparison headline"))
    end = next(i for i, ln in enumerate(readme) if ln.startswith("<!-- end of the fair-comparison headline"))
    block = [ln for ln in readme[start + 1:end] if ln.strip()]
    report = REPO / "results" / "fair_comparison" / "report.md"
    assert block == headline_block(report.read_text())
