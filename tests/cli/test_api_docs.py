"""The Python API as documented (issue 18): the examples of docs/api.md and of the README's "Python API"
section run as written, from an empty folder, against real SUMO."""

from __future__ import annotations

import pytest
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pandas as pd

REPO = Path(__file__).resolve().parents[2]


def _blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```\n", text, re.S)


def _run(code: str, cwd: Path) -> subprocess.CompletedProcess:
    (cwd / "example.py").write_text(code)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run([sys.executable, "example.py"], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=600)


@pytest.mark.slow
def test_docs_api_example_runs_as_written(tmp_path):
    blocks = _blocks((REPO / "docs" / "api.md").read_text())
    assert len(blocks) == 1
    r = _run(blocks[0], tmp_path)
    assert r.returncode == 0, r.stderr
    assert "afsmc-dob: completed=True end_reason=duration" in r.stdout
    from controllers.registry import get

    st = get("st-smc").gains["realistic"]  # the override, the other gains the realistic defaults
    assert (f"st-smc gains: {{'c_1ps': 3.0, 'alpha1': {st.alpha1!r}, 'alpha2': {st.alpha2!r}, "
            f"'anti_windup': {st.anti_windup!r}}}") in r.stdout
    scen = json.loads((tmp_path / "runs" / "st-soft" / "scenario.json").read_text())
    assert scen["vehicle"] == {"mass_kg": 1600.0} and scen["gains"] == {"c_1ps": 3.0}
    df = pd.read_csv(tmp_path / "runs" / "sweep" / "runs.csv")
    assert list(df.name) == ["st-smc_mass_kg=1421_seed=0", "st-smc_mass_kg=1700_seed=0",
                             "stanley_mass_kg=1421_seed=0", "stanley_mass_kg=1700_seed=0"]
    assert df.completed.all() and list(df["vehicle.mass_kg"]) == [1421.0, 1700.0, 1421.0, 1700.0]
    for name in df.name:  # the table printed by the example is runs.csv's
        assert name in r.stdout


@pytest.mark.slow
def test_readme_api_example_runs_as_written(tmp_path):
    readme = (REPO / "README.md").read_text()
    section = readme.split("\n## Python API\n", 1)[1].split("\n## ", 1)[0]
    blocks = _blocks(section)
    assert blocks, "the README's Python API section has no example"
    r = _run("\n".join(blocks), tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("stanley: completed")


@pytest.mark.slow
def test_step_api_example_runs_as_written(tmp_path):
    """docs/step_api.md: the proportional controller through reset()/step() and as a callback."""
    blocks = _blocks((REPO / "docs" / "step_api.md").read_text())
    assert len(blocks) == 1
    assert len([ln for ln in blocks[0].splitlines() if ln.strip() and not ln.lstrip().startswith("#")]) <= 16
    r = _run(blocks[0], tmp_path)
    assert r.returncode == 0, r.stderr
    assert "python:p-control: completed=True" in r.stdout and "callback: completed=True" in r.stdout
    run = tmp_path / "runs" / "p"
    assert {"timeseries.csv", "summary.json", "scenario.json", "sumo.log"} <= {p.name for p in run.iterdir()}
    df = pd.read_csv(run / "timeseries.csv")
    assert len(df) == 1001 and df.n_vehicles.iloc[1:].max() == 11 and df.e_y_m.abs().iloc[300:500].max() < 0.05
