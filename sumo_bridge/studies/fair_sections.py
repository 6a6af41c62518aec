"""Sections of the fair comparison's report (third edition), each from the committed tables only.

Every function returns markdown lines; numbers are read from the end points (``tune/<measure>/
endpoints.csv``), the test, Monte Carlo and ablation outcome tables and the tests of
:mod:`sumo_bridge.studies.fair_pairs` (adjusted for the whole report's family before any is rendered).
"""

from __future__ import annotations

import math

import numpy as np

from ..sim.results import markdown_table
from .clusterstats import ALPHA, failure_verdict, verdict
from .fronts import median_front

PAPER_ORDER = ("afsmc-dob", "asmc-dob", "st-smc")  # the paper's ranking, best first (Section 4)
AT_BUDGET = 0.1  # an end point within 10 % of its budget is "at the budget"


def fmt(v, unit: str = "") -> str:
    if v is None or (isinstance(v, (float, np.floating)) and not math.isfinite(v)):
        return "n/a"
    if isinstance(v, (float, np.floating)):
        return f"{v:.3g}" + (f" {unit}" if unit else "")
    return str(v)


md = markdown_table  # the one markdown writer (sumo_bridge/sim/results.py)


def _med(v) -> str:
    """The median of the finite values ("n/a" if none)."""
    v = np.asarray(v, dtype=float)
    v = v[np.isfinite(v)]
    return fmt(float(np.median(v))) if v.size else "n/a"


def _rng(v) -> str:
    v = np.asarray(v, dtype=float)
    v = v[np.isfinite(v)]
    if not v.size:
        return "n/a"
    return f"{fmt(float(np.median(v)))} [{fmt(float(v.min()))}, {fmt(float(v.max()))}]"


# ------------------------------------------------------------------------------------------- tuning
def tuning_section(endpoints, measure, laws, bounds: dict) -> list[str]:
    """Per law and budget, over the seeds: training cost (polished), effort share, what the polish gained,
    gains at a search bound, saturation."""
    from .fair_tables import at_bounds

    ep = endpoints[endpoints.measure == measure.name]
    rows = []
    for c in laws:
        for b, g in sorted(ep[ep.controller == c].groupby("budget"), key=lambda t: t[0]):
            pol, de = g[g.kind == "polished"].sort_values("seed"), g[g.kind == "de"].sort_values("seed")
            gain = 1.0 - pol.cost.to_numpy(float) / de.cost.to_numpy(float)
            share = pol.effort_over_budget.to_numpy(float)
            edge = sum(1 for gs in pol.gains if at_bounds(str(gs), bounds.get(c, ())))
            rows.append([c, fmt(float(b)), len(pol), _rng(pol.objective), _rng(share),
                         f"{int(np.sum(np.abs(share - 1.0) <= AT_BUDGET))} of {len(pol)}",
                         f"{fmt(100 * float(np.median(gain)))} % (max {fmt(100 * float(gain.max()))} %)",
                         f"{edge} of {len(pol)}", _rng(pol.saturated_fraction),
                         _rng(pol.rate_limited_fraction) if "rate_limited_fraction" in pol else "n/a",
                         int(pol.n_evals.sum())])
    return [f"## Tuning: the end points on the training set (measure `{measure.name}`)\n",
            md(["law", "budget", "tunings", "training cost [m]: median [min, max] over seeds",
                "effort / budget", "within 10 % of the budget", "the polish lowered J by (median)",
                "tunings with a gain at a search bound", "saturated fraction", "rate-limited fraction",
                "candidates"], rows),
            "\nEvery law is tuned once per seed and budget: the differential evolution's end point, then a "
            "bounded Nelder-Mead polish of the same penalised objective J. The cost column is the training "
            "objective of the polished end point without the budget penalties. A gain \"at a search bound\" "
            "(within 2 % of its range) means the optimum may lie outside the range searched.\n"]


# ------------------------------------------------------------------------------------------- spreads
def seed_spreads(points_by_axis: dict, laws, ref_budget: float) -> dict:
    """{(axis, law): (min, median, max) over seeds of the test-set median error at the reference budget}."""
    out = {}
    for name, (pts, _ax) in points_by_axis.items():
        for c in laws:
            p = pts[(pts.controller == c) & (pts.kind == "polished")]
            y = p[np.isclose(p.budget.astype(float), ref_budget, rtol=1e-12)].y.to_numpy(float)
            y = y[np.isfinite(y)]
            if y.size:
                out[(name, c)] = (float(y.min()), float(np.median(y)), float(y.max()))
    return out


