"""Equal-effort tuning: ``lateral-study tune SPEC --out DIR``.

For each controller of the spec's ``[tune]`` table, search its gains (bounds per gain in
``[tune.bounds.<controller>]``; every other gain keeps the law's default for the configuration) to minimise

    J(theta) = mean_i [ w_i cost_i + P max(0, max|e_y|_i / e_allowed - 1) + F (1 - completed_i) ]    [m]
             + P max(0, E/B - 1) + P max(0, S/S_max - 1)

over the *training* scenarios i (``[[tune.train]]``, each a set of overrides of ``[scenario]``), where
``cost`` is a summary metric (default ``rms_y_l_m``), e_allowed the largest CG error that costs nothing
extra (default 0.5 m: holding y_L leaves a CG offset L_s beta in turns that no gain removes, so max |e_y|
is a constraint, not a target), F the cost of a run that does not complete (10 m), E the mean over the training runs of the budgeted
effort measure (``[[tune.measure]]``: a summary metric, e.g. ``rms_delta_fb_rate_radps``, and its budget B,
optionally with sensor noise on), S the mean saturated fraction and P = 10 m per 100 % over a budget: the
optimum sits on the budget when more effort would help, which is what "tuned to the same control effort"
means. A candidate outside the law's discrete-time bound (``ControllerSpec.loop_gain`` >= 2 on any
training scenario) is not simulated; it costs F + P (loop gain / 2).

The weights w_i are 1 unless ``reference = "<law>"`` names a law: then w_i = mean_j(R_j) / R_i with R_i
that law's cost (default gains) on training scenario i, so that every scenario weighs the same relative to
what it costs a fixed baseline (a scenario whose errors are ten times larger does not dominate J) and J
keeps its unit (for the reference law it is the plain mean). Replicated tunings (``seeds``, the measure's
``budgets``, a Nelder-Mead ``polish_maxfev``) are :mod:`sumo_bridge.studies.replicates`.

The optimiser is scipy's ``differential_evolution`` (seeded, ``updating="deferred"``, no polish), in
log10 of every gain whose bounds span a factor of 10 or more; the law's default gains (clipped into the
bounds) are one member of the first population, so the result is never worse than the default on the
training set. Each generation is evaluated on the one worker pool (:class:`~sumo_bridge.studies.pool.
WorkerPool`, the work of :func:`sumo_bridge.runner.execute_task`); scenarios without traffic run offline (the kernel alone, no SUMO: their lateral errors are
those of a SUMO run, which only adds the traffic) and the outputs say so.

Outputs in ``DIR/<measure>/``: ``evaluations.csv`` (every candidate: gains, cost, effort, saturation, loop
gain), ``runs.jsonl`` (every finished training run, the resume journal), ``gains/<controller>.toml`` (a
scenario file ``run --scenario`` and ``batch --tuned`` accept), ``tuned.csv`` (per controller: the tuned
gains against the defaults on the training set) and ``convergence.png``. An interrupted tune resumes from
the journal (``--resume``) and, the optimiser being deterministic for its seed, ends byte-identical to an
uninterrupted one.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..runner import RunTask, TaskResult
from ..sim.results import SUMMARY_METRICS, atomic_write_text, csv_text
from ..sim.scenario import Scenario, read_toml, scenario_from_mapping

PENALTY_M = 10.0  # P: cost per 100 % over a budget [m]
KEEP = ("completed", "end_reason", "failure_reason", "rms_e_y_m", "max_abs_e_y_m", "rms_y_l_m", "max_abs_y_l_m",
        "rms_delta_rad", "rms_delta_rate_radps", "rms_delta_fb_rad", "rms_delta_fb_rate_radps", "tv_delta_radps",
        "saturated_fraction", "rate_limited_fraction", "cmd_reversals_per_s", "mean_cmd_p2p_rad", "t_end_s", "max_sumo_drift_m",
        "collisions")


@dataclass(frozen=True)
class Bound:
    name: str
    lo: float
    hi: float
    log: bool

    def to_gain(self, u: float) -> float:
        return float(10.0 ** u) if self.log else float(u)

    def to_search(self, g: float) -> float:
        g = min(max(g, self.lo), self.hi)
        return math.log10(g) if self.log else g

    @property
    def search_bounds(self) -> tuple[float, float]:
        return (math.log10(self.lo), math.log10(self.hi)) if self.log else (self.lo, self.hi)


@dataclass(frozen=True)
class Measure:
    """A budgeted effort measure: the training mean of ``metric`` must stay within ``budget``."""

    name: str
    metric: str
    budget: float  # the reference budget (the front's middle; what a single tune tunes to)
    noise: tuple = ()  # ((scenario noise field, std), ...) switched on in the training runs
    budgets: tuple = ()  # the budgets of the law's error-against-effort front (default: (budget,))

    @property
    def front(self) -> tuple[float, ...]:
        return self.budgets or (self.budget,)


@dataclass(frozen=True)
class TuneSpec:
    """A validated ``[tune]`` table (:func:`load_tune_spec`): the base scenario, the controllers and their
    gain bounds, the training scenarios, the budgeted measures, the cost and the optimiser's settings."""

    path: Path
    name: str
    base: dict
    controllers: tuple[str, ...]
    bounds: dict  # controller -> tuple[Bound, ...]
    train: tuple[tuple[str, dict], ...]  # (name, overrides)
    measures: tuple[Measure, ...]
    cost: str = "rms_y_l_m"
    max_e_y_allowed_m: float = 0.5
    failure_cost_m: float = 10.0
    max_saturated_fraction: float = 0.05
    seed: int = 0
    maxiter: int = 12
    popsize: int = 5
    seeds: tuple = ()  # the optimiser seeds of replicated tunings (default: (seed,))
    polish_maxfev: int = 0  # evaluations of the Nelder-Mead polish after each DE (0: no polish)
    reference: str = ""  # a law whose default gains weigh the training scenarios ("": equal weights)
    weights: tuple = ()  # one per training scenario, from ``reference`` (set when the tune starts)

    @property
    def replicates(self) -> tuple[int, ...]:
        return self.seeds or (self.seed,)

    def is_replicated(self, measure: str | None = None) -> bool:
        """Several seeds, several budgets or a polish: :mod:`sumo_bridge.studies.replicates` tunes it."""
        return len(self.replicates) > 1 or len(self.measure(measure).front) > 1 or self.polish_maxfev > 0

    def measure(self, name: str | None) -> Measure:
        if name is None:
            return self.measures[0]
        for m in self.measures:
            if m.name == name:
                return m
        raise UserError(f"{self.path}: no [[tune.measure]] named {name!r}; have: "
                        f"{', '.join(m.name for m in self.measures)}")


