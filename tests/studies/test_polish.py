"""The bounded Nelder-Mead polish (sumo_bridge.studies.replicates): the same steps as scipy's, inside the
search box, and several polishes advanced together in batches."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from sumo_bridge.studies.replicates import drive, nelder_mead


def _rosen(x):
    return float(100.0 * (x[1] - x[0] ** 2) ** 2 + (1 - x[0]) ** 2 + 0.1 * x[2] ** 2)


def _run_ours(f, x0, lo, hi, maxfev, step):
    seen = []

    def ev(points):
        seen.extend(np.array(p) for p in points)
        return [f(p) for p in points]

    (res,), _owner = drive([nelder_mead(x0, lo, hi, maxfev, step)], ev)
    return res, seen


def _run_scipy(f, x0, lo, hi, step, maxfev=400):
    seen = []
    sim = [np.array(x0, float)] + [np.array(x0, float) + np.eye(3)[i] * step[i] for i in range(3)]

    def g(x):
        seen.append(np.array(x))
        return f(x)

    minimize(g, x0, method="Nelder-Mead", bounds=list(zip(lo, hi)),
             options={"initial_simplex": np.array(sim), "maxfev": maxfev, "xatol": 1e-12, "fatol": 1e-14})
    return seen


@pytest.mark.parametrize("lo,hi", [([-5.0, -5.0, -5.0], [5.0, 5.0, 5.0]), ([-1.2, 0.1, -0.3], [0.9, 0.7, 0.4])])
def test_the_polish_takes_scipys_steps_inside_the_box(lo, hi):
    x0, step = [-0.8, 0.3, 0.2], [0.1, 0.1, 0.1]
    (xb, fb, nfev), ours = _run_ours(_rosen, x0, lo, hi, 60, step)
    theirs = _run_scipy(_rosen, x0, lo, hi, step)
    assert nfev == len(ours) <= 60
    # scipy evaluates exactly the same points in the same order (ours stops at the evaluation budget)
    assert all(np.allclose(a, b, rtol=0, atol=1e-15) for a, b in zip(ours, theirs[:len(ours)]))
    assert all(np.all(p >= np.array(lo)) and np.all(p <= np.array(hi)) for p in ours)
    assert fb == min(_rosen(p) for p in ours) and fb < _rosen(np.array(x0))


def test_polishes_advance_together_and_each_keeps_its_own_points():
    """Three polishes in one driver: each asks only for its own points; batching changes nothing."""
    starts = ([-0.8, 0.3, 0.2], [0.5, 0.1, -0.2], [0.2, 0.6, 0.0])
    lo, hi, step = [-2.0] * 3, [2.0] * 3, [0.1] * 3
    batches = []

    def ev(points):
        batches.append(len(points))
        return [_rosen(p) for p in points]

    together, owner = drive([nelder_mead(x, lo, hi, 40, step) for x in starts], ev)
    alone = [_run_ours(_rosen, x, lo, hi, 40, step)[0] for x in starts]
    for (xa, fa, na), (xb, fb, nb) in zip(together, alone):
        assert np.array_equal(xa, xb) and fa == fb and na == nb
    assert batches[0] == 12 and max(batches[1:]) <= 3 * 3  # first the three initial simplices, then small steps
    assert [owner.count(k) for k in range(3)] == [r[2] for r in alone]
