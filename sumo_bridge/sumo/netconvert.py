"""Running the eclipse-sumo wheel's netconvert (the paper track's build, the OSM import)."""

from __future__ import annotations

import subprocess
from pathlib import Path


def netconvert_binary() -> str:
    """Path of the wheel's netconvert (sumolib finds it without SUMO_HOME)."""
    import sumolib

    return sumolib.checkBinary("netconvert")


def run_netconvert(args: list[str], cwd: Path | None = None, timeout_s: float = 600.0) -> subprocess.CompletedProcess:
    """``netconvert ARGS`` in ``cwd``; output captured as text. Raises OSError / TimeoutExpired."""
    return subprocess.run([netconvert_binary(), *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout_s, check=False)
