"""Closed loop on the full plant (kernel + NullBackend, no SUMO): every law, both configurations."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from controllers.registry import CONTROLLERS
from sumo_bridge.runner import prepare
from sumo_bridge.sim.loop import NullBackend, run_episode
from sumo_bridge.sim.results import TIMESERIES_COLUMNS
from sumo_bridge.sim.scenario import Scenario
from vehiclemodel.path import PathCol, circle_path

COL = {c: i for i, c in enumerate(TIMESERIES_COLUMNS)}
PAPER_LAWS = ["smc", "smc-sat", "st-smc", "asmc-dob", "afsmc-dob"]


def _circle(v_mps=20.0, radius_m=200.0, length_m=1500.0):
    return circle_path(radius_m, length_m).with_column(PathCol.VREF_MPS, v_mps)


@pytest.mark.parametrize("law", PAPER_LAWS)
@pytest.mark.parametrize("config, duration_s, bound_y_l_m", [("paper", 1.5, 2e-3), ("realistic", 12.0, 5e-3)])
def test_constant_curvature_nominal_plant_bounded_error(law, config, duration_s, bound_y_l_m):
    """Nominal plant (no uncertainty), linear tyre, R = 200 m at 20 m/s (a_y = 2 m/s^2), 0.3 m initial
    offset: the look-ahead error settles below the bound after the transient, the CG error stays
    within a few cm (it is L_s beta in a steady turn, errata E5)."""
    sc = Scenario(controller=law, config=config, duration_s=duration_s, traffic=0, tyre="linear",
                  e_y0_m=0.3 if config == "realistic" else 0.05)
    setup = prepare(sc, path=_circle())
    rows, summ = run_episode(setup, NullBackend())
    assert summ.completed, summ
    t = rows[:, COL["t_s"]]
    late = t > duration_s * 0.6
    assert np.all(np.isfinite(rows[:, COL["y_l_m"]]))
    assert np.max(np.abs(rows[late, COL["y_l_m"]])) < bound_y_l_m
    assert np.max(np.abs(rows[late, COL["e_y_m"]])) < 0.05
    assert abs(rows[0, COL["e_y_m"]] - sc.e_y0_m) < 1e-12


def test_every_registered_law_runs_in_both_configs():
    for name in CONTROLLERS:
        for config in ("paper", "realistic"):
            sc = Scenario(controller=name, config=config, duration_s=0.2, traffic=0)
            _, summ = run_episode(prepare(sc, path=_circle()), NullBackend())
            assert summ.completed, (name, config, summ)


_PLAIN = r"""
import json, sys
import numpy as np
from sumo_bridge.runner import prepare
from sumo_bridge.sim.loop import NullBackend, run_episode
from sumo_bridge.sim.scenario import Scenario
sc = Scenario(**json.loads(sys.argv[1]))
rows, summ = run_episode(prepare(sc), NullBackend())
np.save(sys.argv[2], rows)
"""


@pytest.mark.slow
def test_compiled_and_plain_python_agree_on_a_full_90s_run(tmp_path):
    """The same 90 s run on the paper track (realistic configuration, 1 kHz, 10 RK4 sub-steps) with the
    kernel compiled and interpreted (NUMBA_DISABLE_JIT=1): the time series agree to floating-point
    tolerance."""
    kw = {"controller": "st-smc", "config": "realistic", "duration_s": 90.0, "traffic": 0}
    out = {}
    for mode in ("jit", "plain"):
        env = dict(os.environ)
        if mode == "plain":
            env["NUMBA_DISABLE_JIT"] = "1"
        f = tmp_path / f"{mode}.npy"
        subprocess.run([sys.executable, "-c", _PLAIN, json.dumps(kw), str(f)], check=True, env=env,
                       timeout=900)
        out[mode] = np.load(f)
    a, b = out["jit"], out["plain"]
    assert a.shape == b.shape and a.shape[0] == 9001
    for c in ("s_m", "e_y_m", "e_psi_rad", "vy_mps", "r_radps", "delta_rad", "x_m", "y_m"):
        np.testing.assert_allclose(a[:, COL[c]], b[:, COL[c]], rtol=1e-9, atol=1e-9, err_msg=c)
    assert np.max(np.abs(a[:, COL["e_y_m"]])) > 1e-3  # the run did something