# ------------------------------------------------------------------------------------------- the spec
TUNE_KEYS = ("controllers", "cost", "max_e_y_allowed_m", "failure_cost_m", "max_saturated_fraction", "seed",
             "seeds", "maxiter", "popsize", "polish_maxfev", "reference", "measure", "bounds", "train")


def load_tune_spec(path: Path) -> TuneSpec:
    """The ``[scenario]`` and ``[tune]`` tables of a spec, fully validated (no run is started)."""
    from controllers.registry import CONTROLLERS

    path = Path(path)
    doc, _ = read_toml(path, "tune spec")
    f = str(path)
    t = doc.get("tune")
    if not isinstance(t, dict):
        raise UserError(f"{f}: no [tune] table; see networks/studies/fair_comparison.toml")
    bad = sorted(set(t) - set(TUNE_KEYS))
    if bad:
        raise UserError(f"{f}: [tune]: unknown key(s) {bad}; allowed: {', '.join(TUNE_KEYS)}")
    # studies start in steady cornering unless the spec says otherwise (docs/studies.md, fair starts)
    base = {"start_state": "steady", **doc.get("scenario", {})}
    ctrls = t.get("controllers")
    if not isinstance(ctrls, list) or not ctrls or not all(isinstance(c, str) for c in ctrls):
        raise UserError(f"{f}: [tune]: controllers must be a non-empty list of names")
    for c in ctrls:
        if c not in CONTROLLERS:
            raise UserError(f"{f}: [tune]: unknown controller {c!r}; known: {', '.join(CONTROLLERS)}")
    cost = t.get("cost", "rms_y_l_m")
    if cost not in SUMMARY_METRICS:
        raise UserError(f"{f}: [tune]: cost must be a summary metric, got {cost!r}")
    train = _train(f, t.get("train"), base)
    measures = _measures(f, t.get("measure"))
    bounds = {c: _bounds(f, c, (t.get("bounds") or {}).get(c), base) for c in ctrls}
    num = {k: t[k] for k in ("max_e_y_allowed_m", "failure_cost_m", "max_saturated_fraction") if k in t}
    for k, v in num.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (v >= 0 and math.isfinite(v)):
            raise UserError(f"{f}: [tune]: {k} must be a number >= 0, got {v!r}")
    ints = {k: t[k] for k in ("seed", "maxiter", "popsize", "polish_maxfev") if k in t}
    for k, v in ints.items():
        if isinstance(v, bool) or not isinstance(v, int) or v < (1 if k in ("maxiter", "popsize") else 0):
            raise UserError(f"{f}: [tune]: {k} must be a positive integer, got {v!r}")
    seeds = t.get("seeds", [])
    if not (isinstance(seeds, list) and all(isinstance(x, int) and not isinstance(x, bool) and x >= 0 for x in seeds)
            and len(set(seeds)) == len(seeds)):
        raise UserError(f"{f}: [tune]: seeds must be a list of distinct integers >= 0, got {seeds!r}")
    ref = t.get("reference", "")
    if ref and ref not in CONTROLLERS:
        raise UserError(f"{f}: [tune]: reference must be a controller (its default gains weigh the training "
                        f"scenarios), got {ref!r}; known: {', '.join(CONTROLLERS)}")
    name = (doc.get("study") or {}).get("name", path.stem)
    return TuneSpec(path, name, dict(base), tuple(ctrls), bounds, train, measures, cost,
                    **{k: float(v) for k, v in num.items()}, **ints, seeds=tuple(seeds), reference=str(ref))


