"""``report.md`` of a fair comparison (:mod:`sumo_bridge.studies.fair`), from its tables only.

Every number is read from ``DIR/tune/<measure>/tuned.csv`` and the ``runs.csv`` of ``DIR/test``,
``DIR/monte_carlo`` and ``DIR/ablations``; the verdicts are computed from them (a law "wins" a comparison
when its paired median ratio's 95 % interval lies below 1 and the Wilcoxon p is below 0.05).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..sim.results import atomic_write_text, markdown_table
from .stats import describe
from .table import paired_table, plot_groups, read_runs

MC_TEST_PREFIX = "mc-draw-"
"""The ``test`` name of an ablation run on Monte Carlo draw i: ``mc-draw-000``, ... (``[[ablation]]`` with
``monte_carlo = true``: the variant on the same draws as the Monte Carlo stage, so it can be paired)."""

METRIC = "rms_y_l_m"
ALPHA = 0.05
PAPER_ORDER = ("afsmc-dob", "asmc-dob", "st-smc")  # the paper's ranking, best first (Section 4)


def _g(v, unit="") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    if isinstance(v, (float, np.floating)):
        return f"{v:.3g}" + (f" {unit}" if unit else "")
    return str(v)


def _ci(v, seed=0) -> str:
    d = describe(v, seed=seed)
    return f"{_g(d['mean'])} [{_g(d['ci_lo'])}, {_g(d['ci_hi'])}]" if d["n"] else "n/a"


def beats(res: dict) -> bool:
    """A's metric is smaller than B's: the ratio interval lies below 1 and the signed-rank test agrees."""
    return (res["n_pairs"] >= 5 and res["ratio_ci_hi"] < 1.0 and res["wilcoxon_p"] == res["wilcoxon_p"]
            and res["wilcoxon_p"] < ALPHA)


def ranking(df, metric: str = METRIC, seed: int = 0) -> list[dict]:
    """Laws ordered by their median ``metric`` (ties by mean), with n, failures and the CI of the mean."""
    out = []
    for c, g in df.groupby("controller", sort=False):
        v = g[metric].to_numpy(dtype=float)
        d = describe(v, seed=seed)
        out.append({"controller": c, "n": len(g), "failed": int((~g["completed"]).sum()), **d})
    return sorted(out, key=lambda r: (r["median"], r["mean"]))


AT_BOUND = 0.02
"""A tuned gain within this share of its search range (log10 range for a log-scaled gain) of a bound is
flagged: the optimum may lie outside the range searched."""


def at_bounds(tuned_gains: str, bounds) -> list[str]:
    """The gains of ``tuned_gains`` ("name=value;...") that sit at a search bound, as "name (lo|hi)"."""
    vals = dict(kv.split("=") for kv in tuned_gains.split(";") if kv)
    out = []
    for b in bounds:
        if b.name not in vals:
            continue
        lo, hi = b.search_bounds
        u = b.to_search(float(vals[b.name]))
        if u - lo <= AT_BOUND * (hi - lo):
            out.append(f"{b.name} (lower {b.lo:g})")
        elif hi - u <= AT_BOUND * (hi - lo):
            out.append(f"{b.name} (upper {b.hi:g})")
    return out


def _tuned_rows(d: Path, measures, bounds: dict) -> list[list]:
    import pandas as pd

    rows = []
    for m in measures:
        t = pd.read_csv(d / "tune" / m.name / "tuned.csv")
        for r in t.itertuples():
            within = abs(r.effort_over_budget - 1.0) <= 0.1
            edge = at_bounds(r.tuned_gains, bounds.get(r.controller, ()))
            rows.append([m.name, r.controller, r.tuned_gains.replace(";", ", "), _g(r.objective, "m"),
                         f"{_g(r.effort)} ({r.effort_over_budget:.0%})", "yes" if within else "no",
                         ", ".join(edge) or "-", _g(r.saturated_fraction), _g(r.loop_gain),
                         _g(r.default_cost, "m"), r.n_evals])
    return rows


def off_budget(d: Path, measure: str) -> dict[str, str]:
    """Laws whose tuned effort is not within 10 % of the measure's budget -> a label such as
    ``"effort 204 % of budget"`` (a ranking that includes them compares unequal effort, and says so)."""
    import pandas as pd

    t = pd.read_csv(d / "tune" / measure / "tuned.csv")
    return {r.controller: f"effort {r.effort_over_budget:.0%} of budget" for r in t.itertuples()
            if abs(r.effort_over_budget - 1.0) > 0.1}


def _law(name: str, off: dict) -> str:
    return f"{name} ({off[name]})" if name in off else name


def _best_verdict(where: str, rk: list[dict], off: dict) -> str:
    """The lowest median among the laws at the budget, and the overall lowest if that law is off budget."""
    fair = [r for r in rk if r["controller"] not in off]
    if not fair:
        return (f"{where}: no law is within 10 % of the effort budget; the lowest median `{METRIC}` is "
                f"{rk[0]['controller']}'s ({_g(rk[0]['median'], 'm')}, {off[rk[0]['controller']]}), at unequal effort.")
    txt = f"{where}: the lowest median `{METRIC}` is **{fair[0]['controller']}**'s ({_g(fair[0]['median'], 'm')})"
    if rk and rk[0]["controller"] in off:
        txt += (f" among the laws within 10 % of the effort budget; {rk[0]['controller']} "
                f"({off[rk[0]['controller']]}) is lower still ({_g(rk[0]['median'], 'm')}) at unequal effort")
    return txt + "."


def _paired_rows(df, proposed: str, others, on=None, seed=0, off=None) -> list[list]:
    rows = []
    for o in others:
        res = paired_table(df, "controller", proposed, o, METRIC, seed=seed, on=on)
        verdict = ("better" if beats(res) else
                   "worse" if beats(paired_table(df, "controller", o, proposed, METRIC, seed=seed, on=on))
                   else "no significant difference")
        rows.append([f"{proposed} / {_law(o, off or {})}", res["n_pairs"], _g(res["median_ratio"]),
                     f"[{_g(res['ratio_ci_lo'])}, {_g(res['ratio_ci_hi'])}]", _g(res["wilcoxon_p"]), verdict])
    return rows


FUZZY_OFF = "afsmc-dob, fuzzy off (asmc-dob with its gains)"
"""The fair comparison's ablation variant that removes the fuzzy term and keeps afsmc-dob's tuned gains."""


def fuzzy_off_ratio(fair: Path, monte_carlo: bool = False) -> float | None:
    """Median over the test scenarios (or, ``monte_carlo``, the Monte Carlo draws) of
    |rms y_L(fuzzy off) / rms y_L(afsmc-dob) - 1| (None without those runs)."""
    import pandas as pd

    p = fair / "ablations" / "runs.csv"
    if not p.exists():
        return None
    d = pd.read_csv(p)
    if "variant" not in d or FUZZY_OFF not in set(d.variant) or "afsmc-dob" not in set(d.variant):
        return None
    mc = d.test.astype(str).str.startswith(MC_TEST_PREFIX)
    d = d[mc] if monte_carlo else d[~mc]
    a = d[d.variant == "afsmc-dob"].set_index("test")["rms_y_l_m"]
    b = d[d.variant == FUZZY_OFF].set_index("test")["rms_y_l_m"]
    both = a.index.intersection(b.index)
    if not len(both):
        return None
    return float((b[both] / a[both] - 1.0).abs().median())


def write_fair_report(spec, d: Path) -> Path:
    """report.md and figures of the fair comparison in ``d``."""
    d = Path(d)
    ms = spec.tune.measures
    L = [f"# {spec.name}: a fair comparison of lateral controllers\n",
         f"Generated by `lateral-study fair {spec.path.name}` from the tables in this folder; every number "
         "below is read from them. " + spec.description + "\n",
         "## What \"fair\" means here\n",
         f"- Every law's gains were tuned (`lateral-study tune`, differential evolution, seed {spec.tune.seed}, "
         f"{spec.tune.maxiter} generations of {spec.tune.popsize} x (number of gains)) to minimise the mean "
         f"`{spec.tune.cost}` over {len(spec.tune.train)} training scenarios ("
         + ", ".join(n for n, _ in spec.tune.train) + ") subject to **one effort budget shared by all laws**, "
         f"each law's discrete-time stability bound, at most {spec.tune.max_saturated_fraction:.0%} saturated "
         f"control periods and max |e_y| <= {spec.tune.max_e_y_allowed_m:g} m (penalised beyond).",
         "- Two effort measures, each its own tuning: " + "; ".join(
             f"`{m.name}`: mean `{m.metric}` <= {m.budget:g}" + (" with sensor noise on (" + ", ".join(
                 f"{k} = {v:g}" for k, v in m.noise) + ")" if m.noise else "") for m in ms)
         + ". `rms_delta_fb_rate_radps` is the rms rate of delta - delta_ff, the steering beyond the "
           "road's feed-forward kappa (L + K_v v^2): on a curvy road the total steering rate is dominated by "
           "that feed-forward and would not bind for boundary-layer laws.",
         "- The ranking is measured on **held-back test scenarios** (" + ", ".join(n for n, _ in spec.tests)
         + "), never on the training set, each without and with sensor noise (" + ", ".join(
             f"{k} = {v:g}" for k, v in spec.noise.items()) + "), and on a Monte Carlo set of "
         f"{spec.mc_n} draws (seed {spec.mc_seed}) of " + ", ".join(
             f"`{k}` ~ {dist}({a:g}, {b:g})" for k, (dist, a, b) in spec.mc_sample.items())
         + ", the same draws for every law (paired).",
         f"- Lateral error: `{METRIC}` (the controlled look-ahead error y_L; e_y is in the tables too). "
         "Runs without traffic run offline (the kernel alone, no SUMO); SUMO would only add the traffic.",
         f"- Statistics: mean [95 % bootstrap interval], paired comparisons by the median of the per-pair ratio "
         f"with its bootstrap interval and the Wilcoxon signed-rank p; \"better\" needs the interval below 1 and "
         f"p < {ALPHA}.\n"]
    L.append("## Tuned gains and the effort they use (training set)\n")
    L.append(markdown_table(["measure", "law", "tuned gains", "training cost", "effort (of budget)", "within 10 %",
                  "at a search bound", "saturated", "loop gain", "default gains' cost", "candidates"],
                 _tuned_rows(d, ms, spec.tune.bounds)))
    L.append("\nA law that ends well below its budget found no lower cost with more effort inside its bounds "
             "and its discrete-time bound; one above it pays the penalty (10 m per 100 %). A gain \"at a "
             f"search bound\" (within {AT_BOUND:.0%} of its range) means the optimum may lie outside the range "
             "searched: widen `[tune.bounds.<law>]` to know.\n")
    verdicts = _test_section(spec, d, L)
    _mc_section(spec, d, L, verdicts)
    _ablation_section(spec, d, L)
    for mc_, where in ((False, "test scenarios"), (True, "Monte Carlo draws")):
        fuzzy = fuzzy_off_ratio(d, monte_carlo=mc_)
        if fuzzy is not None:
            verdicts.append(f"- Ablation: afsmc-dob with its fuzzy term off (asmc-dob with afsmc-dob's tuned "
                            f"gains) differs from afsmc-dob by a median {fuzzy:.1%} on the {where}: that much of a "
                            f"difference between the two laws there is the fuzzy term's, the rest comes from the "
                            "gains their tunings found.")
    L.append("\n## Verdict\n")
    L += verdicts
    p = d / "report.md"
    atomic_write_text(p, "\n".join(L) + "\n")
    return p


def _test_section(spec, d: Path, L: list) -> list[str]:
    df = read_runs(d / "test")
    verdicts = []
    L.append("## Ranking on the test set\n")
    for m in spec.tune.measures:
        off = off_budget(d, m.name)
        for noise in ("off", "on"):
            sub = df[(df.measure == m.name) & (df.noise == noise)]
            rk = ranking(sub)
            L.append(f"### Gains of measure `{m.name}`, sensor noise {noise}\n")
            rows = []
            for r in rk:
                g = sub[sub.controller == r["controller"]]
                rows.append([_law(r["controller"], off), r["n"], r["failed"], _g(r["median"]), _ci(g[METRIC]),
                             _ci(g["max_abs_e_y_m"]), _ci(g["rms_delta_fb_rate_radps"]), _ci(g["rms_delta_rate_radps"])])
            L.append(markdown_table(["law", "runs", "failed", f"median {METRIC}", f"mean {METRIC} [CI]", "max |e_y| [CI]",
                          "rms fb rate [CI]", "rms delta rate [CI]"], rows))
            L.append("")
        sub = df[df.measure == m.name]
        others = [c for c in spec.tune.controllers if c != spec.proposed]
        L.append(f"Paired on the test set (measure `{m.name}`, matched on test scenario and noise): "
                 f"{spec.proposed} against each law, ratio of `{METRIC}`.\n")
        L.append(markdown_table(["pair", "pairs", "median ratio", "95 % CI", "Wilcoxon p", "verdict"],
                     _paired_rows(sub, spec.proposed, others, on=["test", "noise"], off=off)))
        L.append("")
        verdicts.append("- " + _best_verdict(f"Measure `{m.name}`, test set (noise off and on together)",
                                             ranking(sub), off))
        plot_groups(sub, ["controller"], d / "figures" / f"test_{m.name}_{METRIC}.png", METRIC)
        L.append(f"![test set, {m.name}](figures/test_{m.name}_{METRIC}.png)\n")
    verdicts += _paper_verdict(df[df.measure == spec.tune.measures[0].name], "test set", ["test", "noise"])
    return verdicts


def _paper_verdict(df, where: str, on) -> list[str]:
    have = [c for c in PAPER_ORDER if c in set(df.controller)]
    if len(have) < 2:
        return []
    out = []
    for i in range(len(have) - 1):
        a, b = have[i], have[i + 1]
        res = paired_table(df, "controller", a, b, METRIC, on=on)
        rev = paired_table(df, "controller", b, a, METRIC, on=on)
        if beats(res):
            word = f"holds: {a} is better than {b}"
        elif beats(rev):
            word = f"reversed: {b} is better than {a}"
        else:
            word = f"not supported: {a} and {b} do not differ significantly"
        out.append(f"- The paper's ranking {a} > {b} on the {where} ({res['n_pairs']} pairs): {word} (median "
                   f"ratio {a}/{b} {_g(res['median_ratio'])} [{_g(res['ratio_ci_lo'])}, {_g(res['ratio_ci_hi'])}], "
                   f"p = {_g(res['wilcoxon_p'])}).")
    return out


def _mc_section(spec, d: Path, L: list, verdicts: list) -> None:
    if not spec.mc_n or not (d / "monte_carlo" / "runs.csv").exists():
        return
    df = read_runs(d / "monte_carlo")
    L.append(f"## Monte Carlo ({spec.mc_n} draws, gains of measure `{spec.tune.measures[0].name}`)\n")
    off = off_budget(d, spec.tune.measures[0].name)
    rows = []
    for r in ranking(df):
        g = df[df.controller == r["controller"]]
        rows.append([_law(r["controller"], off), r["n"], r["failed"], _g(r["median"]), _ci(g[METRIC]), _ci(g["max_abs_e_y_m"]),
                     _ci(g["rms_delta_fb_rate_radps"])])
    L.append(markdown_table(["law", "draws", "failed", f"median {METRIC}", f"mean {METRIC} [CI]", "max |e_y| [CI]",
                  "rms fb rate [CI]"], rows))
    L.append("")
    others = [c for c in spec.tune.controllers if c != spec.proposed]
    L.append(f"Paired over the draws: {spec.proposed} against each law.\n")
    L.append(markdown_table(["pair", "pairs", "median ratio", "95 % CI", "Wilcoxon p", "verdict"],
                 _paired_rows(df, spec.proposed, others, on=["draw"], off=off)))
    plot_groups(df, ["controller"], d / "figures" / f"monte_carlo_{METRIC}.png", METRIC)
    L.append(f"\n![Monte Carlo](figures/monte_carlo_{METRIC}.png)\n")
    verdicts.append("- " + _best_verdict("Monte Carlo", ranking(df), off))
    verdicts += _paper_verdict(df, "Monte Carlo set", ["draw"])


def _ablation_section(spec, d: Path, L: list) -> None:
    if not spec.ablations or not (d / "ablations" / "runs.csv").exists():
        return
    df = read_runs(d / "ablations")
    L.append("## Ablations (gains of the first measure; each variant on the test scenarios without noise and "
             "the ablation scenarios)\n")
    is_mc = df.test.astype(str).str.startswith(MC_TEST_PREFIX)
    mc, df = df[is_mc], df[~is_mc]
    tests = list(dict.fromkeys(df.test))
    rows = []
    for v, g in df.groupby("variant", sort=False):
        cells = [v]
        for t in tests:
            r = g[g.test == t]
            if r.empty:
                cells.append("-")
                continue
            r = r.iloc[0]
            cells.append(_g(r[METRIC]) + ("" if r["completed"] else f" (failed {_g(r['failure_time_s'], 's')})"))
        if len(mc):
            m = mc[mc.variant == v]
            cells.append(f"{_g(float(m[METRIC].median()))} ({int((~m.completed.astype(bool)).sum())} failed)"
                         if len(m) else "-")
        rows.append(cells)
    head = [f"{t}: {METRIC}" for t in tests] + ([f"Monte Carlo ({mc.test.nunique()} draws): median"] if len(mc) else [])
    L.append(markdown_table(["variant", *head], rows))
    L.append("")
    mc_vars = list(dict.fromkeys(mc.variant))
    if spec.proposed in mc_vars and len(mc_vars) > 1:
        L.append(f"Paired over the Monte Carlo draws (the same draws as the Monte Carlo stage): {spec.proposed} "
                 "against each variant run on them.\n")
        pr = []
        for o in (v for v in mc_vars if v != spec.proposed):
            res = paired_table(mc, "variant", spec.proposed, o, METRIC, on=["test"])
            pr.append([f"{spec.proposed} / {o}", res["n_pairs"], _g(res["median_ratio"]),
                       f"[{_g(res['ratio_ci_lo'])}, {_g(res['ratio_ci_hi'])}]", _g(res["wilcoxon_p"])])
        L.append(markdown_table(["pair", "pairs", "median ratio", "95 % CI", "Wilcoxon p"], pr))
        L.append("")


__all__ = ["write_fair_report", "ranking", "beats"]
