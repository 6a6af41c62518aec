"""Industry baselines (not in the paper): Stanley, pure pursuit, LQR. Full plant, offline (NullBackend)."""

import numpy as np
import pytest

from controllers import lqr
from controllers.base import N_OBS, Obs
from controllers.base import nominal_array
from sumo_bridge.runner import prepare
from sumo_bridge.sim.loop import NullBackend, run_episode
from sumo_bridge.sim.results import TIMESERIES_COLUMNS
from sumo_bridge.sim.scenario import Scenario
from vehiclemodel.params import VehicleParams
from vehiclemodel.path import PathCol, circle_path, straight_path

COL = {c: i for i, c in enumerate(TIMESERIES_COLUMNS)}
BASELINES = ["stanley", "pure-pursuit", "lqr"]
# steady |e_y| bounds on R = 200 m at 20 m/s (a_y = 2 m/s^2), Dugoff tyre, nominal plant. Pure pursuit
# cuts the corner by about l_d^2/(2R) less the side-slip (l_d = 20 m here: ~0.2 m); Stanley regulates the
# front-axle error, so the CG keeps a side-slip offset of a couple of cm; LQR's feed-forward cancels it.
STEADY_BOUND_M = {"stanley": 0.03, "pure-pursuit": 0.25, "lqr": 0.005}


@pytest.mark.parametrize("law", BASELINES)
@pytest.mark.parametrize("config, duration_s", [("realistic", 15.0), ("paper", 4.0)])
def test_converges_on_straight_from_1m_offset(law, config, duration_s):
    path = straight_path(800.0).with_column(PathCol.VREF_MPS, 20.0)
    rows, summ = run_episode(prepare(Scenario(controller=law, config=config, duration_s=duration_s,
                                              traffic=0, e_y0_m=1.0), path=path), NullBackend())
    assert summ.completed, summ
    assert rows[0, COL["e_y_m"]] == pytest.approx(1.0)
    assert abs(rows[-1, COL["e_y_m"]]) < 0.05
    assert abs(rows[-1, COL["e_psi_rad"]]) < 0.01


@pytest.mark.parametrize("law", BASELINES)
def test_constant_radius_steady_error_bound(law):
    path = circle_path(200.0, 800.0).with_column(PathCol.VREF_MPS, 20.0)
    rows, summ = run_episode(prepare(Scenario(controller=law, config="realistic", duration_s=20.0, traffic=0),
                                     path=path), NullBackend())
    assert summ.completed
    late = rows[:, COL["t_s"]] > 12.0
    ey = rows[late, COL["e_y_m"]]
    assert np.max(np.abs(ey)) < STEADY_BOUND_M[law]
    assert np.ptp(ey) < 0.01  # steady, not oscillating


@pytest.mark.parametrize("ts_s", [1e-3, 1e-5])
def test_lqr_closed_loop_stable_across_speed_range(ts_s):
    nom = nominal_array(VehicleParams(), 5.0, 0.5, True)
    g = np.array([0.05, 0.0, 1.0, 0.0, 1.0, 1.0])
    for v in np.arange(1.0, 60.0 + 1e-9, 1.0):
        k, ad, bd = lqr.lqr_gain(nom, g, float(v), ts_s)
        eig = np.linalg.eigvals(ad - bd @ k[None, :])
        assert np.all(np.abs(eig) < 1.0), (v, np.abs(eig).max())


def test_lqr_gain_table_interpolates_in_speed():
    nom = nominal_array(VehicleParams(), 5.0, 0.5, True)
    g = np.array([0.05, 0.0, 1.0, 0.0, 1.0, 1.0])
    obs0 = np.zeros(N_OBS)
    obs0[Obs.DT_S] = 1e-3
    table = lqr.lqr_init(g, nom, obs0).reshape(-1, 4)
    k20 = lqr.lqr_gain(nom, g, 20.0, 1e-3)[0]
    np.testing.assert_allclose(table[19], k20)
    assert table.shape == (lqr.N_V, 4) and np.all(np.isfinite(table))
