"""The realistic configuration's plant step on every catalogue network and law (docs/model.md, plant step).

Each 90 s offline run (the network's default route, no traffic) at the configuration's step h (RK4 at
0.25 ms, the steering lag in closed form) against the same run at h/2 (the step-doubling estimate of the
e_y error, 4/3 max |e_y(h) - e_y(h/2)|), at h/10, and at the step of earlier versions (RK4 at 0.1 ms for
every state). `pytest -s` prints the table the docs quote.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controllers.registry import CONTROLLERS
from sumo_bridge.runner import INTEGRATION_TOLERANCE_M, integration_check, prepare
from sumo_bridge.sim.loop import run_episode
from sumo_bridge.sim.results import Col
from sumo_bridge.sim.scenario import CONFIGS, Scenario
from sumo_bridge.sumo.network import catalogue

pytestmark = pytest.mark.slow  # 4 runs of 90 s per network and law

LATERAL = ("rms_e_y_m", "max_abs_e_y_m", "rms_y_l_m", "max_abs_y_l_m")
CHATTERING = "smc"  # the sign law: its closed loop is not a smooth ODE (see the test below)
NOT_SMOOTH = {  # (law, network or None for every network): closed loops that are not a smooth ODE, measured
    ("st-smc", "spreewaldring"): "its tuned default gains chatter on the race circuit (57 command reversals a "
                                 "second), so a last-bit change moves a switch: 4.3e-5 m",
}
"""Where the step-doubling estimate is not an integration error (docs/model.md, the plant step): checked like
the sign law, the lateral-error metrics against the step ten times finer within 1e-2 relative."""

TABLE: list[str] = []


def _run(sc, **fields):
    return run_episode(prepare(dataclasses.replace(sc, **fields)))


def _max_diff(a, b) -> float:
    m = min(len(a), len(b))
    return float(np.nanmax(np.abs(a[:m, Col.E_Y_M] - b[:m, Col.E_Y_M])))


@pytest.mark.parametrize("network", list(catalogue()))
def test_the_chosen_step_is_within_the_tolerance_on_every_law(network):
    """h against h/10 and the step-doubling estimate within 1e-6 m; the lateral-error metrics within 1e-6
    relative of the old step's (RK4 at 0.1 ms), except where the old step is itself farther than that from
    h/10 and the new step is closer to it."""
    n = CONFIGS["realistic"].n_sub
    worst = []
    for law in CONTROLLERS:
        if law == CHATTERING:
            continue
        sc = Scenario(network=network, controller=law, traffic=0, duration_s=90.0)
        rows, summ = _run(sc)
        half, _ = _run(sc, plant_substeps=2 * n)
        fine, fine_s = _run(sc, plant_substeps=10 * n)
        old, old_s = _run(sc, plant_substeps=10, plant_integrator="rk4")
        est, d10 = 4.0 / 3.0 * _max_diff(rows, half), _max_diff(rows, fine)
        rel = {k: abs(getattr(summ, k) - getattr(old_s, k)) / abs(getattr(old_s, k)) for k in LATERAL}
        TABLE.append(f"{network:13s} {law:12s} {summ.end_reason:9s} estimate {est:.1e} m, h/10 {d10:.1e} m, "
                     f"metrics vs old step max {max(rel.values()):.1e}")
        why = NOT_SMOOTH.get((law, None)) or NOT_SMOOTH.get((law, network))
        if why:
            for k in LATERAL:
                ref = getattr(fine_s, k)
                assert abs(getattr(summ, k) - ref) <= 1e-2 * abs(ref), (law, k, why)
            continue
        assert est <= INTEGRATION_TOLERANCE_M and d10 <= INTEGRATION_TOLERANCE_M, (law, est, d10)
        for k in LATERAL:
            if rel[k] <= 1e-6:
                continue
            ref = getattr(fine_s, k)
            old_err, new_err = abs(getattr(old_s, k) - ref), abs(getattr(summ, k) - ref)
            assert old_err > 1e-6 * abs(ref) and new_err < old_err, (law, k, rel[k], old_err, new_err)
            worst.append((law, k, rel[k]))
    print("\n" + "\n".join(t for t in TABLE if t.startswith(network)))
    if worst:
        print("  the old step is off by more than 1e-6 relative (the new one is closer to h/10):", worst)


def test_the_sign_smc_is_not_an_integration_question():
    """The sign law switches on sigma, which sits at zero: a last-bit change flips a switch and the run
    diverges pointwise at the 1e-4 m level whatever the step (two fine steps, 1/10 and 1/20 ms, differ as
    much as the chosen one from either). Its lateral-error metrics still agree within 1e-2 relative."""
    sc = Scenario(network="paper_track", controller=CHATTERING, traffic=0, duration_s=90.0)
    rows, summ = _run(sc)
    r10, s10 = _run(sc, plant_substeps=10, plant_integrator="rk4")
    r20, _s20 = _run(sc, plant_substeps=20, plant_integrator="rk4")
    fine_spread, chosen = _max_diff(r10, r20), _max_diff(rows, r10)
    assert fine_spread > 100 * INTEGRATION_TOLERANCE_M and chosen < 10 * fine_spread
    for k in LATERAL:
        assert getattr(summ, k) == pytest.approx(getattr(s10, k), rel=1e-2)


def test_check_integration_reports_the_estimate():
    sc = Scenario(network="paper_track", controller="afsmc-dob", traffic=0, duration_s=20.0)
    rows, _summ = _run(sc)
    got = integration_check(sc, rows, backend="none")
    assert got["integration_plant_step_s"] == pytest.approx(1e-3 / CONFIGS["realistic"].n_sub)
    assert 0.0 < got["integration_error_m"] <= INTEGRATION_TOLERANCE_M and got["integration_ok"]
