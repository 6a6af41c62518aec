"""numba's file cache keyed on the sources (``vehiclemodel.jitcache``) and the on-disk switch kernel
(``sumo_bridge.sim.kernel_cache``): a stale entry is never used, and the generated kernel computes what
the per-process closure kernel computes."""

from __future__ import annotations

import ast
import dataclasses
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vehiclemodel import jitcache as lateral_cache
from controllers import registry
from sumo_bridge.runner import prepare
from sumo_bridge.sim import kernel, kernel_cache
from sumo_bridge.sim.loop import NullBackend, run_episode
from sumo_bridge.sim.scenario import Scenario
from vehiclemodel.path import PathCol, circle_path

REPO = Path(__file__).resolve().parents[2]

# A compiled law that reads a layout (Obs) from *another* file (controllers/base.py): numba's own check
# looks at stanley.py only.
_PROBE = """
import json, sys
import numpy as np
from controllers.base import N_DIAG, N_NOM, N_OBS, Obs
from controllers import stanley
obs = np.zeros(N_OBS)
obs[Obs.E_Y_M] = 0.3
obs[Obs.E_PSI_RAD] = 0.02
obs[Obs.VX_MPS] = 15.0
nom = np.full(N_NOM, 1.3)
gains = np.array([2.5, 1.0, 0.0])
cmd = stanley.stanley_step(obs, nom, gains, np.zeros(1), np.zeros(N_DIAG))
st = stanley.stanley_step.stats
print(json.dumps({"cmd": cmd, "hits": sum(st.cache_hits.values()), "misses": sum(st.cache_misses.values())}))
"""