def spread_section(points_by_axis: dict, endpoints, measure, laws, ref_budget: float) -> list[str]:
    """The tuning luck: per law, how far its seeds land apart at the reference budget."""
    sp = seed_spreads(points_by_axis, laws, ref_budget)
    ep = endpoints[(endpoints.measure == measure.name) & (endpoints.kind == "polished")]
    rows = []
    for c in laws:
        tr = ep[(ep.controller == c) & np.isclose(ep.budget.astype(float), ref_budget, rtol=1e-12)].objective
        cells = [c, fmt(float(tr.max() / tr.min())) if len(tr) and tr.min() > 0 else "n/a"]
        for name in points_by_axis:
            lo, med, hi = sp.get((name, c), (math.nan,) * 3)
            cells += [f"{fmt(med)} [{fmt(lo)}, {fmt(hi)}]", fmt(hi / lo) if lo > 0 else "n/a"]
        rows.append(cells)
    head = ["law", "training cost max/min"]
    for name, (_p, ax) in points_by_axis.items():
        head += [f"test median {ax.error}, noise {ax.noise}: median [min, max] over seeds", "max/min"]
    return [f"## The tuning luck: seed-to-seed spread at the reference budget ({fmt(ref_budget)})\n",
            md(head, rows),
            "\nThe same law, the same budget, another optimiser seed: this is how far a single tuning run can "
            "land from another. A law difference smaller than this spread is not a property of the laws.\n"]


# ------------------------------------------------------------------------------------------- fronts
def fronts_section(points_by_axis: dict, laws, figure: str) -> list[str]:
    """The fronts' table (median over seeds per budget) and figure."""
    L = ["## Fronts: test-set error against test-set effort\n",
         f"![fronts]({figure})\n",
         "One point per end point (a law's polished tuning at one budget and seed): x the median over the test "
         "scenarios of its effort, y the median of its error, over the runs that completed; lines join the "
         "medians over the seeds, bars span the seeds. The budgets are training budgets; what is compared "
         "below is the effort measured on the test set.\n"]
    for name, (pts, ax) in points_by_axis.items():
        rows = []
        for c in laws:
            for r in median_front(pts, c):
                rows.append([c, fmt(r["budget"]), r["n"], f"{fmt(r['x'])} [{fmt(r['x_min'])}, {fmt(r['x_max'])}]",
                             f"{fmt(r['y'])} [{fmt(r['y_min'])}, {fmt(r['y_max'])}]", fmt(r["sat"]), fmt(r["rate"]),
                             r["failed"]])
        L += [f"### Axis `{name}`: {ax.effort} against {ax.error}, sensor noise {ax.noise}\n",
              md(["law", "budget", "tunings", f"test effort {ax.effort}: median [min, max]",
                  f"test error {ax.error}: median [min, max]", "saturated fraction", "rate-limited fraction",
                  "failed runs"], rows), ""]
    return L


# ------------------------------------------------------------------------------------------- pairs
def pair_word(t) -> str:
    """The verdict of a matched pair in words (A's error smaller: "better")."""
    if t.cmp is None:
        return f"not comparable ({t.reason})"
    w = verdict(t.cmp, t.p_adj)
    words = {"better": f"{t.a} better", "worse": f"{t.b} better", "not separable": "not separable"}[w]
    fw = failure_verdict(t.cmp, t.fail_p_adj) if t.fail_in_family else "no difference"
    if fw != "no difference":
        words += f"; {t.a} {fw} than {t.b}"
    return words


def _pair_row(t) -> list:
    c = t.cmp
    if c is None:
        return [f"{t.a} / {t.b}", fmt(t.level), "-", "-", "-", "-", "-", "-", "-", pair_word(t)]
    return [f"{t.a} / {t.b}", fmt(t.level), f"{len(t.used_a)}, {len(t.used_b)}",
            f"{fmt(c.ratio)} [{fmt(c.ci_lo)}, {fmt(c.ci_hi)}]", fmt(t.p_adj), f"{c.pairs_below_1} of {c.n_pairs}",
            f"{fmt(c.spread_a)}, {fmt(c.spread_b)}", f"{c.failed_a}/{c.runs_a}, {c.failed_b}/{c.runs_b}",
            fmt(t.fail_p_adj) if t.fail_in_family else f"(n/a: {c.fail_discordant} discordant)", pair_word(t)]