def _train(f: str, train, base: dict) -> tuple:
    if not isinstance(train, list) or not train or not all(isinstance(r, dict) for r in train):
        raise UserError(f"{f}: [[tune.train]] must list at least one training scenario (overrides of [scenario])")
    out = []
    for i, r in enumerate(train):
        r = dict(r)
        name = str(r.pop("name", f"train{i + 1}"))
        scenario_from_mapping({**base, **r}, where=f"{f}: [[tune.train]] {name}")  # validated now
        out.append((name, r))
    return tuple(out)


def _measures(f: str, ms) -> tuple[Measure, ...]:
    from ..sim.scenario import NOISE_FIELDS

    if not isinstance(ms, list) or not ms:
        raise UserError(f"{f}: [[tune.measure]] must name at least one effort measure (name, metric, budget)")
    out = []
    for m in ms:
        if not isinstance(m, dict) or set(m) - {"name", "metric", "budget", "budgets", "noise"}:
            raise UserError(f"{f}: [[tune.measure]] takes name, metric, budget, budgets and noise, got {m!r}")
        metric, budget = m.get("metric"), m.get("budget")
        if metric not in SUMMARY_METRICS:
            raise UserError(f"{f}: [[tune.measure]]: metric must be a summary metric, got {metric!r}")
        if isinstance(budget, bool) or not isinstance(budget, (int, float)) or not budget > 0:
            raise UserError(f"{f}: [[tune.measure]] {m.get('name')}: budget must be a number > 0, got {budget!r}")
        noise = m.get("noise", {})
        if not isinstance(noise, dict) or set(noise) - set(NOISE_FIELDS):
            raise UserError(f"{f}: [[tune.measure]]: noise must be a table of {', '.join(NOISE_FIELDS)}")
        budgets = m.get("budgets", [])
        if not (isinstance(budgets, list) and all(isinstance(b, (int, float)) and not isinstance(b, bool) and b > 0
                                                   for b in budgets)
                and budgets == sorted(set(budgets)) and (not budgets or budget in budgets)):
            raise UserError(f"{f}: [[tune.measure]] {m.get('name')}: budgets must be increasing numbers > 0 that "
                            f"include budget = {budget!r}, got {budgets!r}")
        out.append(Measure(str(m.get("name", metric)), metric, float(budget),
                           tuple(sorted((k, float(v)) for k, v in noise.items())), tuple(float(b) for b in budgets)))
    if len({m.name for m in out}) != len(out):
        raise UserError(f"{f}: [[tune.measure]] names must be unique")
    return tuple(out)


