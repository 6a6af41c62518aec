"""``lateral-study reproduce --quick``: the paper's tests end to end (shortened runs, real SUMO)."""

import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from sumo_bridge.paper import specs as R
from sumo_bridge.sim.scenario import Scenario

pytestmark = pytest.mark.slow  # the whole module: its tests run real studies (pytest -m "not slow" skips it)


@pytest.fixture(scope="module")
def quick_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    proc = subprocess.run([sys.executable, "-m", "sumo_bridge.cli", "reproduce", "--quick", "--quiet",
                           "--workers", "2", "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return out


def _expected_rows(feas: pd.DataFrame) -> list[tuple]:
    rows = []
    for t in R.TESTS:
        variants = feas.set_index("test").loc[t.name, "variants"].split(";")
        if t.name == "1":
            variants.append(f"kappa-{R.KAPPA_CHECK:g}")  # the errata's curvature-scaled check (offline)
        for variant in variants:
            for config in R.CONFIG_ORDER:
                rows += [(t.name, variant, config, e.label) for e in t.entries]
    return rows


def test_table_shape_and_keys(quick_dir):
    table = pd.read_csv(quick_dir / "table.csv", dtype={"test": str}, keep_default_na=False, na_values=["nan"])
    feas = pd.read_csv(quick_dir / "feasibility.csv", dtype={"test": str})
    assert tuple(table.columns) == R.TABLE_COLUMNS
    got = list(table[["test", "variant", "config", "controller"]].itertuples(index=False, name=None))
    assert got == _expected_rows(feas)
    # infeasible tests run twice (as stated and feasible); mu = 0.1 and 0.4 are infeasible as stated
    f = feas.set_index("test")
    for name in ("1b", "2", "3"):
        assert not f.loc[name, "feasible_as_stated"]
        assert f.loc[name, "variants"] == "as-stated;feasible"
        # the feasible variant caps the speed at sqrt(0.8 mu g / |kappa|)
        assert f.loc[name, "max_v2_kappa_feasible_mps2"] <= 0.8 * f.loc[name, "mu_g_there_mps2"] + 1e-6
    assert "wall_s" not in table.columns  # wall time lives in timing.csv (the table is deterministic)
    assert (quick_dir / "timing.csv").exists()


def test_every_run_completed_or_says_why(quick_dir):
    table = pd.read_csv(quick_dir / "table.csv", dtype={"test": str}, keep_default_na=False, na_values=["nan"])
    for _, r in table.iterrows():
        done = str(r["completed"]).lower() == "true"
        assert done or (r["failure_reason"] and r["failure_time_s"] == r["failure_time_s"]), r.to_dict()
        assert not str(r["failure_reason"]).startswith("error:"), r["failure_reason"]
        assert (quick_dir / "runs" / f"{r['run']}.csv").exists()
    assert (quick_dir / "report.md").read_text().strip()
    assert list((quick_dir / "figures").glob("lateral_*.png"))


def test_friction_profile_is_in_the_lanes_and_the_plant():
    from sumo_bridge.runner import prepare
    from vehiclemodel.path import PathCol

    su = prepare(Scenario(network="paper_track", traffic=0, mu_profile="paper-cos", duration_s=90.0))
    fr = su.road.lane_friction
    assert 0.8 - 1e-9 <= min(fr.values()) and max(fr.values()) <= 1.0 + 1e-9
    mu = su.path.col(PathCol.MU)
    lanes = [su.lane_ids[i] for i in su.lane_idx]
    assert all(abs(m - fr[lid]) < 1e-12 for m, lid in zip(mu, lanes))  # the plant sees the lanes' values
    with pytest.raises(Exception):
        Scenario(mu_profile="paper-cos", mu=0.5)


def test_quick_report_is_a_smoke_run_without_verdicts(quick_dir):
    rep = (quick_dir / "report.md").read_text()
    assert "Smoke run" in rep and "verdict" not in rep.lower()
    assert (quick_dir / "sensitivity.csv").exists()  # the literal-gain sensitivity runs too


REPO = Path(__file__).resolve().parents[2]


def _strip_cost(text: str) -> str:
    return "\n".join(line for line in text.splitlines() if "wall" not in line)


COMMITTED = REPO / "results" / "paper_reproduction"


@pytest.mark.xfail("the paper says (verbatim)" not in (COMMITTED / "report.md").read_text()
                   or "- Tyres (the table" not in (COMMITTED / "report.md").read_text(), strict=True,
                   reason="results/paper_reproduction/report.md predates the claims' verbatim quotes, claim 2's "
                          "corrected reading, the third edition's claim 21 and the line on each figure's tyre: the lead regenerates it "
                          "(reproduce --report-only, after the fair comparison)")
def test_committed_reproduction_regenerates_from_its_files(tmp_path):
    """`reproduce --report-only` on a copy of the committed folder (its figures and report removed) redraws
    every figure byte-identical and the same report (the cost lines aside): what the figures need is
    committed, and the report is computed from the tables only."""
    src = REPO / "results" / "paper_reproduction"
    dst = tmp_path / "paper_reproduction"
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("figures", "report.md"))
    fair = REPO / "results" / "fair_comparison"
    args = ["--fair", str(fair)] if (fair / "verdicts.csv").exists() else []
    r = subprocess.run([sys.executable, "-m", "sumo_bridge.cli", "reproduce", "--report-only", "--out", str(dst),
                        *args], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert _strip_cost((dst / "report.md").read_text()) == _strip_cost((src / "report.md").read_text())
    committed = sorted(p.name for p in (src / "figures").glob("*.png"))
    assert committed == sorted(p.name for p in (dst / "figures").glob("*.png"))
    for name in committed:
        assert (dst / "figures" / name).read_bytes() == (src / "figures" / name).read_bytes(), name