def matrix(tests, laws) -> str:
    """Laws against laws: ``<`` the row's law is better, ``>`` worse, ``~`` not separable, ``.`` not comparable."""
    sym = {}
    for t in tests:
        if t.cmp is None:
            sym[(t.a, t.b)] = sym[(t.b, t.a)] = "."
            continue
        w = verdict(t.cmp, t.p_adj)
        sym[(t.a, t.b)] = {"better": "<", "worse": ">", "not separable": "~"}[w]
        sym[(t.b, t.a)] = {"better": ">", "worse": "<", "not separable": "~"}[w]
    rows = [[a, *[("" if a == b else sym.get((a, b), "")) for b in laws]] for a in laws]
    return md(["law", *laws], rows)


def matched_section(tests, points_by_axis: dict, laws, family: int) -> list[str]:
    """Every pair at matched test effort, per axis: the table and the matrix."""
    L = ["## Laws compared at matched test-set effort\n",
         f"Each pair at one test-set effort E* (the geometric mean of the two laws' median efforts at the "
         f"reference budget, inside both fronts); every tuning read there on its own front. Ratio: the "
         f"geometric-mean ratio of the error A/B over the test scenarios where every run of both laws completed, "
         f"with its two-level bootstrap interval (scenarios, and tunings within each draw); p: Wilcoxon "
         f"signed-rank of the per-scenario log ratios, Holm-adjusted over the report's {family} tests. "
         f"\"Better\" needs adjusted p < {ALPHA}, the interval on one side of 1 and every pair of tunings "
         f"(seed of A against seed of B) on that side too. Failures (lane exits, spins) are their own outcome: "
         f"failed runs of A and of B, and the exact test over the scenarios where their failure shares differ "
         f"(counted in the family when it can reach significance).\n"]
    for name, (_pts, ax) in points_by_axis.items():
        mine = [t for t in tests if t.axis == name]
        L += [f"### Axis `{name}`: {ax.effort}, sensor noise {ax.noise}\n",
              md(["pair A / B", "E*", "tunings A, B", "error ratio A/B [95 % CI]", "Holm p",
                  "tuning pairs with ratio < 1", "seed spread A, B", "failed runs A, B", "failure Holm p",
                  "verdict"], [_pair_row(t) for t in mine]), "",
              "The same pairs as a matrix (row against column: `<` the row's law is better, `>` worse, `~` not "
              "separable, `.` not comparable at matched effort):\n", matrix(mine, laws), ""]
    return L


def paper_lines(tests, where: str) -> list[str]:
    """The paper's ranking afsmc-dob > asmc-dob > st-smc among the matched tests of one axis."""
    out = []
    for a, b in zip(PAPER_ORDER, PAPER_ORDER[1:]):
        t = next((x for x in tests if {x.a, x.b} == {a, b}), None)
        if t is None:
            continue
        w = pair_word(t)
        if t.cmp is not None and t.a != a:  # the table lists them the other way round
            w = w.replace(f"{t.a} better", "@").replace(f"{t.b} better", f"{a} better").replace("@", f"{b} better")
        held = ("holds" if w.startswith(f"{a} better") else "reversed" if w.startswith(f"{b} better")
                else "not supported")
        ratio = "" if t.cmp is None else (f" (ratio {t.a}/{t.b} {fmt(t.cmp.ratio)} [{fmt(t.cmp.ci_lo)}, "
                                          f"{fmt(t.cmp.ci_hi)}], Holm p {fmt(t.p_adj)})")
        out.append(f"- The paper's ranking {a} > {b} {where}: **{held}**: {w}{ratio}.")
    return out


__all__ = ["tuning_section", "spread_section", "seed_spreads", "fronts_section", "matched_section", "matrix",
           "paper_lines", "pair_word", "fmt", "md"]


# ------------------------------------------------------------------------------------------- failures
def _at_ref(points, ref_budget: float):
    return points[(points.kind == "polished") & np.isclose(points.budget.astype(float), ref_budget, rtol=1e-12)]


def failures_section(test, points_by_axis: dict, laws, ref_budget: float) -> list[str]:
    """Per axis and law at the reference budget: failed runs, where, and the actuator's share at its limits."""
    L = [f"## Failures and the actuator at its limits (reference budget {fmt(ref_budget)}, every seed)\n",
         "A run that leaves the road or spins is a failure: it is counted here and in each pair's failure "
         "outcome, and its rms (taken up to the failure) never enters an error ratio. `rate_limited_fraction` "
         "is the share of control periods with the steering at the actuator's rate limit, "
         "`saturated_fraction` at its angle limit (medians over the runs).\n"]
    for name, (pts, ax) in points_by_axis.items():
        ref = _at_ref(pts, ref_budget)
        sub = test[test.noise.astype(str) == ax.noise]
        rows = []
        for c in laws:
            gids = set(ref[ref.controller == c].gains_id)
            g = sub[sub.gains_id.isin(gids) & (sub.controller == c)]
            bad = g[~g.completed]
            where = ", ".join(f"{t} ({n})" for t, n in bad.test.value_counts(sort=False).items()) or "-"
            rl = g["rate_limited_fraction"] if "rate_limited_fraction" in g else []
            rows.append([c, f"{len(bad)}/{len(g)}", where, _med(rl), _med(g.saturated_fraction)])
        L += [f"### Axis `{name}` (sensor noise {ax.noise})\n",
              md(["law", "failed runs", "where (runs)", "rate-limited fraction", "saturated fraction"], rows), ""]
    return L


