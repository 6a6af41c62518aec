"""Early stopping of hopeless candidates: the mirror of scipy's deferred selection, and the lower bound."""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import differential_evolution

from sumo_bridge.studies.early_stop import DeferredTargets, candidate_lower_bound
import functools

from sumo_bridge.studies.tune import _cost_only, candidate_cost, load_tune_spec

FAIR = Path(__file__).resolve().parents[2] / "networks" / "studies" / "fair_comparison.toml"


def _rosen(x):
    return float(sum(100.0 * (x[1:] - x[:-1] ** 2) ** 2 + (1 - x[:-1]) ** 2))


def _de(workers, callback=None, seed=3):
    return differential_evolution(lambda u: math.nan, [(-2.0, 2.0)] * 3, seed=seed, maxiter=15, popsize=5,
                                  tol=1e-3, polish=False, updating="deferred", init="latinhypercube",
                                  x0=np.array([0.5, 0.5, 0.5]), workers=workers, callback=callback)


def test_the_mirror_follows_scipys_population_every_generation():
    targets = DeferredTargets()
    checked = []

    def workers(_f, xs):
        costs = [_rosen(np.asarray(x)) for x in xs]
        targets.record(costs)
        return costs

    def callback(intermediate_result):
        targets.check(intermediate_result.population_energies)
        checked.append(1)

    res = _de(workers, callback)
    targets.check(res.population_energies)
    assert len(checked) == res.nit >= 5


def test_the_mirror_notices_a_selection_it_did_not_see():
    targets = DeferredTargets()

    def workers(_f, xs):
        costs = [_rosen(np.asarray(x)) for x in xs]
        targets.record([c + 1.0 for c in costs])  # a mirror fed other costs than scipy got
        return costs

    res = _de(workers)
    with pytest.raises(RuntimeError, match="differs from the mirror"):
        targets.check(res.population_energies)


def test_returning_a_bound_above_the_target_changes_no_decision():
    """Every trial worse than its target is reported as a value between its target and its true cost (as an
    early stop does): the search ends at the same point with the same population."""
    def plain(_f, xs):
        return [_rosen(np.asarray(x)) for x in xs]

    targets = DeferredTargets()
    n_bounded = []

    def bounded(_f, xs):
        t = targets.current()
        costs = [_rosen(np.asarray(x)) for x in xs]
        if t is not None:
            out = [c if c <= tj else tj + 0.25 * (c - tj) + 1e-12 for c, tj in zip(costs, t)]
            n_bounded.append(sum(1 for c, tj in zip(costs, t) if c > tj))
        else:
            out = costs
        targets.record(out)
        return out

    a, b = _de(plain), _de(bounded)
    assert sum(n_bounded) > 50  # most trials were "stopped"
    assert np.array_equal(a.x, b.x) and a.fun == b.fun and a.nit == b.nit
    assert np.array_equal(a.population, b.population)
    assert np.array_equal(a.population_energies, b.population_energies)


def _summary(cost, effort, max_ey=0.2, sat=0.0, completed=True):
    return {"completed": completed, "rms_y_l_m": cost, "max_abs_e_y_m": max_ey, "rms_delta_fb_rate_radps": effort,
            "saturated_fraction": sat}


def test_the_lower_bound_is_below_the_cost_and_tight_when_everything_is_finished():
    spec = load_tune_spec(FAIR)
    m = spec.measures[0]
    cost, n = functools.partial(_cost_only, spec, m), len(spec.train)
    runs = [_summary(0.004, 0.012), _summary(0.003, 0.013), _summary(0.02, 0.02, max_ey=0.6)]
    j = candidate_cost(spec, m, runs, math.nan)["cost"]
    assert candidate_lower_bound(cost, n, dict(enumerate(runs))) == j
    # a run in progress: its lower bounds are below what it ends with
    for frac in (0.0, 0.3, 0.9):
        partial = {**_summary(0.02 * frac, 0.02 * frac, max_ey=0.6 * frac), "end_reason": "stopped"}
        lb = candidate_lower_bound(cost, n, {0: runs[0], 1: runs[1], 2: partial})
        assert lb <= j
    # nothing run yet: 0 <= bound; the heavy run alone already exceeds a low target
    assert 0.0 <= candidate_lower_bound(cost, n, {}) <= j
    heavy = candidate_lower_bound(cost, n, {2: runs[2]})
    assert 0.05 < heavy <= j  # 0.6 m > 0.5 m allowed: a penalty of 10 m x 20 % / 3 runs


def test_a_candidate_whose_runs_may_still_fail_is_bounded_by_the_failure_case():
    """A run that raises costs 2 F (no metrics) and the effort penalty P: the bound never exceeds that case."""
    spec = load_tune_spec(FAIR)
    m = spec.measures[0]
    huge = {**_summary(50.0, 5.0, max_ey=40.0, sat=1.0), "end_reason": "stopped"}
    lb = candidate_lower_bound(functools.partial(_cost_only, spec, m), len(spec.train), {0: huge})
    runs = [{"completed": False, "failure_reason": "error"}, {"completed": True, **_summary(0, 0)},
            {"completed": True, **_summary(0, 0)}]
    assert lb <= candidate_cost(spec, m, runs, math.nan)["cost"]
