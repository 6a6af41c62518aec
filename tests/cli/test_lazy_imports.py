"""Start-up: matplotlib, pandas and scipy load only in the commands that need them (scipy: where a reference
path is built, or the LQR solves its Riccati equation).

numba itself imports the ``scipy`` package (36 ms) and, at its first compile or cache load, probes
``scipy.linalg``'s BLAS; nothing of ours imports scipy on the run path (the LQR's Riccati solve and the
path smoothing import it where they run)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

_SNIPPET = """
import contextlib, io, json, sys
from sumo_bridge.cli import main
with contextlib.redirect_stdout(io.StringIO()):
    rc = main(sys.argv[1:])
print(json.dumps({"rc": rc, "modules": sorted(sys.modules)}))
"""

# what numba loads of scipy by itself: the package and, at its first compile/cache load, scipy.linalg
NUMBAS_SCIPY = ("scipy._", "scipy.version", "scipy.linalg", "scipy.__config__")


def _modules(args, tmp_path):
    r = subprocess.run([sys.executable, "-c", _SNIPPET, *args], capture_output=True, text=True, timeout=300,
                       cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["rc"] == 0
    return set(out["modules"])


@pytest.mark.parametrize("args", [
    ["run", "--backend", "none", "--duration", "0.2", "--no-plot", "--quiet", "--out", "{tmp}/run"],
    ["run", "--controller", "lqr", "--backend", "none", "--duration", "0.2", "--no-plot", "--quiet",
     "--out", "{tmp}/run_lqr"],
    ["batch", "--dry-run", str(REPO / "networks" / "studies" / "traffic_density.toml")],
    ["networks", "list"],
])
@pytest.mark.slow
def test_no_plotting_or_dataframes_or_our_scipy_at_start_up(args, tmp_path):
    """(After one run of the command: its reference path is then cached; building one imports scipy.)"""
    _modules([a.format(tmp=tmp_path / "first") for a in args], tmp_path)
    mods = _modules([a.format(tmp=tmp_path) for a in args], tmp_path)
    assert not {m for m in mods if m.split(".")[0] in ("matplotlib", "pandas")}
    ours = {m for m in mods if m.startswith("scipy.") and not m.startswith(NUMBAS_SCIPY)}
    if "lqr" not in args:
        assert not ours, ours  # e.g. scipy.interpolate or scipy.sparse would come from path smoothing
    if args[0] == "run":
        assert "tqdm" not in mods  # --quiet: no progress bar


@pytest.mark.slow
def test_the_plot_loads_matplotlib_when_asked(tmp_path):
    mods = _modules(["run", "--backend", "none", "--duration", "0.2", "--quiet", "--out", str(tmp_path / "p")],
                    tmp_path)
    assert "matplotlib" in mods and (tmp_path / "p" / "lateral_error.png").is_file()
