"""Replicated tuning: every law tuned by several optimiser seeds at several effort budgets, each end point
polished; the law, not one tuning run, is what a comparison then compares.

For each controller of ``[tune]``, each budget of the measure (``budgets = [...]``: the law's
error-against-effort front) and each seed of ``seeds = [...]``, the differential evolution of
:mod:`sumo_bridge.studies.tune` searches the gains (its end point: **de**), and a bounded Nelder-Mead from
that end point minimises the same penalised objective J for at most ``polish_maxfev`` more evaluations
(its end point: **polished**; the DE point if nothing better was found). J carries the budget penalty
(10 m per 100 % over), so the polish keeps the effort budget as the search did.

The Nelder-Mead is :func:`nelder_mead` (scipy's coefficients and order of steps, points clipped into the
search box as scipy's bounded variant does), written as a generator so the polishes of all seeds of one
law and budget advance together: each step's points are evaluated in one batch on the worker pool.

Every training run goes to the measure's one journal (``runs.jsonl``): a run depends on the gains and the
training scenario only, not on the seed or the budget, so the seeds and budgets share it, and an
interrupted tune replays to the same bytes. Outputs in ``DIR/<measure>/``: ``evaluations.csv`` (every
candidate, with its controller, budget, seed and phase), ``endpoints.csv`` (one row per end point:
controller, budget, seed, kind de|polished, gains, ``gains_id``, training cost and effort),
``gains/<controller>/b<budget>_s<seed>_<kind>.toml``, and, for ``run --scenario`` and ``tuned.csv``'s
readers, the reference budget's best polished end point per law (``gains/<controller>.toml``,
``tuned.csv``), and ``convergence.png``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..sim.results import atomic_write_text, csv_text

RHO, CHI, PSI, SIGMA = 1.0, 2.0, 0.5, 0.5  # Nelder-Mead: reflection, expansion, contraction, shrink
STEP = 0.05  # the initial simplex: 5 % of each gain's search range (of log10 g for a log-scaled gain)
XATOL = 1e-3  # the simplex has converged: every vertex within this (search units) of the best ...
FATOL = 1e-5  # ... and every cost within this share of the best's


def nelder_mead(x0, lo, hi, maxfev: int, step=None):
    """A bounded Nelder-Mead as a generator: it yields a list of points (search space, clipped into
    [lo, hi]) and is sent their costs; it returns (x_best, f_best, n_evaluations) when ``maxfev`` costs
    have been spent or the simplex has converged. The first batch is the initial simplex (x0 and one
    vertex per coordinate, ``step`` from it: away from the nearer bound)."""
    x0, lo, hi = (np.asarray(v, dtype=float) for v in (x0, lo, hi))
    n = x0.size
    step = STEP * (hi - lo) if step is None else np.asarray(step, dtype=float)

    def clip(x):
        return np.minimum(np.maximum(x, lo), hi)

    sim = [x0.copy()]
    for i in range(n):
        v = x0.copy()
        v[i] = v[i] + step[i] if v[i] + step[i] <= hi[i] else v[i] - step[i]
        sim.append(clip(v))
    fs = list((yield [s.copy() for s in sim]))
    nfev = n + 1
    while nfev < maxfev:
        order = sorted(range(n + 1), key=lambda k: (fs[k], k))
        sim, fs = [sim[k] for k in order], [fs[k] for k in order]
        spread_x = max(float(np.max(np.abs(s - sim[0]))) for s in sim[1:])
        spread_f = max(abs(f - fs[0]) for f in fs[1:])
        if spread_x <= XATOL and spread_f <= FATOL * max(abs(fs[0]), 1e-12):
            break
        xbar = np.add.reduce(sim[:-1], 0) / n  # scipy's formulas, term for term (the same floating point)
        xr = clip((1 + RHO) * xbar - RHO * sim[-1])
        (fr,) = yield [xr]
        nfev += 1
        if fr < fs[0]:
            if nfev >= maxfev:
                sim[-1], fs[-1] = xr, fr
                break
            xe = clip((1 + RHO * CHI) * xbar - RHO * CHI * sim[-1])
            (fe,) = yield [xe]
            nfev += 1
            sim[-1], fs[-1] = (xe, fe) if fe < fr else (xr, fr)
            continue
        if fr < fs[-2]:
            sim[-1], fs[-1] = xr, fr
            continue
        if nfev >= maxfev:
            break
        outside = fr < fs[-1]
        xc = clip((1 + PSI * RHO) * xbar - PSI * RHO * sim[-1]) if outside else clip((1 - PSI) * xbar + PSI * sim[-1])
        (fc,) = yield [xc]
        nfev += 1
        if (fc <= fr) if outside else (fc < fs[-1]):
            sim[-1], fs[-1] = xc, fc
            continue
        if nfev + n > maxfev:
            break
        shrunk = [clip(sim[0] + SIGMA * (s - sim[0])) for s in sim[1:]]
        fsh = yield [s.copy() for s in shrunk]
        nfev += n
        sim[1:], fs[1:] = shrunk, list(fsh)
    k = min(range(n + 1), key=lambda j: (fs[j], j))
    return sim[k], fs[k], nfev


def drive(gens: list, evaluate) -> tuple[list, list[int]]:
    """Advance generators of :func:`nelder_mead` together: each round, the points all of them ask for are
    evaluated in one call (``evaluate(points) -> costs``). Returns each generator's result and, for every
    evaluated point in order, the index of the generator that asked for it."""
    results: list = [None] * len(gens)
    owner: list[int] = []
    asks = {i: next(g) for i, g in enumerate(gens)}
    while asks:
        order = sorted(asks)
        points = [p for i in order for p in asks[i]]
        owner += [i for i in order for _p in asks[i]]
        costs = evaluate(points)
        nxt, at = {}, 0
        for i in order:
            k = len(asks[i])
            try:
                nxt[i] = gens[i].send(list(costs[at:at + k]))
            except StopIteration as stop:
                results[i] = stop.value
            at += k
        asks = nxt
    return results, owner


def gains_id(ctrl: str, gains: dict) -> str:
    """A short, stable id of a gain set (the key of the test stage's runs)."""
    key = repr([ctrl, sorted((k, float(v).hex()) for k, v in gains.items())])
    return hashlib.sha1(key.encode()).hexdigest()[:12]


def _endpoint(ctrl: str, budget: float, seed: int, kind: str, b: dict, r: dict, n_evals: int) -> dict:
    return {"controller": ctrl, "budget": float(budget), "seed": int(seed), "kind": kind, "gains": b["gains"],
            "gains_id": gains_id(ctrl, b["gains"]), "cost": b["cost"], "objective": b["objective"],
            "effort": b["effort"], "saturated_fraction": b["saturated_fraction"],
            "rate_limited_fraction": b.get("rate_limited_fraction", math.nan), "loop_gain": b["loop_gain"],
            "n_failed": b["n_failed"], "n_evals": n_evals, "default_cost": r["default_cost"],
            "default_gains": r["default_gains"]}


def tune_law_budget(spec, m, ctrl: str, budget: float, seeds, pool, journal: dict, d: Path, bar,
                    early_stop: bool = True):
    """One law at one budget: a DE per seed, then their polishes batched. Returns (end points, evaluations).
    ``early_stop``: the DEs stop hopeless trials early (exact: docs/studies.md); the polish runs every
    candidate in full (Nelder-Mead compares with more than one value, so a bound would not be exact)."""
    from .tune import _Tuner

    mb = dataclasses.replace(m, budget=float(budget))
    des, evals = [], []
    for seed in seeds:
        t = _Tuner(dataclasses.replace(spec, seed=int(seed)), mb, ctrl, pool, journal, d, bar, early_stop=early_stop)
        r = t.run()
        des.append((int(seed), r))
        evals += [{**e, "budget": float(budget), "seed": int(seed), "phase": "de", "eval": i}
                  for i, e in enumerate(t.evals)]
    polish = _Tuner(spec, mb, ctrl, pool, journal, d, bar, early_stop=False)
    lo = np.array([b.search_bounds[0] for b in polish.bounds])
    hi = np.array([b.search_bounds[1] for b in polish.bounds])
    maxfev = int(spec.polish_maxfev)
    mine: dict[int, list] = {k: [] for k in range(len(des))}
    if maxfev > len(polish.bounds):
        gens = [nelder_mead([b.to_search(r["best"]["gains"][b.name]) for b in polish.bounds], lo, hi, maxfev)
                for _seed, r in des]
        _res, owner = drive(gens, polish.evaluate)
        for e, k in zip(polish.evals, owner):
            mine[k].append(e)
    out = []
    for k, (seed, r) in enumerate(des):
        evals += [{**e, "budget": float(budget), "seed": seed, "phase": "polish", "eval": i}
                  for i, e in enumerate(mine[k])]
        best = min(mine[k], key=lambda e: e["cost"]) if mine[k] else None
        pol = best if (best is not None and best["cost"] < r["best"]["cost"]) else r["best"]
        out.append(_endpoint(ctrl, budget, seed, "de", r["best"], r, r["n_evals"]))
        out.append(_endpoint(ctrl, budget, seed, "polished", pol, r, r["n_evals"] + len(mine[k])))
    return out, evals


def reference_weights(spec, m, pool, journal: dict, d: Path) -> tuple[float, ...]:
    """w_i = mean_j(R_j) / R_i from the reference law's cost R_i (default gains) on each training scenario
    under measure ``m`` (its runs go to the journal like any candidate's); () without a reference."""
    from .tune import _Tuner

    if not spec.reference:
        return ()
    t = _Tuner(spec, m, spec.reference, pool, journal, d, None, bounds=())
    t.evaluate([np.zeros(0)])
    costs = [journal[t._key({}, i)].get(spec.cost, math.nan) for i in range(len(spec.train))]
    done = [journal[t._key({}, i)].get("completed") for i in range(len(spec.train))]
    if not all(done) or not all(c == c and c > 0 for c in costs):
        names = [n for (n, _o), ok in zip(spec.train, done) if not ok]
        raise UserError(f"{spec.path}: [tune] reference = {spec.reference!r}: its default gains do not complete "
                        f"every training scenario ({', '.join(names) or 'zero cost'}): choose another reference law")
    mean = float(np.mean(costs))
    w = tuple(mean / c for c in costs)
    atomic_write_text(d / "weights.csv", csv_text(["scenario", "reference", "reference_cost", "weight"],
                                                  [[n, spec.reference, c, wi] for (n, _o), c, wi in
                                                   zip(spec.train, costs, w)]))
    return w


def run_replicated_tune(spec, out: Path, measure: str | None = None, controllers=None, workers: int | None = None,
                        resume: bool = False, progress: bool = True, early_stop: bool = True) -> dict:
    """Tune every controller x budget x seed of the spec under one measure into ``out/<measure>/``
    (``early_stop``: :func:`tune_law_budget`)."""
    from .pool import WorkerPool
    from .tune import open_tune

    m, ctrls, d, journal, workers, bar = open_tune(spec, out, measure, controllers, workers, resume, progress)
    endpoints, evals = [], []
    session = _start_session(d, workers)
    try:
        with WorkerPool(workers) as pool:
            spec = dataclasses.replace(spec, weights=reference_weights(spec, m, pool, journal, d))
            for c in ctrls:
                for b in m.front:
                    if bar is not None:
                        bar.set_postfix_str(f"{c} @ {b:g}", refresh=False)
                    ep, ev = tune_law_budget(spec, m, c, b, spec.replicates, pool, journal, d, bar, early_stop)
                    endpoints += ep
                    evals += [{"controller": c, **e} for e in ev]
                    write_outputs(spec, m, d, endpoints, evals)
    finally:
        if bar is not None:
            bar.close()
        _finish_session(d, session, len(journal))
    return {"dir": d, "measure": m, "endpoints": endpoints}


def _now() -> str:
    from datetime import datetime, timezone

    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def _start_session(d: Path, workers: int) -> dict:
    """Append this session to ``sessions.json`` (wall time is kept there, never in a table)."""
    import json

    p = d / "sessions.json"
    try:
        doc = json.loads(p.read_text()) if p.exists() else {"sessions": []}
    except (OSError, ValueError):
        doc = {"sessions": []}
    s = {"started_utc": _now(), "workers": workers}
    doc["sessions"].append(s)
    atomic_write_text(p, json.dumps(doc, indent=1) + "\n")
    return s


def _finish_session(d: Path, session: dict, n_runs: int) -> None:
    import json

    p = d / "sessions.json"
    doc = json.loads(p.read_text())
    doc["sessions"][-1] = {**session, "finished_utc": _now(), "journal_runs": n_runs}
    atomic_write_text(p, json.dumps(doc, indent=1) + "\n")


# ------------------------------------------------------------------------------------------- outputs
def _gstr(g: dict) -> str:
    return ";".join(f"{k}={v:.6g}" for k, v in g.items())


ENDPOINT_COLS = ("controller", "budget", "seed", "kind", "gains_id", "gains", "cost", "objective", "effort",
                 "effort_over_budget", "saturated_fraction", "rate_limited_fraction", "loop_gain", "n_failed",
                 "n_evals")
EVAL_COLS = ("controller", "budget", "seed", "phase", "eval", "gains", "loop_gain", "cost", "objective", "effort",
             "saturated_fraction", "rate_limited_fraction", "n_failed", "skipped")


def reference_best(endpoints: list[dict], ctrl: str, budget: float) -> dict | None:
    """The polished end point of lowest training cost at ``budget`` (ties: the lowest seed)."""
    mine = [e for e in endpoints if e["controller"] == ctrl and e["kind"] == "polished"
            and math.isclose(e["budget"], budget, rel_tol=1e-12)]
    return min(mine, key=lambda e: (e["cost"], e["seed"])) if mine else None


def write_outputs(spec, m, d: Path, endpoints: list[dict], evals: list[dict]) -> None:
    """endpoints.csv, evaluations.csv, the gains files, tuned.csv and convergence.png so far."""
    from .tune import gains_toml, plot_convergence

    rows = [[e["controller"], e["budget"], e["seed"], e["kind"], e["gains_id"], _gstr(e["gains"]), e["cost"],
             e["objective"], e["effort"], e["effort"] / e["budget"], e["saturated_fraction"],
             e["rate_limited_fraction"], e["loop_gain"],
             e["n_failed"], e["n_evals"]] for e in endpoints]
    atomic_write_text(d / "endpoints.csv", csv_text(list(ENDPOINT_COLS), rows))
    erows = [[e["controller"], e["budget"], e["seed"], e["phase"], e["eval"], _gstr(e["gains"]), e["loop_gain"],
              e["cost"], e["objective"], e["effort"], e["saturated_fraction"], e.get("rate_limited_fraction", math.nan),
              e["n_failed"], e["skipped"]]
             for e in evals]
    atomic_write_text(d / "evaluations.csv", csv_text(list(EVAL_COLS), erows))
    for e in endpoints:
        mb = dataclasses.replace(m, budget=e["budget"])
        p = d / "gains" / e["controller"] / f"b{e['budget']:.6g}_s{e['seed']}_{e['kind']}.toml"
        p.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(p, gains_toml(spec, mb, e["controller"], e["gains"], e))
    tuned_cols = ["controller", "tuned_gains", "default_gains", "cost", "objective", "effort", "budget",
                  "effort_over_budget", "saturated_fraction", "loop_gain", "n_failed", "default_cost", "n_evals",
                  "seed"]
    tuned, results = [], {}
    for c in dict.fromkeys(e["controller"] for e in endpoints):
        b = reference_best(endpoints, c, m.budget)
        if b is None:
            continue
        tuned.append([c, _gstr(b["gains"]), _gstr(b["default_gains"]), b["cost"], b["objective"], b["effort"],
                      m.budget, b["effort"] / m.budget, b["saturated_fraction"], b["loop_gain"], b["n_failed"],
                      b["default_cost"], b["n_evals"], b["seed"]])
        atomic_write_text(d / "gains" / f"{c}.toml", gains_toml(spec, m, c, b["gains"], b))
        results[c] = {"evals": [e for e in evals if e["controller"] == c and math.isclose(e["budget"], m.budget)
                                and e["seed"] == b["seed"]]}
    atomic_write_text(d / "tuned.csv", csv_text(tuned_cols, tuned))
    if results:
        plot_convergence(results, d / "convergence.png", m)


__all__ = ["nelder_mead", "drive", "gains_id", "tune_law_budget", "run_replicated_tune", "reference_best",
           "write_outputs", "ENDPOINT_COLS"]