def _bounds(f: str, ctrl: str, table, base: dict) -> tuple[Bound, ...]:
    from controllers.registry import CONTROLLERS

    if not isinstance(table, dict) or not table:
        raise UserError(f"{f}: [tune.bounds.{ctrl}] must give at least one gain = [lo, hi]")
    gains = CONTROLLERS[ctrl].default_gains(base.get("config", "realistic"))
    names = [fl.name for fl in dataclasses.fields(gains)]
    out = []
    for k, v in table.items():
        if k not in names:
            raise UserError(f"{f}: [tune.bounds.{ctrl}]: unknown gain {k!r}; gains: {', '.join(names)}")
        if not (isinstance(v, list) and len(v) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                            for x in v) and v[0] < v[1]):
            raise UserError(f"{f}: [tune.bounds.{ctrl}]: {k} must be [lo, hi] with lo < hi, got {v!r}")
        lo, hi = float(v[0]), float(v[1])
        out.append(Bound(k, lo, hi, log=lo > 0 and hi / lo >= 10.0))
    return tuple(out)


# ------------------------------------------------------------------------------------------- evaluation
def train_scenarios(spec: TuneSpec, measure: Measure, ctrl: str, gains: dict) -> list[Scenario]:
    """The training runs of one candidate: base + training overrides + the measure's noise + the gains."""
    out = []
    for name, over in spec.train:
        m = {**spec.base, **over, **dict(measure.noise), "controller": ctrl}
        m["gains"] = {**dict(m.get("gains") or {}), **gains}
        out.append(scenario_from_mapping(m, where=f"{spec.path}: [[tune.train]] {name}"))
    return out


def loop_gain_max(scs: list[Scenario]) -> float:
    """The largest discrete-time loop gain of the candidate over its training scenarios (NaN: no bound)."""
    from ..sim.setup import controller_gains, discrete_loop_gain, scaled
    from vehiclemodel.params import VehicleParams

    out = math.nan
    for sc in scs:
        spec, gains = controller_gains(sc)
        nominal = VehicleParams(**sc.vehicle_dict())
        g = discrete_loop_gain(sc, spec, gains, nominal, scaled(nominal.perturbed(sc.uncertainty), sc.plant_dict()))
        if g == g:
            out = g if out != out else max(out, g)
    return out


def candidate_cost(spec: TuneSpec, measure: Measure, summaries: list[dict], loop_gain: float) -> dict:
    """J(theta) and its parts from the candidate's training summaries (see the module docstring)."""
    if loop_gain == loop_gain and loop_gain >= 2.0:
        return {"cost": spec.failure_cost_m + PENALTY_M * loop_gain / 2.0, "effort": math.nan,
                "saturated_fraction": math.nan, "rate_limited_fraction": math.nan, "n_failed": len(spec.train),
                "objective": math.nan,
                "skipped": "outside the discrete-time bound"}
    n_failed = sum(1 for s in summaries if not s.get("completed"))
    per = []
    weights = spec.weights or (1.0,) * len(summaries)
    for s, w in zip(summaries, weights):
        c = s.get(spec.cost, math.nan)
        e = s.get("max_abs_e_y_m", math.nan)
        over = max(0.0, e / spec.max_e_y_allowed_m - 1.0) if (e == e and spec.max_e_y_allowed_m > 0) else 0.0
        per.append((w * c if c == c else spec.failure_cost_m) + PENALTY_M * over
                   + (0.0 if s.get("completed") else spec.failure_cost_m))
    effort = float(np.mean([s.get(measure.metric, math.nan) for s in summaries]))
    sat = float(np.mean([s.get("saturated_fraction", math.nan) for s in summaries]))
    rate = float(np.mean([s.get("rate_limited_fraction", math.nan) for s in summaries]))
    objective = float(np.mean(per))
    pen = PENALTY_M * max(0.0, effort / measure.budget - 1.0) if effort == effort else PENALTY_M
    if spec.max_saturated_fraction > 0 and sat == sat:
        pen += PENALTY_M * max(0.0, sat / spec.max_saturated_fraction - 1.0)
    return {"cost": objective + pen, "effort": effort, "saturated_fraction": sat, "rate_limited_fraction": rate,
            "n_failed": n_failed,
            "objective": objective, "skipped": ""}


def _cost_only(spec: TuneSpec, measure: Measure, summaries: list) -> float:
    """J alone, of a candidate inside the discrete-time bound (the early stops' cost function)."""
    return candidate_cost(spec, measure, summaries, math.nan)["cost"]


