"""The project installed from its wheel into a fresh virtual environment, away from the checkout.

``build(tmp)`` copies the package sources to ``tmp/src`` (so the build leaves nothing in the checkout),
builds the wheel there with the test environment's setuptools (``pip wheel --no-build-isolation``: no
download), makes a venv without pip, installs the wheel into it with this environment's pip
(``--no-deps``) and points it at this environment's site-packages for the dependencies (a ``.pth`` line:
the path only, so the editable install's import hook there is not loaded, and ``sumo_bridge`` can only
come from the wheel). SUMO, numba, pandas, dask... are reused, not downloaded again.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SOURCES = ("pyproject.toml", "README.md", "sumo_bridge", "controllers", "vehiclemodel", "networks", "docs")


@dataclass(frozen=True)
class WheelEnv:
    root: Path  # the venv
    wheel: Path
    python: Path
    bin: Path
    site: Path  # the venv's own site-packages (where the wheel went)

    def env(self, **extra) -> dict:
        """An environment for the venv's programs: no PYTHONPATH (nothing from the checkout)."""
        e = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
        e["PATH"] = str(self.bin) + os.pathsep + e.get("PATH", "")
        e.update(extra)
        return e


def build(tmp: Path) -> WheelEnv:
    tmp = Path(tmp)
    src = tmp / "src"
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc", "*.egg-info", "build", "dist")
    for name in SOURCES:
        p = REPO / name
        if p.is_dir():
            shutil.copytree(p, src / name, ignore=ignore)
        else:
            src.mkdir(parents=True, exist_ok=True)
            shutil.copy2(p, src / name)
    dist = tmp / "dist"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                    "--no-index", "-w", str(dist), str(src)], check=True, capture_output=True, text=True,
                   timeout=300)
    wheel = next(dist.glob("lateral_study-*.whl"))
    root = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(root)], check=True, timeout=120)
    python = root / "bin" / "python"
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps",
                    "--no-index", str(wheel)], check=True, capture_output=True, text=True, timeout=300)
    site = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               check=True, capture_output=True, text=True).stdout.strip())
    here = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (site / "_lateral_study_test_deps.pth").write_text("\n".join(sorted(here)) + "\n")
    return WheelEnv(root, wheel, python, root / "bin", site)
