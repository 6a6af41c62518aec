"""The step API (issue 27): a controller written in Python runs in the one co-simulation loop and gives the
built-in law's time series when it is that law; reset()/step(), a callback, results in the run schema, the
Gymnasium environment."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from sumo_bridge.env import OBS_FIELDS, Env, Observation
from sumo_bridge.sim.results import TIMESERIES_COLUMNS


def stanley_in_python(vehicle, k: float = 2.5, k_soft: float = 1.0):
    """controllers/stanley.py's law (its default gains), written in Python on the named observation."""
    wheelbase = vehicle.lf_m + vehicle.lr_m

    def law(obs: Observation) -> float:
        e_fa = obs.e_y_m + vehicle.lf_m * math.sin(obs.e_psi_rad)
        v = max(obs.vx_mps, 0.0)
        return -obs.e_psi_rad - math.atan(k * e_fa / (k_soft + v)) + math.atan(wheelbase * obs.kappa_1pm)

    return law


def _max_diff(a: pd.DataFrame, b: pd.DataFrame, cols) -> dict:
    """The largest difference per column (NaN in both counts as equal; NaN in one only as inf)."""
    out = {}
    for c in cols:
        x, y = a[c].to_numpy(float), b[c].to_numpy(float)
        both = np.isnan(x) & np.isnan(y)
        d = np.abs(x - y)
        d[both] = 0.0
        d[np.isnan(d)] = np.inf
        out[c] = float(d.max()) if len(d) else 0.0
    return out


SCEN = dict(controller="stanley", duration_s=4.0, traffic=0, e_y0_m=0.3)


@pytest.mark.slow
def test_python_stanley_gives_the_built_in_stanleys_time_series_offline():
    from sumo_bridge import run

    ref = run(**SCEN, backend="none", plot=False)
    env = Env(**SCEN, backend="none", name="stanley-py", plot=False)
    res = env.run(stanley_in_python(env.vehicle))
    assert res.completed and res.summary["controller"] == "python:stanley-py"
    a, b = ref.timeseries, res.timeseries
    assert len(a) == len(b) == 401
    model_cols = [c for c in TIMESERIES_COLUMNS if c not in ("sigma",)]  # sigma: Stanley's e_fa diagnostic
    diff = _max_diff(a, b, model_cols)
    assert max(diff.values()) <= 1e-6, diff
    assert diff["e_y_m"] == 0.0 and diff["delta_rad"] == 0.0  # the same arithmetic: the same bits
    for m in ("rms_e_y_m", "max_abs_e_y_m", "rms_delta_rate_radps", "cmd_reversals_per_s", "mean_cmd_p2p_rad"):
        assert res.summary[m] == pytest.approx(ref.summary[m], rel=1e-12, abs=1e-15), m


def test_the_observation_is_what_a_compiled_law_sees_with_noise_and_delay():
    """Sensor noise (its seeded draws) and a 3-period measurement delay: the Python Stanley still gives the
    compiled Stanley's time series (the stage sees the kernel's measurement)."""
    from sumo_bridge import run

    kw = dict(SCEN, noise_e_y_m=0.02, noise_e_psi_rad=0.002, delay_periods=3, seed=7)
    ref = run(**kw, backend="none", plot=False)
    env = Env(**kw, backend="none", plot=False)
    res = env.run(stanley_in_python(env.vehicle))
    diff = _max_diff(ref.timeseries, res.timeseries, ["e_y_m", "e_psi_rad", "delta_rad", "delta_cmd_rad", "x_m"])
    assert max(diff.values()) <= 1e-6, diff


@pytest.mark.slow
def test_python_stanley_gives_the_built_in_stanleys_time_series_with_sumo_and_traffic():
    from sumo_bridge import run

    kw = dict(SCEN, traffic=10, duration_s=6.0, seed=3)
    ref = run(**kw, plot=False)
    env = Env(**kw, plot=False)
    res = env.run(stanley_in_python(env.vehicle))
    assert res.summary["sumo_coupled"] and ref.summary["sumo_coupled"]
    cols = ["e_y_m", "delta_rad", "x_m", "y_m", "vx_mps", "sumo_x_m", "sumo_y_m", "leader_gap_m", "n_vehicles"]
    diff = _max_diff(ref.timeseries, res.timeseries, cols)
    assert max(diff.values()) <= 1e-6, diff
    assert res.timeseries.n_vehicles.iloc[1:].min() == 11