# ------------------------------------------------------------------------------------------- the search
class _Tuner:
    """One controller under one measure: the candidate cache, the pool, the journal and the log."""

    def __init__(self, spec: TuneSpec, measure: Measure, ctrl: str, pool, journal: dict, out: Path, bar,
                 early_stop: bool = True, bounds=None):
        from .early_stop import DeferredTargets

        self.spec, self.measure, self.ctrl, self.pool = spec, measure, ctrl, pool
        self.targets = DeferredTargets() if early_stop else None  # what each DE trial must beat
        self.cost = functools.partial(_cost_only, spec, measure)  # J of a candidate's summaries (early_stop)
        self.n_train = len(spec.train)
        self._first: list = []  # the initial population's candidates (the order of the waves)
        self.bounds = spec.bounds[ctrl] if bounds is None else tuple(bounds)  # () : the default gains only
        self.journal = journal  # run key -> kept summary (this measure, every controller)
        self.journal_path = out / "runs.jsonl"
        self.evals: list[dict] = []
        self.bar = bar

    def gains_of(self, u) -> dict:
        return {b.name: b.to_gain(float(x)) for b, x in zip(self.bounds, u)}

    def _key(self, gains: dict, i: int) -> str:
        return json.dumps([self.ctrl, i, sorted((k, float(v).hex()) for k, v in gains.items())])

    def evaluate(self, population, targets=None) -> list[float]:
        """Costs of a whole population: the missing training runs go to the pool in one batch; with
        ``targets`` (the cost each candidate must beat), in waves, each run with its candidate's bound
        (:mod:`.early_stop`), and a hopeless candidate costs its lower bound."""
        from . import early_stop

        cands = [self.gains_of(u) for u in population]
        scs = [train_scenarios(self.spec, self.measure, self.ctrl, g) for g in cands]
        lgs = [loop_gain_max(s) for s in scs]
        hopeless = {}
        if targets is None:
            self._run_missing(cands, scs, lgs)
        else:
            hopeless = early_stop.run_waves(self, cands, scs, lgs, targets, self._wave_order())
        out = []
        for c, (g, lg) in enumerate(zip(cands, lgs)):
            skip = lg == lg and lg >= 2.0
            summ = [] if (skip or c in hopeless) else [self.journal[self._key(g, i)] for i in range(len(scs[0]))]
            r = (early_stop.stopped_record(hopeless[c], targets[c]) if c in hopeless
                 else candidate_cost(self.spec, self.measure, summ, lg))
            self.evals.append({"gains": g, "loop_gain": lg, **r,
                               "mean_" + self.spec.cost: float(np.mean([s.get(self.spec.cost, math.nan) for s in summ]))
                               if summ else math.nan})
            out.append(r["cost"])
        if self.bar is not None:
            self.bar.update(len(cands))
        return out

    def _run_missing(self, cands, scs, lgs) -> None:
        """Every training run of the candidates that the journal lacks (or holds only as stopped), in one batch."""
        from .early_stop import is_stopped

        tasks, seen = [], set()
        for g, s, lg in zip(cands, scs, lgs):
            if lg == lg and lg >= 2.0:
                continue
            for i, sc in enumerate(s):
                k = self._key(g, i)
                if (k not in self.journal or is_stopped(self.journal[k])) and k not in seen:
                    seen.add(k)
                    tasks.append(RunTask(k, sc, sumo="auto", rows=False))
        if tasks:
            self.pool.run(tasks, self._on_result, self._on_crash)

    def _generation(self, xs) -> list[float]:
        """One call of differential evolution's map: the population (first call) or a generation of trials,
        each against its target when stopping early."""
        xs = list(xs)
        if self.targets is None:
            return self.evaluate(xs)
        targets = self.targets.current()
        if targets is None:
            self._first = [self.gains_of(u) for u in xs]
        out = self.evaluate(xs, targets)
        self.targets.record(out)
        return out

    def _wave_order(self) -> tuple[int, ...]:
        from .early_stop import wave_order

        n = len(self.spec.train)
        runs = [[self.journal.get(self._key(g, i)) for i in range(n)] for g in self._first]
        return wave_order(self.cost, n, [r for r in runs if all(x is not None for x in r)])

    def _on_result(self, task: RunTask, res: TaskResult) -> bool:
        if res.status == "ok":
            summ = {k: res.summary[k] for k in KEEP}
        else:  # a run that raised is a failed run of the candidate
            summ = {"completed": False, "failure_reason": res.error}
        self.journal[task.run_id] = summ
        with open(self.journal_path, "a") as fh:  # the resume journal: one finished run per line
            fh.write(json.dumps({"key": task.run_id, "summary": summ}, allow_nan=True) + "\n")
        return False

    def _on_crash(self, task: RunTask, reason) -> bool:
        if task.attempt < 2:
            return True
        return self._on_result(task, TaskResult(task.run_id, "error", error=reason))

    def run(self) -> dict:
        from scipy.optimize import differential_evolution

        from controllers.registry import CONTROLLERS

        default = CONTROLLERS[self.ctrl].default_gains(self.spec.base.get("config", "realistic"))
        x0 = np.array([b.to_search(getattr(default, b.name)) for b in self.bounds])
        check = None if self.targets is None else (
            lambda intermediate_result: self.targets.check(intermediate_result.population_energies))
        res = differential_evolution(
            lambda u: math.nan, [b.search_bounds for b in self.bounds], seed=self.spec.seed,
            maxiter=self.spec.maxiter, popsize=self.spec.popsize, tol=1e-3, polish=False, x0=x0,
            updating="deferred", workers=lambda _f, xs: self._generation(xs), init="latinhypercube",
            callback=check)
        if self.targets is not None:
            self.targets.check(res.population_energies)
        best = min(range(len(self.evals)), key=lambda i: (self.evals[i]["cost"], i))
        bar, self.bar = self.bar, None  # the default's re-evaluation comes from the cache: not a search step,
        default_eval = self.evaluate([x0])[0]  # nor a candidate of the progress bar's
        self.bar = bar
        self.evals.pop()
        return {"best": self.evals[best], "best_index": best, "n_evals": len(self.evals),
                "de_message": str(res.message), "default_cost": default_eval, "default_gains": self.gains_of(x0)}


