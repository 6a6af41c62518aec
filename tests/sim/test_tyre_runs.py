"""Every tyre runs in every configuration through the kernel (``--tyre``), and the Magic Formula one keeps
the friction limit."""

import pytest

from sumo_bridge.runner import prepare
from sumo_bridge.sim.loop import NullBackend, run_episode
from sumo_bridge.sim.scenario import CONFIGS, Scenario
from vehiclemodel.params import G_MPS2, TYRE_MODELS
from vehiclemodel.path import PathCol, circle_path


@pytest.mark.parametrize("config", sorted(CONFIGS))
@pytest.mark.parametrize("tyre", TYRE_MODELS)
def test_every_tyre_runs_in_every_configuration(config, tyre):
    """R = 60 m at 15 m/s (3.75 m/s^2) on mu = 0.5 (mu g = 4.9 m/s^2), 0.1 m off: the run completes, and a
    saturating tyre never gives more than mu g (the linear ones know no limit)."""
    dur = 0.05 if config == "paper" else 3.0
    sc = Scenario(controller="st-smc", config=config, duration_s=dur, traffic=0, tyre=tyre, mu=0.5, e_y0_m=0.1)
    path = circle_path(60.0, 400.0).with_column(PathCol.VREF_MPS, 15.0)
    s = run_episode(prepare(sc, path=path), NullBackend())[1]
    assert s.completed, (config, tyre, s)
    assert prepare(sc, path=path).plant[8] == TYRE_MODELS.index(tyre)  # P.TYRE: the kernel's switch
    if tyre in ("dugoff", "pacejka"):
        assert s.max_abs_ay_mps2 <= 0.5 * G_MPS2 * 1.001