def test_reset_and_step_at_a_coarser_action_period_writes_a_run_folder(tmp_path):
    """A proportional controller asked every 10 ms (a SUMO step), through reset()/step(): it completes, the
    observation's fields are named as the time-series columns, and the folder is a run folder."""
    env = Env(duration_s=3.0, traffic=0, e_y0_m=0.3, backend="none", action_period_s=0.01, name="p",
              out=tmp_path / "p", plot=False)
    obs = env.reset()
    assert isinstance(obs, Observation) and obs.t_s == 0.0 and obs.e_y_m == pytest.approx(0.3)
    assert set(OBS_FIELDS) - {"y_l_m", "ax_mps2", "dkappa_ds_1pm2", "s_dot_mps"} <= set(TIMESERIES_COLUMNS) | {"v_cap_mps"}
    times = []
    while not env.done:
        times.append(obs.t_s)
        obs = env.step(-0.3 * obs.e_y_m - 1.0 * obs.e_psi_rad)
    res = env.close()
    assert np.allclose(np.diff(times), 0.01) and len(times) == 300
    assert res.completed and abs(res.timeseries.e_y_m.iloc[-1]) < 0.1
    assert env.step(0.0) is obs  # after the end: the last observation again
    saved = json.loads((tmp_path / "p" / "summary.json").read_text())
    scen = json.loads((tmp_path / "p" / "scenario.json").read_text())
    assert saved["controller"] == scen["controller"] == "python:p" and saved["completed"] is True
    assert list(pd.read_csv(tmp_path / "p" / "timeseries.csv").columns) == list(TIMESERIES_COLUMNS)
    from sumo_bridge.studies.compare import resolve

    (ref,) = resolve(str(tmp_path / "p"))  # `compare` reads it like any run folder
    assert ref.summary["controller"] == "python:p"
    from sumo_bridge.studies.table import make_table

    tab = make_table(tmp_path, ["controller"], plot=False)  # `table` on the folder holding the run folder
    assert "python:p" in tab["markdown"]
    from sumo_bridge.runner import road_polygons, run_network_file
    from sumo_bridge.studies.mapview import map_run

    assert map_run(tmp_path / "p", road_polygons(run_network_file(tmp_path / "p"))).is_file()  # and `map`


def test_closing_mid_run_keeps_the_rows_as_an_interrupted_run(tmp_path):
    env = Env(duration_s=5.0, traffic=0, backend="none", out=tmp_path / "i", plot=False)
    obs = env.reset()
    for _ in range(1500):
        obs = env.step(0.0)
    res = env.close()
    assert res.summary["end_reason"] == "interrupted" and not res.completed
    assert res.summary["t_end_s"] == pytest.approx(1.5, abs=0.011)
    assert (tmp_path / "i" / "timeseries.csv").is_file()


def test_a_command_that_is_not_finite_is_a_failed_run_and_an_error_in_the_controller_surfaces():
    env = Env(duration_s=2.0, traffic=0, backend="none", plot=False)
    res = env.run(lambda obs: math.nan if obs.t_s > 0.5 else 0.0)
    assert res.summary["end_reason"] == "nonfinite_command"
    assert res.summary["failure_time_s"] == pytest.approx(0.501, abs=0.002)

    def broken(obs):
        raise RuntimeError("my controller's bug")

    with pytest.raises(RuntimeError, match="my controller's bug"):
        Env(duration_s=2.0, traffic=0, plot=False).run(broken)
    # SUMO was closed: libsumo (one simulation per process) starts again
    res = Env(duration_s=0.5, traffic=0, plot=False).run(lambda obs: 0.0)
    assert res.completed and res.summary["sumo_coupled"]


def test_a_bad_action_period_is_one_error():
    from sumo_bridge.errors import UserError

    with pytest.raises(UserError, match="multiple of the control period"):
        Env(traffic=0, action_period_s=0.0015)


def test_the_gymnasium_environment():
    gym = pytest.importorskip("gymnasium")
    import sumo_bridge.gymenv as ge
    from gymnasium.utils.env_checker import check_env

    env = gym.make(ge.ENV_ID, duration_s=1.0, traffic=0, backend="none", e_y0_m=0.2)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert obs.shape == (len(OBS_FIELDS),) and obs[OBS_FIELDS.index("e_y_m")] == pytest.approx(0.2)
    total, steps, done = 0.0, 0, False
    while not done:
        e_y, e_psi = obs[OBS_FIELDS.index("e_y_m")], obs[OBS_FIELDS.index("e_psi_rad")]
        obs, r, terminated, truncated, info = env.step([-0.3 * e_y - e_psi])
        total, steps, done = total + r, steps + 1, terminated or truncated
    assert truncated and not terminated and info["end_reason"] == "duration" and steps == 100
    assert total < 0 and info["result"].completed
    env.close()