def _probe(src: Path, env_extra: dict) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "LATERAL_STUDY_"))}
    env.update(PYTHONPATH=str(src), **env_extra)
    r = subprocess.run([sys.executable, "-c", _PROBE], cwd=src, env=env, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def _copy_controllers(dst: Path) -> Path:
    shutil.copytree(REPO / "controllers", dst / "controllers", ignore=shutil.ignore_patterns("__pycache__"))
    (dst / "vehiclemodel").mkdir()
    for f in ("__init__.py", "jitcache.py"):  # controllers' cache configuration, without the plant numerics
        shutil.copy(REPO / "vehiclemodel" / f, dst / "vehiclemodel" / f)
    return dst


def _swap_obs_members(src: Path) -> None:
    """E_Y_M <-> E_PSI_RAD in controllers/base.py: a layout change outside stanley.py."""
    base = src / "controllers" / "base.py"
    text = base.read_text()
    assert "    E_Y_M = 2" in text and "    E_PSI_RAD = 3" in text
    base.write_text(text.replace("    E_Y_M = 2", "    E_Y_M = 3").replace("    E_PSI_RAD = 3", "    E_PSI_RAD = 2"))


@pytest.mark.slow
def test_a_layout_edit_in_another_file_never_loads_the_stale_entry(tmp_path):
    src = _copy_controllers(tmp_path / "src")
    cache = {"LATERAL_STUDY_CACHE_DIR": str(tmp_path / "cache")}
    first = _probe(src, cache)
    assert first["misses"] == 1  # compiled into the empty cache
    assert _probe(src, cache) == {**first, "hits": 1, "misses": 0}  # a fresh process loads it
    _swap_obs_members(src)
    after = _probe(src, cache)
    assert after["hits"] == 0 and after["misses"] == 1  # recompiled, in a new key directory
    assert after["cmd"] == pytest.approx(first["cmd"], rel=0, abs=0)  # same inputs by name: same command
    assert len(list((tmp_path / "cache" / "numba").iterdir())) == 2


@pytest.mark.slow
def test_without_the_source_key_numba_would_load_the_stale_entry(tmp_path):
    """The hazard the key removes (the control for the test above): the same edit with numba's plain
    cache directory loads the old machine code, which reads e_psi where e_y now is."""
    src = _copy_controllers(tmp_path / "src")
    for init in (src / "controllers" / "__init__.py", src / "vehiclemodel" / "__init__.py"):
        init.write_text(init.read_text().replace("_jitcache.configure_numba()", "pass"))
    plain = {"NUMBA_CACHE_DIR": str(tmp_path / "plain")}
    first = _probe(src, plain)
    _swap_obs_members(src)
    stale = _probe(src, plain)
    assert stale["hits"] == 1 and stale["misses"] == 0
    assert stale["cmd"] != pytest.approx(first["cmd"], rel=1e-6)


def test_the_key_follows_every_source_file_and_nothing_else(tmp_path):
    for r in lateral_cache.JIT_ROOTS:
        shutil.copytree(REPO / r, tmp_path / r, ignore=shutil.ignore_patterns("__pycache__"))
    k0 = lateral_cache.source_key(base=tmp_path)
    (tmp_path / "sumo_bridge" / "sim" / "results.py").write_text(
        (tmp_path / "sumo_bridge" / "sim" / "results.py").read_text() + "\n# edit\n")
    k1 = lateral_cache.source_key(base=tmp_path)
    assert k1 != k0
    (tmp_path / "README.md").write_text("not code")  # outside the roots
    (tmp_path / "vehiclemodel" / "__pycache__").mkdir(exist_ok=True)
    (tmp_path / "vehiclemodel" / "__pycache__" / "x.py").write_text("junk")
    assert lateral_cache.source_key(base=tmp_path) == k1
    assert lateral_cache.source_key(base=tmp_path, extra=("numba", "0.0")) != k1


def test_every_module_with_compiled_code_is_under_the_keyed_roots():
    """A module outside lateral_cache.JIT_ROOTS that used numba would be cached without the key."""
    keyed = {f.resolve() for f in lateral_cache.source_files()}
    for pkg in ("sumo_bridge", "controllers", "vehiclemodel"):
        for f in (REPO / pkg).rglob("*.py"):
            tree = ast.parse(f.read_text())
            uses = any(isinstance(n, (ast.Import, ast.ImportFrom)) and
                       any((getattr(n, "module", None) or a.name).split(".")[0] == "numba" for a in n.names)
                       for n in ast.walk(tree))
            if uses:
                assert f.resolve() in keyed, f"{f.relative_to(REPO)} uses numba outside {lateral_cache.JIT_ROOTS}"


def test_our_compiled_functions_cache_in_the_keyed_directory():
    from controllers import stanley
    from vehiclemodel import dynamics

    d = lateral_cache.numba_cache_dir()
    assert d is not None and d.name == lateral_cache.numba_key()
    for disp in (stanley.stanley_step, dynamics.rk4_step, kernel.record_row):
        assert Path(disp._cache._cache_path).is_relative_to(d)
    rk = kernel_cache.registry_kernel()
    assert rk.path is not None and rk.path.is_relative_to(d)
    assert Path(rk.dispatcher._cache._cache_path).is_relative_to(d)


def test_an_unwritable_cache_dir_means_no_disk_cache(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("a file where the cache folder would go")  # unwritable for root too
    monkeypatch.setenv("LATERAL_STUDY_CACHE_DIR", str(blocker / "sub"))
    monkeypatch.setattr(lateral_cache, "_state", {})
    assert lateral_cache.user_cache_dir() is None
    assert lateral_cache.numba_cache_dir() is None


def test_unwritable_default_falls_back_to_the_temp_dir(tmp_path, monkeypatch):
    monkeypatch.delenv("LATERAL_STUDY_CACHE_DIR", raising=False)
    blocker = tmp_path / "file"
    blocker.write_text("a file where the cache folder would go")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    monkeypatch.setattr(lateral_cache, "_state", {})
    got = lateral_cache.user_cache_dir()
    assert got is not None and got.parent == Path(__import__("tempfile").gettempdir())


def test_the_generated_module_lists_every_registered_law_once():
    text = kernel_cache.kernel_source()
    names = [n for n, _s in kernel_cache.law_table()]
    assert names == list(registry.CONTROLLERS)
    for i, name in enumerate(names):
        assert text.count(f"as _law_{i}  # {name};") == 1
        assert f"if law == {i}:" in text
    assert "ctrl_step" not in text.split("def advance(law,")[1]


@pytest.mark.parametrize("controller, config", [("st-smc", "realistic"), ("afsmc-dob", "paper"),
                                                ("pure-pursuit", "realistic")])
@pytest.mark.slow
def test_the_switch_kernel_gives_the_closure_kernels_rows(controller, config):
    """Byte-identical time series from the on-disk switch kernel and the per-process closure kernel."""
    sc = Scenario(controller=controller, config=config, traffic=0, duration_s=0.3, tyre="dugoff")
    setup = prepare(sc, path=circle_path(60.0, 300.0).with_column(PathCol.VREF_MPS, 14.0))
    rows_switch, s_switch = run_episode(setup, NullBackend())
    step = setup.spec.step
    assert isinstance(kernel_cache.make_advance(step).owner, kernel_cache.RegistryKernel)
    # the same law through the closure kernel: a spec whose step the registry does not know
    alias = dataclasses.replace(setup.spec, step=_rewrap(step))
    assert kernel_cache.make_advance(alias.step).owner is None
    rows_closure, s_closure = run_episode(dataclasses.replace(setup, spec=alias), NullBackend())
    assert np.array_equal(rows_switch, rows_closure, equal_nan=True)
    assert {k: v for k, v in s_switch.as_dict().items() if "wall" not in k} == \
        {k: v for k, v in s_closure.as_dict().items() if "wall" not in k}


def _rewrap(step):
    """A distinct dispatcher of the same law (not the registry's object)."""
    from numba import njit

    return njit(cache=False, error_model="numpy")(step.py_func)
