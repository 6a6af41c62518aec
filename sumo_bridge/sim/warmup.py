"""``lateral-study warmup``: compile every compiled function a run uses, once, into numba's file cache.

The simulation kernel (all controller laws in one, :mod:`.kernel_cache`), each law's memory set-up, the
row writer and the path helpers, by running a few control periods of every law in both configurations
offline on an analytic circle, and the reference-path builder on a short polyline. Afterwards a run in
any process of this code version compiles nothing (the cache is keyed on the sources, so an edit of the
code needs a new warm-up, or the first run does it). Idempotent: on a warm cache it only loads, in well
under a second.
"""

from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

from controllers.registry import CONTROLLERS
from vehiclemodel.path import PathCol, circle_path
from vehiclemodel.smoother import build_path

from .kernel_cache import registry_kernel
from .loop import NullBackend, run_episode
from .scenario import CONFIGS, Scenario
from .setup import Road, prepare


def warm_up(progress: Callable[[str], None] = print) -> dict:
    """Compile (or load) everything; returns {stage: seconds} and ``total_s``. ``progress`` gets a line
    per stage."""
    from vehiclemodel import jitcache as lateral_cache

    from . import kernel_cache

    t_all = time.perf_counter()
    out: dict = {}
    progress(f"numba cache: {lateral_cache.numba_cache_dir() or 'none (no writable cache folder)'}")
    road = Road.offline(circle_path(80.0, 120.0).with_column(PathCol.VREF_MPS, 12.0))
    rk = registry_kernel()
    cold = rk.marker is None or not rk.marker.exists()
    t0 = time.perf_counter()
    said = kernel_cache.notice
    kernel_cache.notice = lambda msg: None  # this command prints its own lines
    try:
        for i, name in enumerate(CONTROLLERS):
            for config in CONFIGS:
                sc = Scenario(controller=name, config=config, traffic=0, duration_s=0.02)
                run_episode(prepare(sc, road), NullBackend())
            if i == 0:
                out["kernel_s"] = time.perf_counter() - t0
                progress(f"  simulation kernel, {len(rk.names)} controller laws: "
                         f"{'compiled' if cold else 'loaded'} in {out['kernel_s']:.1f} s")
        out["laws_s"] = time.perf_counter() - t0 - out["kernel_s"]
        progress(f"  every law in {', '.join(CONFIGS)} (memory set-up, row writer): {out['laws_s']:.1f} s")
    finally:
        kernel_cache.notice = said
    t1 = time.perf_counter()
    a = np.linspace(0.0, 0.5 * math.pi, 40)
    xy = np.c_[60.0 * np.sin(a), 60.0 * (1.0 - np.cos(a))]
    path = build_path(np.vstack([np.c_[np.linspace(-30.0, -1.0, 10), np.zeros(10)], xy]), tol_m=0.05)
    path.project(10.0, 1.0)
    out["path_builder_s"] = time.perf_counter() - t1
    progress(f"  reference-path builder: {out['path_builder_s']:.1f} s")
    out["total_s"] = time.perf_counter() - t_all
    progress(f"warm-up done in {out['total_s']:.1f} s")
    return out


__all__ = ["warm_up"]