def _load_journal(path: Path) -> dict:
    out = {}
    if not path.exists():
        return out
    for line in path.read_text().splitlines():
        try:
            rec = json.loads(line)
            out[rec["key"]] = rec["summary"]
        except (ValueError, KeyError, TypeError):
            continue  # a line cut by a kill: that run is simply redone
    return out


def open_tune(spec: TuneSpec, out: Path, measure: str | None, controllers, workers: int | None, resume: bool,
              progress: bool):
    """What a tune command sets up before its pool starts (:func:`run_tune` and
    ``replicates.run_replicated_tune``): the measure, the controllers (each checked against the spec), the
    folder ``out/<measure>/`` (refused if it holds a journal and not ``resume``), the journal so far, the
    worker count and the progress bar (None without ``progress``)."""
    import os

    m = spec.measure(measure)
    ctrls = tuple(controllers or spec.controllers)
    for c in ctrls:
        if c not in spec.controllers:
            raise UserError(f"controller {c!r} is not in [tune] controllers of {spec.path}")
    d = Path(out) / m.name
    if (d / "runs.jsonl").exists() and not resume:
        raise UserError(f"{d} already holds a tune (runs.jsonl); pass --resume to continue it, or choose another --out")
    (d / "gains").mkdir(parents=True, exist_ok=True)
    journal = _load_journal(d / "runs.jsonl")
    workers = max(1, int(workers or os.cpu_count() or 1))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(unit="cand", desc=f"tune [{m.name}]", file=sys.stderr, mininterval=0.5, dynamic_ncols=True,
                   total=most_candidates(spec, m, ctrls))
    return m, ctrls, d, journal, workers, bar


def most_candidates(spec: TuneSpec, m, ctrls) -> int:
    """The most candidates a tune of ``ctrls`` under the measure ``m`` evaluates (the progress bar's total):
    per law, seed and budget, differential evolution's (maxiter + 1) x popsize x gains (its initial
    population and maxiter generations; it may converge sooner) plus the polish's ``polish_maxfev``."""
    per = sum((spec.maxiter + 1) * spec.popsize * len(spec.bounds[c]) + spec.polish_maxfev for c in ctrls)
    return len(spec.replicates) * len(m.front) * per


def run_tune(spec: TuneSpec, out: Path, measure: str | None = None, controllers=None, workers: int | None = None,
             resume: bool = False, progress: bool = True, early_stop: bool = True) -> dict:
    """Tune every controller of the spec under one measure into ``out/<measure>/``; returns the results.
    ``early_stop``: stop a candidate's training runs once it cannot beat its target (exact for the search's
    decisions, :mod:`.early_stop`)."""
    from .pool import WorkerPool

    m, ctrls, d, journal, workers, bar = open_tune(spec, out, measure, controllers, workers, resume, progress)
    results = {}
    try:
        with WorkerPool(workers) as pool:
            for c in ctrls:
                if bar is not None:
                    bar.set_postfix_str(c, refresh=False)
                t = _Tuner(spec, m, c, pool, journal, d, bar, early_stop=early_stop)
                results[c] = {**t.run(), "evals": t.evals}
                write_outputs(spec, m, d, results)
    finally:
        if bar is not None:
            bar.close()
    return {"dir": d, "measure": m, "results": results}


