"""Start-up: a second ``lateral-study run`` in a fresh process compiles nothing (numba's compile
counters: every compiled function of the run is a cache hit), and ``warmup`` compiles it all ahead."""

from __future__ import annotations

import pytest
import json
import subprocess
import sys

_RUN_AND_COUNT = """
import gc, json, sys
from sumo_bridge.cli import main
rc = main(["run", "--duration", "1", "--traffic", "0", "--no-plot", "--quiet", "--out", sys.argv[1]])
from numba.core.caching import NullCache
from numba.core.dispatcher import Dispatcher
hits = misses = 0
uncached = []
for d in gc.get_objects():
    if isinstance(d, Dispatcher):
        st = d.stats
        hits += sum(st.cache_hits.values())
        misses += sum(st.cache_misses.values())
        if isinstance(d._cache, NullCache) and d.overloads:
            uncached.append(d.py_func.__qualname__)
print(json.dumps({"rc": rc, "hits": hits, "misses": misses, "uncached_compiled": uncached}))
"""


def _run(tmp_path, name):
    r = subprocess.run([sys.executable, "-c", _RUN_AND_COUNT, str(tmp_path / name)], capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1]), r.stderr


@pytest.mark.slow
def test_a_second_run_in_a_fresh_process_compiles_nothing(tmp_path):
    first, _ = _run(tmp_path, "a")  # compiles what is not cached yet (nothing, once the cache is warm)
    assert first["rc"] == 0
    second, err = _run(tmp_path, "b")
    assert second["rc"] == 0
    assert second["misses"] == 0, second  # nothing compiled from scratch ...
    assert second["uncached_compiled"] == [], second  # ... not even outside the file cache
    assert second["hits"] >= 5  # the kernel, the row writer, the path helpers: loaded from the cache
    assert "compiling the simulation kernel" not in err


@pytest.mark.slow
def test_warmup_on_a_warm_cache_only_loads(tmp_path):
    _run(tmp_path, "a")
    r = subprocess.run([sys.executable, "-m", "sumo_bridge.cli", "warmup"], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    from controllers.registry import CONTROLLERS

    from controllers import external

    n_laws = len(CONTROLLERS) + 1  # every registered law and the step API's (its command from Python)
    assert external.SPEC.name not in CONTROLLERS
    assert f"simulation kernel, {n_laws} controller laws: loaded" in r.stdout, r.stdout
    assert "warm-up done" in r.stdout
