"""The registry: a law is one module plus one line in ``controllers/registry.py``, and the reproduction
names its own laws (a new law leaves ``reproduce`` and its committed results alone)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from controllers import registry
from sumo_bridge.paper import specs as R

REPO = Path(__file__).resolve().parents[2]

LAW_GENERIC_TESTS = (
    "tests/laws/test_controllers_laws.py::test_gain_layouts_of_every_law",
    "tests/laws/test_controllers_laws.py::test_registry_has_the_five_laws",
    "tests/laws/test_registry.py::test_every_module_registers_its_laws_once",
    "tests/laws/test_registry.py::test_the_reproduction_names_its_laws",
    "tests/cli/test_everyday.py::test_controllers_lists_every_law_with_its_gains",
    "tests/sim/test_closed_loop.py::test_every_registered_law_runs_in_both_configs",
    "tests/sim/test_properties.py::test_control_law_output_finite_for_finite_observations",
    "tests/sim/test_properties.py::test_kernel_never_applies_more_than_delta_max",
    "tests/sim/test_jit_cache.py::test_the_generated_module_lists_every_registered_law_once",
    "tests/test_docstrings.py",
)
"""The tests that run over every registered law (the suite's law-generic tests)."""

THROWAWAY_LAW = '''\
"""A throwaway proportional law for the registry test: steer against the look-ahead error.

    y_L   = e_y + L_s sin(e_psi)                                   look-ahead error [m]
    delta = -k_p y_L + atan(L kappa)                               [rad]
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from .base import ControllerSpec, Nom, Obs, gain_index


@dataclass(frozen=True, slots=True)
class ThrowawayGains:
    """One gain."""

    k_p_radpm: float = 0.05  # proportional gain k_p on y_L [rad/m]


G = gain_index(ThrowawayGains)


@njit(cache=True, error_model="numpy")
def throwaway_step(obs, nom, gains, mem, diag):
    """delta = -k_p y_L + atan(L kappa) [rad], y_L = e_y + L_s sin(e_psi) [m]."""
    y_l = obs[Obs.E_Y_M] + nom[Nom.LOOKAHEAD_M] * math.sin(obs[Obs.E_PSI_RAD])
    return -gains[G.K_P_RADPM] * y_l + math.atan((nom[Nom.LF_M] + nom[Nom.LR_M]) * obs[Obs.KAPPA_1PM])


SPEC = ControllerSpec(name="throwaway", summary="a proportional law on y_L (registry test)", step=throwaway_step,
                      gains={"realistic": ThrowawayGains()}, in_paper=False)
'''


def test_every_module_registers_its_laws_once():
    names = [s.name for m in registry.LAW_MODULES for s in registry.specs_of(
        __import__(f"controllers.{m}", fromlist=["_"]))]
    assert names == list(registry.CONTROLLERS)  # the registry is exactly its modules' laws, in order
    assert len(set(names)) == len(names)


def test_the_reproduction_names_its_laws():
    """Every law of the reproduction is named in its spec and registered; the baselines are the spec's
    list, not the registry's laws outside the paper."""
    used = {e.controller for t in R.TESTS for e in t.entries}
    assert used <= set(registry.CONTROLLERS)
    assert all(not registry.get(n).in_paper for n in R.BASELINE_LAWS)
    assert [e.controller for e in R.BASELINES] == list(R.BASELINE_LAWS)
    assert "throwaway" not in used


@pytest.mark.slow
def test_a_new_law_is_one_file_and_one_registry_line(tmp_path):
    """A copy of the checkout with one new law module and its one registry line passes the law-generic
    tests, and the reproduction does not run the new law."""
    copy = tmp_path / "checkout"
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", ".venv", "results", "lateral-study-out")
    for part in ("controllers", "vehiclemodel", "sumo_bridge", "networks", "tests", "pyproject.toml"):
        src = REPO / part
        (shutil.copytree(src, copy / part, ignore=ignore) if src.is_dir() else shutil.copy(src, copy / part))
    (copy / "controllers" / "throwaway.py").write_text(THROWAWAY_LAW)
    reg = copy / "controllers" / "registry.py"
    text = reg.read_text()
    last = text[text.index("LAW_MODULES"):].index("\n)")  # the tuple's end: the new line goes last
    at = text.index("LAW_MODULES") + last
    reg.write_text(text[:at] + '\n    "throwaway",' + text[at:])
    (copy / "tests" / "test_copy_is_used.py").write_text(textwrap.dedent(f"""\
        from pathlib import Path
        import controllers, sumo_bridge
        from controllers.registry import CONTROLLERS

        def test_the_copy_is_imported():
            assert Path(controllers.__file__).parent == Path({str(copy / "controllers")!r})
            assert Path(sumo_bridge.__file__).parent == Path({str(copy / "sumo_bridge")!r})
            assert list(CONTROLLERS)[-1] == "throwaway"
        """))
    env = {**os.environ, "PYTHONPATH": str(copy), "LATERAL_STUDY_CACHE_DIR": str(tmp_path / "cache")}
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-x",
                        "tests/test_copy_is_used.py", *LAW_GENERIC_TESTS], cwd=copy, env=env,
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert " passed" in r.stdout and "failed" not in r.stdout