# ------------------------------------------------------------------------------------------- outputs
def gains_toml(spec: TuneSpec, m: Measure, ctrl: str, gains: dict, r: dict) -> str:
    lines = [f"# tuned by lateral-study tune {spec.path.name} (measure {m.name}: mean {m.metric} <= {m.budget:g} "
             f"on {len(spec.train)} training scenarios)",
             f"# training cost {r['objective']:.6g} m, effort {r['effort']:.6g}, saturated fraction "
             f"{r['saturated_fraction']:.4g}; use: lateral-study run --scenario THIS_FILE",
             "[scenario]", f'controller = "{ctrl}"', f'config = "{spec.base.get("config", "realistic")}"', "",
             "[scenario.gains]"]
    lines += [f"{k} = {float(v)!r}" for k, v in gains.items()]
    return "\n".join(lines) + "\n"


def write_outputs(spec: TuneSpec, m: Measure, d: Path, results: dict) -> None:
    """evaluations.csv, tuned.csv, gains/<controller>.toml and convergence.png of the controllers done so far."""
    rows, cols = [], ["controller", "eval", "gains", "loop_gain", "cost", "objective", "effort",
                      "saturated_fraction", "n_failed", "skipped"]
    tuned_cols = ["controller", "tuned_gains", "default_gains", "cost", "objective", "effort", "budget",
                  "effort_over_budget", "saturated_fraction", "loop_gain", "n_failed", "default_cost", "n_evals",
                  "offline_runs"]
    tuned = []
    for c, r in results.items():
        for i, e in enumerate(r["evals"]):
            rows.append([c, i, _gstr(e["gains"]), e["loop_gain"], e["cost"], e["objective"], e["effort"],
                         e["saturated_fraction"], e["n_failed"], e["skipped"]])
        b = r["best"]
        offline = all(int({**spec.base, **o}.get("traffic", 20)) == 0 for _n, o in spec.train)
        tuned.append([c, _gstr(b["gains"]), _gstr(r["default_gains"]), b["cost"], b["objective"], b["effort"],
                      m.budget, b["effort"] / m.budget, b["saturated_fraction"], b["loop_gain"], b["n_failed"],
                      r["default_cost"], r["n_evals"], offline])
        atomic_write_text(d / "gains" / f"{c}.toml", gains_toml(spec, m, c, b["gains"], b))
    atomic_write_text(d / "evaluations.csv", csv_text(cols, rows))
    atomic_write_text(d / "tuned.csv", csv_text(tuned_cols, tuned))
    plot_convergence(results, d / "convergence.png", m)


def _gstr(g: dict) -> str:
    return ";".join(f"{k}={v:.6g}" for k, v in g.items())


def plot_convergence(results: dict, path: Path, m: Measure) -> Path:
    from ..sim.plots import subplots

    fig, ax = subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    for c, r in results.items():
        costs = np.array([e["cost"] for e in r["evals"]])
        best = np.minimum.accumulate(costs)
        ax[0].plot(np.arange(1, len(best) + 1), best, label=c, lw=1.2)
        eff = np.array([e["effort"] for e in r["evals"]])
        ax[1].plot(eff, np.array([e["objective"] for e in r["evals"]]), ".", ms=3, label=c)
    ax[0].set_yscale("log")
    ax[0].set_xlabel("candidate")
    ax[0].set_ylabel("best training cost J so far [m]")
    ax[0].legend(fontsize=7)
    ax[1].axvline(m.budget, color="k", ls=":", lw=1)
    ax[1].set_xscale("log")
    ax[1].set_yscale("log")
    ax[1].set_xlabel(f"{m.metric} (budget {m.budget:g})")
    ax[1].set_ylabel("training objective (no budget penalties) [m]")
    ax[1].set_title("every candidate: error against effort")
    fig.suptitle(f"tune, measure {m.name}")
    fig.savefig(path, dpi=110)
    return path


__all__ = ["TuneSpec", "Measure", "Bound", "load_tune_spec", "run_tune", "candidate_cost"]
