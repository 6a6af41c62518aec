"""The installed package works without the checkout (issue 18): the wheel carries the network catalogue
(read through importlib.resources), the default job runs from an unrelated folder and writes there, and
nothing is written into the installed package."""

from __future__ import annotations

import json
import subprocess
import zipfile
from pathlib import Path

import pandas as pd
import pytest

from test_layering import module_sources

pytestmark = pytest.mark.slow  # the whole module: its tests run real studies (pytest -m "not slow" skips it)

REPO = Path(__file__).resolve().parents[1]


def _tree(folder: Path) -> set[str]:
    """Files under ``folder`` except caches (byte code and numba's cache are written next to the code)."""
    return {str(p.relative_to(folder)) for p in folder.rglob("*")
            if p.is_file() and "__pycache__" not in p.parts}


def test_wheel_ships_the_catalogue_and_every_module(wheel_env, tmp_path):
    names = set(zipfile.ZipFile(wheel_env.wheel).namelist())
    for rel in ("networks/paper_track/network.toml", "networks/paper_track/paper_track.net.xml",
                "networks/spreewaldring/network.toml", "networks/studies/traffic_density.toml",
                "networks/scenarios/example.toml"):
        assert f"sumo_bridge/{rel}" in names, rel
    assert not any(n.startswith(("results/", "tests/", "networks/")) for n in names)
    mods = sorted(module_sources())  # every module of the checkout imports from the wheel
    code = ("import importlib, sumo_bridge; from pathlib import Path\n"
            f"for m in {mods!r}: importlib.import_module(m)\n"
            "from sumo_bridge.sumo.network import NETWORKS_DIR, catalogue\n"
            "print(NETWORKS_DIR); print(Path(sumo_bridge.__file__).parent); print(','.join(catalogue()))\n")
    r = subprocess.run([str(wheel_env.python), "-c", code], cwd=tmp_path, env=wheel_env.env(),
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    nets_dir, pkg_dir, cat = r.stdout.split()
    assert Path(pkg_dir) == wheel_env.site / "sumo_bridge" and Path(nets_dir) == Path(pkg_dir) / "networks"
    from sumo_bridge.sumo.network import catalogue

    assert cat.split(",") == list(catalogue()) and {"paper_track", "spreewaldring"} <= set(cat.split(","))


def test_default_job_runs_from_the_installed_wheel_outside_the_checkout(wheel_env, tmp_path):
    """`lateral-study run` as a new user types it, from a folder of their own: writes ./lateral-study-out/run/."""
    before = _tree(wheel_env.site / "sumo_bridge")
    work = tmp_path / "my-project"
    work.mkdir()
    r = subprocess.run([str(wheel_env.bin / "lateral-study"), "run", "--quiet"], cwd=work, env=wheel_env.env(),
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "st-smc [realistic] on paper_track: completed" in r.stdout
    out = work / "lateral-study-out" / "run"
    summ = json.loads((out / "summary.json").read_text())
    assert summ["completed"] is True and summ["end_reason"] == "duration" and summ["t_end_s"] == 90.0
    assert summ["network"] == "paper_track" and summ["traffic"] == 20
    df = pd.read_csv(out / "timeseries.csv")
    assert len(df) == 9001 and df.gap_front_m.notna().any()  # 90 s at 10 ms, with traffic around
    assert (out / "lateral_error.png").stat().st_size > 10_000
    assert sorted(p.name for p in work.iterdir()) == ["lateral-study-out"]
    assert _tree(wheel_env.site / "sumo_bridge") == before, "the run wrote into the installed package"
    v = subprocess.run([str(wheel_env.bin / "lateral-study"), "--version"], cwd=work, env=wheel_env.env(),
                       capture_output=True, text=True, timeout=60)
    assert v.returncode == 0 and v.stdout.startswith("lateral-study 0.") and str(wheel_env.site) in v.stdout


def test_readme_setup_leaves_the_checkout_clean():
    """The README's `lateral-study run` from the repository root writes only to the git-ignored default
    folder (so `git status` stays clean and manifests stop recording a dirty tree)."""
    if not (REPO / ".git").exists():
        pytest.skip("not a git checkout")
    from sumo_bridge.package_data import OUT_ROOT

    for rel in (f"{OUT_ROOT}/run/summary.json", f"{OUT_ROOT}/batch/traffic_density/runs.csv",
                f"{OUT_ROOT}/reproduce/table.csv", f"{OUT_ROOT}/compare/compare.csv"):
        r = subprocess.run(["git", "-C", str(REPO), "check-ignore", "-q", rel], capture_output=True)
        assert r.returncode == 0, f"{rel} is not git-ignored"
    tracked = subprocess.run(["git", "-C", str(REPO), "ls-files", OUT_ROOT], capture_output=True, text=True)
    assert tracked.stdout == ""
    assert not [f for f in (REPO / "sumo_bridge" / "cli").glob("*.py") if "REPO_RESULTS" in f.read_text()]

