"""Early stopping of hopeless tuning candidates, exact for the optimiser's decisions (docs/studies.md).

``tune``'s differential evolution (scipy, ``updating="deferred"``) evaluates a generation of trial
candidates, and trial j replaces population member j only if its cost J is at most member j's, the
*target* T_j; a rejected trial's J is used for nothing else (scipy's convergence test and best solution
read the population's costs only). So once a lower bound of a trial's J exceeds T_j, the rest of its
training runs cannot change any decision of the search, and they are not run. Three pieces:

- :class:`DeferredTargets` mirrors scipy's population costs (the targets of the next generation) from the
  costs the tuner returns; at the end of a search the mirror is checked against scipy's own
  ``population_energies``, so a scipy whose selection differed would be an error, not a silent change;
- :func:`candidate_lower_bound`: a lower bound of J from the candidate's finished training runs (exact
  summaries) and the running lower bounds of a run in progress (:mod:`sumo_bridge.sim.bounds`), through
  the tuner's own cost function (``tune.candidate_cost``, passed in as ``cost``; J is non-decreasing in every run's
  cost, error and effort metrics, and a completed run costs least), with every run not yet run counted
  at its least possible cost; and, since a run that raises an exception has no metrics (cost F, effort
  penalty P, whatever its gains), the least J of that case too: the bound is the smaller of the two;
- :func:`run_waves`: a generation's training runs in waves, one training scenario per wave (the scenario
  with the largest median cost in the initial population first); each run carries a
  :class:`CandidateBound` (its target and its candidate's finished runs), which the run's loop checks
  every second of simulated time and which ends the run when it holds. A candidate with a stopped run,
  or whose finished runs already exceed its target, gets no further runs; its cost is its lower bound
  (> T_j: rejected, as its full evaluation would have been).

What changes: ``evaluations.csv`` records a stopped candidate's lower bound as its cost (``skipped`` says
so), and the journal holds stopped runs (``end_reason = "stopped"``), which are run again whenever they
do not settle a later evaluation. What does not: the tuned gains, every accepted candidate and its cost,
the search's path (a test compares a tune with and without stopping).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np

from ..runner import RunTask
from ..sim.bounds import BOUNDED_METRICS

Cost = Callable[[list], float]
"""J of a candidate from its training runs' summaries in scenario order: the tuner's ``candidate_cost``
for one spec and measure (a ``functools.partial``, picklable), returning the cost."""

STOPPED = "stopped"
"""The ``end_reason`` of a run ended by its cost bound."""

_ERROR = {"completed": False, "failure_reason": "error"}  # what a run that raised contributes
_LEAST = {"completed": True, **{m: 0.0 for m in BOUNDED_METRICS}}  # a run not yet run, at its least cost


def is_stopped(summary: Mapping | None) -> bool:
    """Whether a journal summary is a run stopped by its bound (its metrics are lower bounds)."""
    return summary is not None and summary.get("end_reason") == STOPPED


def _least(summary: Mapping) -> dict:
    """The least-cost completion of a stopped run: its lower bounds as if it completed."""
    return {**summary, "completed": True}


def candidate_lower_bound(cost: Cost, n: int, parts: Mapping[int, Mapping]) -> float:
    """A lower bound of the J of a candidate with ``n`` training runs: ``parts`` maps training-scenario index
    to a finished run's summary or a stopped run's (lower bounds); absent indices are runs not yet run."""
    runs = [_least(parts[i]) if is_stopped(parts.get(i)) else parts.get(i, _LEAST) for i in range(n)]
    return min(cost(runs), _error_case(cost, n, {i: s for i, s in parts.items() if not is_stopped(s)}))


def _error_case(cost: Cost, n: int, finished: Mapping[int, Mapping]) -> float:
    """The least J if one of the runs not finished raised an exception (inf if all are finished)."""
    out = math.inf
    for i in range(n):
        if i in finished:
            continue
        runs = [finished.get(k, _LEAST) for k in range(n)]
        runs[i] = _ERROR
        out = min(out, cost(runs))
    return out


@dataclass(frozen=True)
class CandidateBound:
    """The cost bound of one training run (``index`` of ``n``) of a candidate that must beat ``target``,
    given its ``finished`` runs ((index, summary), ...): :class:`sumo_bridge.sim.bounds.CostBound`."""

    cost: Cost
    n: int
    index: int
    finished: tuple
    target: float

    @functools.cached_property
    def _can_stop(self) -> bool:
        # if a failure of a run could still make J beat the target, no continuation proves the run hopeless
        return _error_case(self.cost, self.n, dict(self.finished)) > self.target

    def lower(self, lower: Mapping[str, float]) -> float:
        """The candidate's lower bound with this run's running lower bounds ``lower``."""
        parts = dict(self.finished)
        parts[self.index] = {**lower, "end_reason": STOPPED}
        return candidate_lower_bound(self.cost, self.n, parts)

    def hopeless(self, lower: Mapping[str, float]) -> bool:
        return self._can_stop and self.lower(lower) > self.target


class DeferredTargets:
    """scipy's ``differential_evolution(updating="deferred")`` population costs, mirrored from the costs of
    each call of its map-like ``workers``: the first call is the initial population, every later one a
    generation of trials, trial j against member j (accepted if its cost is <= the member's), then the
    lowest cost is swapped to index 0 (scipy's ``_promote_lowest_energy``)."""

    def __init__(self):
        self.energies: np.ndarray | None = None

    def current(self) -> np.ndarray | None:
        """The targets of the next call (None before the initial population is evaluated)."""
        return None if self.energies is None else self.energies.copy()

    def record(self, costs) -> None:
        costs = np.asarray(costs, dtype=float)
        if self.energies is None:
            e = costs.copy()
        else:
            if costs.shape != self.energies.shape:
                raise RuntimeError(f"early stopping: a generation of {costs.size} trials for a population of "
                                   f"{self.energies.size}")
            e = np.where(costs <= self.energies, costs, self.energies)
        best = int(np.argmin(e))
        e[[0, best]] = e[[best, 0]]
        self.energies = e

    def check(self, population_energies) -> None:
        """Raise if scipy's final population costs differ from the mirror (a scipy that selects otherwise:
        the early stops would then not be exact)."""
        got = np.asarray(population_energies, dtype=float)
        if self.energies is None or got.shape != self.energies.shape or not np.array_equal(got, self.energies):
            raise RuntimeError("early stopping: scipy's differential_evolution population differs from the "
                               "mirror of its deferred selection; rerun with early stopping off (--no-early-stop)")


def wave_order(cost: Cost, n: int, runs: list[list[Mapping]]) -> tuple[int, ...]:
    """The ``n`` training scenarios in decreasing median cost over ``runs`` (each candidate's finished
    summaries in scenario order): the runs most likely to settle a candidate come first."""
    med = []
    for i in range(n):
        costs = [cost([s if k == i else _LEAST for k, s in enumerate(r)]) for r in runs if len(r) == n]
        med.append(float(np.median(costs)) if costs else 0.0)
    return tuple(sorted(range(n), key=lambda i: (-med[i], i)))


def run_waves(tuner, cands: list[dict], scs: list, lgs: list[float], targets: np.ndarray,
              order: tuple[int, ...]) -> dict[int, float]:
    """Run a generation's training runs in waves (``order``: scenario indices), each with its candidate's
    bound; returns {candidate index: lower bound} of the hopeless candidates (every other candidate has all
    its runs finished in ``tuner.journal``). ``tuner``: the :class:`~sumo_bridge.studies.tune._Tuner` (its
    ``cost``, ``n_train``, ``journal``, ``pool``, ``_key``, ``_on_result`` and ``_on_crash``)."""
    cost, n = tuner.cost, tuner.n_train
    alive = [c for c, lg in enumerate(lgs) if not (lg == lg and lg >= 2.0)]
    finished: dict[int, dict] = {c: {} for c in alive}
    hopeless: dict[int, float] = {}
    for i in order:
        tasks: dict[str, RunTask] = {}
        for c in alive:
            key = tuner._key(cands[c], i)
            hit = tuner.journal.get(key)
            if hit is not None and not is_stopped(hit):
                continue
            if hit is not None:  # stopped under an earlier bound: it may settle this one too
                lb = candidate_lower_bound(cost, n, {**finished[c], i: hit})
                if lb > targets[c]:
                    continue
            old = tasks.get(key)
            if old is None or targets[c] > old.cost_bound.target:  # the same gains twice: the looser bound
                bound = CandidateBound(cost, n, i, tuple(sorted(finished[c].items())), float(targets[c]))
                tasks[key] = RunTask(key, scs[c][i], sumo="auto", rows=False, cost_bound=bound)
        if tasks:
            tuner.pool.run(list(tasks.values()), tuner._on_result, tuner._on_crash)
        for c in alive:
            s = tuner.journal[tuner._key(cands[c], i)]
            if not is_stopped(s):
                finished[c][i] = s
            lb = candidate_lower_bound(cost, n, {**finished[c], **({} if not is_stopped(s) else {i: s})})
            if lb > targets[c]:
                hopeless[c] = lb
        alive = [c for c in alive if c not in hopeless]
    return hopeless


def stopped_record(lower_bound: float, target: float) -> dict:
    """The cost record of a hopeless candidate (its J is at least ``lower_bound`` > ``target``)."""
    return {"cost": lower_bound, "effort": math.nan, "saturated_fraction": math.nan, "n_failed": 0,
            "objective": math.nan,
            "skipped": f"stopped early: J >= {lower_bound:.6g} > {target:.6g}, the cost it had to beat"}


__all__ = ["DeferredTargets", "CandidateBound", "candidate_lower_bound", "run_waves", "wave_order",
           "is_stopped", "stopped_record", "STOPPED"]
