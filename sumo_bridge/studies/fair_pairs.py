"""The tests of a replicated fair comparison, computed before any is rendered (Holm needs them all).

- **Matched test effort**: on each axis (:data:`sumo_bridge.studies.fronts.AXES`), every pair of tuned laws
  at their matched test-set effort E* (:func:`sumo_bridge.studies.fronts.matched_level`), each law's
  replicates read there, compared by :func:`sumo_bridge.studies.clusterstats.compare` (the test scenarios
  are the clusters; the replicates are crossed with them).
- **Monte Carlo**: at the reference budget, the proposed law against each other law over the shared draws
  (each draw a cluster, the polished end points of every seed its replicates).

The family for Holm's adjustment is every error test (log ratios) and every failure test that can reach
significance: an exact test over n discordant clusters has no p below 2^(1 - n), so with fewer than
:data:`MIN_DISCORDANT` it is reported and left out of the family (Tarone's rule), before any p is seen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .clusterstats import Comparison, compare, holm
from .fronts import AXES, MIN_REPLICATES, Axis, at_effort, endpoint_points, matched_level, median_front

MIN_DISCORDANT = 6  # 2^(1 - 6) = 0.031 < 0.05: the fewest discordant clusters an exact test can reject on


@dataclass
class PairTest:
    """One comparison of the report: A against B in a section (matched effort on an axis, Monte Carlo)."""

    section: str  # "matched" | "monte_carlo"
    axis: str
    a: str
    b: str
    level: float = math.nan  # E* (matched effort), NaN for Monte Carlo
    used_a: list = field(default_factory=list)
    used_b: list = field(default_factory=list)
    left_a: list = field(default_factory=list)
    left_b: list = field(default_factory=list)
    reason: str = ""  # why there is no comparison ("" when there is one)
    cmp: Comparison | None = None
    p_adj: float = math.nan
    fail_p_adj: float = math.nan

    @property
    def in_family(self) -> bool:
        return self.cmp is not None and self.cmp.p == self.cmp.p

    @property
    def fail_in_family(self) -> bool:
        return self.cmp is not None and self.cmp.fail_discordant >= MIN_DISCORDANT


def fronts_by_axis(test, endpoints, measure: str, axes=AXES) -> dict:
    """{axis name: (end-point points, Axis)} for one measure's end points."""
    ep = endpoints[endpoints.measure == measure]
    runs = test[test.measure == measure]
    return {ax.name: (endpoint_points(runs, ep, ax), ax) for ax in axes}


def matched_tests(test, endpoints, measure: str, laws: list[str], ref_budget: float, tests: list[str],
                  axes=AXES, seed: int = 0) -> list[PairTest]:
    """Every pair of ``laws`` (in order) at matched test effort, on every axis."""
    runs = test[test.measure == measure]
    out = []
    for ax_name, (pts, ax) in fronts_by_axis(test, endpoints, measure, axes).items():
        fronts = {c: median_front(pts, c) for c in laws}
        for i, a in enumerate(laws):
            for b in laws[i + 1:]:
                out.append(_matched_pair(runs, pts, ax, a, b, fronts, ref_budget, tests, seed + len(out)))
    return out


def _matched_pair(runs, pts, ax: Axis, a: str, b: str, fronts: dict, ref_budget: float, tests, seed: int) -> PairTest:
    t = PairTest("matched", ax.name, a, b)
    level = matched_level(fronts[a], fronts[b], ref_budget)
    if level is None:
        t.reason = "their test-effort fronts do not overlap"
        return t
    t.level = level
    ya, fa, t.used_a, t.left_a = at_effort(runs, pts, ax, a, level, tests)
    yb, fb, t.used_b, t.left_b = at_effort(runs, pts, ax, b, level, tests)
    if len(t.used_a) < MIN_REPLICATES or len(t.used_b) < MIN_REPLICATES:
        t.reason = f"fewer than {MIN_REPLICATES} tunings of a law reach the matched effort"
        return t
    t.cmp = compare(ya, yb, fa, fb, seed=seed)
    return t


def reference_endpoints(endpoints, measure: str, law: str, ref_budget: float, kind: str = "polished"):
    """The law's end points (one per seed) at the reference budget."""
    ep = endpoints[(endpoints.measure == measure) & (endpoints.controller == law) & (endpoints.kind == kind)]
    return ep[np.isclose(ep.budget.astype(float), ref_budget, rtol=1e-12)].sort_values("seed")


def mc_cube(mc, endpoints, measure: str, law: str, ref_budget: float, metric: str = "rms_y_l_m"):
    """(y, failed, seeds): y and failed of shape (draws, 1, seeds) of a law's reference-budget end points on the
    Monte Carlo draws."""
    ep = reference_endpoints(endpoints, measure, law, ref_budget)
    draws = sorted(set(int(x) for x in mc.draw))
    cell = {(g, int(dr)): (float(m), bool(c)) for g, dr, m, c in zip(mc.gains_id, mc.draw, mc[metric], mc.completed)}
    y = np.full((len(draws), 1, len(ep)), np.nan)
    f = np.zeros(y.shape, bool)
    for r, gid in enumerate(ep.gains_id):
        for k, dr in enumerate(draws):
            if (gid, dr) not in cell:
                raise ValueError(f"the Monte Carlo table has no run of {law}'s end point {gid} on draw {dr}")
            m, completed = cell[(gid, dr)]
            y[k, 0, r], f[k, 0, r] = m, not completed
    return y, f, [int(x) for x in ep.seed]


def mc_tests(mc, endpoints, measure: str, proposed: str, others: list[str], ref_budget: float,
             seed: int = 10_000) -> list[PairTest]:
    """The proposed law against each other law over the Monte Carlo draws, at the reference budget."""
    out = []
    ya, fa, sa = mc_cube(mc, endpoints, measure, proposed, ref_budget)
    for k, o in enumerate(others):
        yb, fb, sb = mc_cube(mc, endpoints, measure, o, ref_budget)
        t = PairTest("monte_carlo", "draws", proposed, o, used_a=sa, used_b=sb)
        if ya.shape[2] < MIN_REPLICATES or yb.shape[2] < MIN_REPLICATES:
            t.reason = f"fewer than {MIN_REPLICATES} tunings"
        else:
            t.cmp = compare(ya, yb, fa, fb, seed=seed + k)
        out.append(t)
    return out


def adjust(tests: list[PairTest]) -> int:
    """Holm over the family (error tests and the failure tests that can reach significance); writes
    ``p_adj`` / ``fail_p_adj``; returns the family's size."""
    ps, where = [], []
    for i, t in enumerate(tests):
        if t.in_family:
            ps.append(t.cmp.p)
            where.append((i, "p"))
        if t.fail_in_family:
            ps.append(t.cmp.fail_p)
            where.append((i, "f"))
    adj = holm(ps) if ps else []
    for (i, what), p in zip(where, adj):
        if what == "p":
            tests[i].p_adj = float(p)
        else:
            tests[i].fail_p_adj = float(p)
    return len(ps)


__all__ = ["PairTest", "matched_tests", "mc_tests", "adjust", "fronts_by_axis", "reference_endpoints", "mc_cube",
           "MIN_DISCORDANT"]