# ------------------------------------------------------------------------------------------- Monte Carlo
def mc_section(spec, mc, mc_pairs, ref_rows: dict, family: int) -> list[str]:
    """The Monte Carlo draws: per law over draws x seeds, and the proposed law against each (Holm)."""
    if mc is None or not len(mc):
        return []
    rows = []
    for c in spec.tune.controllers:
        g = mc[mc.gains_id.isin(set(ref_rows[c].gains_id)) & (mc.controller == c)]
        ok = g[g.completed]
        rows.append([c, len(g), int((~g.completed).sum()), _med(ok.rms_y_l_m), _med(ok.rms_delta_fb_rate_radps),
                     _med(ok["rate_limited_fraction"] if "rate_limited_fraction" in ok else [])])
    prow = [_pair_row(t)[:1] + _pair_row(t)[2:] for t in mc_pairs]
    return [f"## Monte Carlo ({spec.mc_n} draws x the seeds' reference-budget gains)\n",
            md(["law", "runs", "failed", "median rms_y_l_m (completed)", "median rms fb rate",
                "median rate-limited fraction"], rows), "",
            f"{spec.proposed} against each law over the draws (each draw a cluster, the seeds' tunings crossed "
            f"with them; Holm over the report's {family} tests):\n",
            md(["pair A / B", "tunings A, B", "error ratio A/B [95 % CI]", "Holm p", "tuning pairs with ratio < 1",
                "seed spread A, B", "failed runs A, B", "failure Holm p", "verdict"], prow), ""]


# ------------------------------------------------------------------------------------------- ablations
def ablation_section(abl, variants: list[str], proposed: str, mc_prefix: str) -> list[str]:
    """Each variant's median over the seeds per test scenario (failures counted), and how far each variant
    is from the proposed law with the same seed's gains."""
    if abl is None or not len(abl):
        return []
    is_mc = abl.test.astype(str).str.startswith(mc_prefix)
    mc, df = abl[is_mc], abl[~is_mc]
    tests = list(dict.fromkeys(df.test))
    rows = []
    for v in variants:
        g = df[df.variant == v]
        cells = [v]
        for t in tests:
            r = g[g.test == t]
            ok = r[r.completed]
            fail = len(r) - len(ok)
            cells.append((fmt(float(np.median(ok.rms_y_l_m))) if len(ok) else "-") + (f" ({fail} failed)" if fail else ""))
        if len(mc):
            m = mc[mc.variant == v]
            cells.append(f"{fmt(float(m[m.completed].rms_y_l_m.median()))} ({int((~m.completed).sum())} failed)"
                         if len(m) else "-")
        rows.append(cells)
    head = ["variant", *tests] + ([f"Monte Carlo ({mc.test.nunique()} draws)"] if len(mc) else [])
    dist = []
    for v in variants:
        if v == proposed:
            continue
        r = variant_distance(df, proposed, v)
        if r is not None:
            dist.append([v, fmt(100 * r[0]) + " %", r[1]])
    return ["## Ablations (the reference-budget gains of every seed; median rms_y_l_m over the seeds)\n",
            md(head, rows), "",
            f"How far each variant is from {proposed} with the same seed's gains (median over test scenarios and "
            f"seeds of |variant / {proposed} - 1|, runs where both completed):\n",
            md(["variant", "median distance", "pairs"], dist), ""]


def variant_distance(df, proposed: str, variant: str) -> tuple[float, int] | None:
    """(median |variant/proposed - 1|, pairs) over (test, seed) where both completed."""
    a = df[(df.variant == proposed) & df.completed].set_index(["test", "tune_seed"]).rms_y_l_m
    b = df[(df.variant == variant) & df.completed].set_index(["test", "tune_seed"]).rms_y_l_m
    both = a.index.intersection(b.index)
    if not len(both):
        return None
    return float((b[both] / a[both] - 1.0).abs().median()), int(len(both))


__all__ += ["failures_section", "mc_section", "ablation_section", "variant_distance"]
