"""A fair controller comparison, one command: ``lateral-study fair SPEC --out DIR``.

Stages (each resumable, each deterministic for the spec; ``--stages`` runs a subset, ``--resume``
continues where an interrupted one stopped):

1. ``DIR/tune/<measure>/``: every controller of ``[tune]`` tuned at every budget of the measure and with
   every optimiser seed, each end point polished (:mod:`sumo_bridge.studies.replicates`);
2. ``DIR/test/``: every end point (differential evolution and polished, each distinct gain set once) on
   the *held-back*, pre-registered test scenarios (``[[evaluate.test]]``), each without and with the
   sensor noise of ``[evaluate] noise``;
3. ``DIR/monte_carlo/``: the polished end points at the measure's reference budget (every seed) on
   ``[monte_carlo] n`` draws of the sampled parameters, the same draws for every law (paired design);
4. ``DIR/ablations/``: variants of the tuned laws (``[[ablation]]``: e.g. the DOB off, the fuzzy system
   off), with the reference-budget gains of every seed, on the test scenarios and ``[[ablation.scenario]]``;
5. ``DIR/report.md`` and ``DIR/figures/``, from the tables only.

Stages 2-4 are batches (``runs.csv``, ``manifest.json``, records; time series are not kept); each also
writes ``outcomes.csv``, the columns the report reads (what a results folder commits). Runs without
traffic are offline (the kernel alone, no SUMO), which the report says.
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass
from pathlib import Path

from ..errors import UserError
from ..sim.results import atomic_write_text
from ..sim.scenario import NOISE_FIELDS, Scenario, load_scenario_toml, read_toml, scenario_from_mapping
from ..sim.flat import set_flat
from .fair_tables import MC_TEST_PREFIX, endpoints_table
from .montecarlo import check_sample, draws
from .spec import Run, Study, run_id_of
from .replicates import run_replicated_tune
from .tune import TuneSpec, load_tune_spec


@dataclass(frozen=True)
class FairSpec:
    tune: TuneSpec
    description: str
    doc: dict
    text_sha256: str
    tests: tuple[tuple[str, dict], ...]
    noise: dict
    proposed: str
    mc_n: int
    mc_seed: int
    mc_scenario: dict
    mc_sample: dict
    ablations: tuple[dict, ...]
    ablation_scenarios: tuple[tuple[str, dict], ...]

    @property
    def path(self) -> Path:
        return self.tune.path

    @property
    def name(self) -> str:
        return self.tune.name


def _named_list(f: str, what: str, items, base: dict) -> tuple:
    if not isinstance(items, list) or not all(isinstance(r, dict) for r in items):
        raise UserError(f"{f}: {what} must be an array of tables (overrides of [scenario])")
    out = []
    for i, r in enumerate(items):
        r = dict(r)
        name = str(r.pop("name", f"{what.strip('[]')}{i + 1}"))
        scenario_from_mapping({**base, **r}, where=f"{f}: {what} {name}")
        out.append((name, r))
    if len({n for n, _ in out}) != len(out):
        raise UserError(f"{f}: {what} names must be unique")
    return tuple(out)


def load_fair_spec(path: Path) -> FairSpec:
    """A fair-comparison spec: ``[tune]`` (see tune.py) plus ``[evaluate]``, ``[monte_carlo]``,
    ``[[ablation]]``; every part validated before anything runs."""
    tune = load_tune_spec(path)
    doc, text = read_toml(Path(path), "fair-comparison spec")
    f = str(path)
    unknown = sorted(set(doc) - {"study", "scenario", "tune", "evaluate", "monte_carlo", "ablation"})
    if unknown:
        raise UserError(f"{f}: unknown top-level table(s) {unknown}; allowed: [study], [scenario], [tune], "
                        "[evaluate], [monte_carlo], [[ablation]]")
    ev = doc.get("evaluate") or {}
    bad = sorted(set(ev) - {"proposed", "noise", "test", "test_set_commit"})
    if bad:
        raise UserError(f"{f}: [evaluate]: unknown key(s) {bad}; allowed: proposed, noise, test_set_commit, "
                        "[[evaluate.test]]")
    tests = _named_list(f, "[[evaluate.test]]", ev.get("test", []), tune.base)
    if not tests:
        raise UserError(f"{f}: [[evaluate.test]] must list the held-back test scenarios")
    noise = dict(ev.get("noise") or {})
    if set(noise) - set(NOISE_FIELDS):
        raise UserError(f"{f}: [evaluate] noise must be a table of {', '.join(NOISE_FIELDS)}")
    proposed = ev.get("proposed", tune.controllers[0])
    if proposed not in tune.controllers:
        raise UserError(f"{f}: [evaluate] proposed = {proposed!r} is not among the tuned controllers")
    mc = doc.get("monte_carlo") or {}
    n, seed = mc.get("n", 0), mc.get("seed", 0)
    if isinstance(n, bool) or not isinstance(n, int) or n < 0 or isinstance(seed, bool) or not isinstance(seed, int):
        raise UserError(f"{f}: [monte_carlo] n and seed must be integers >= 0")
    sample = check_sample(f, mc.get("sample")) if n else {}
    mc_scenario = dict(mc.get("scenario") or {})
    if n:
        scenario_from_mapping({**tune.base, **mc_scenario}, where=f"{f}: [monte_carlo.scenario]")
    abl = doc.get("ablation") or []
    abl_list = [a for a in abl if isinstance(a, dict) and "controller" in a] if isinstance(abl, list) else []
    abl_scen = []
    for a in abl_list:
        bad = sorted(set(a) - {"name", "controller", "gains_from", "gains", "scenario", "monte_carlo"})
        if bad:
            raise UserError(f"{f}: [[ablation]]: unknown key(s) {bad}")
        if a.get("gains_from", a["controller"]) not in tune.controllers:
            raise UserError(f"{f}: [[ablation]] {a.get('name')}: gains_from must be a tuned controller")
        if not isinstance(a.get("monte_carlo", False), bool):
            raise UserError(f"{f}: [[ablation]] {a.get('name')}: monte_carlo must be true or false")
        abl_scen += list(a.get("scenario", []))
    scen = _named_list(f, "[[ablation.scenario]]", abl_scen, tune.base) if abl_scen else ()
    return FairSpec(tune, (doc.get("study") or {}).get("description", ""), doc,
                    hashlib.sha256(text.encode()).hexdigest(), tests, noise, proposed, n, seed, mc_scenario,
                    sample, tuple(abl_list), scen)


# ------------------------------------------------------------------------------------------- run lists
def endpoint_gains(d: Path, measure: str, row) -> dict:
    """The exact tuned gains of one end point (its gains file; the CSV's are rounded)."""
    p = d / "tune" / measure / "gains" / row.controller / f"b{float(row.budget):.6g}_s{int(row.seed)}_{row.kind}.toml"
    return dict(load_scenario_toml(p).gains)


def reference_rows(spec: FairSpec, d: Path, measure, ctrl: str):
    """The polished end points of ``ctrl`` at the measure's reference budget, one per seed."""
    ep = endpoints_table(d, measure.name)
    ep = ep[(ep.controller == ctrl) & (ep.kind == "polished")]
    return ep[ep.budget.astype(float).sub(measure.budget).abs() <= 1e-12 * measure.budget].sort_values("seed")


def _scenario(spec: FairSpec, over: dict, ctrl: str, gains: dict, where: str) -> Scenario:
    m = {**spec.tune.base, **over, "controller": ctrl}
    m["gains"] = {**dict(m.get("gains") or {}), **gains}
    return scenario_from_mapping(m, where=where)


def _study(spec: FairSpec, name: str, keys: tuple[str, ...], items: list[tuple[dict, Scenario]]) -> Study:
    """A batch of the stage. A run's id covers its parameters too: two end points (or measures) with the same
    gains give the same scenario, and both rows belong in the table. (The optimiser seed of a tuning is the
    parameter ``tune_seed``: ``seed`` is the scenario's own field, the traffic's and the noise's seed.)"""
    import json

    runs = []
    for params, sc in items:
        tag = json.dumps({k: v for k, v in params.items()}, sort_keys=True, default=str)
        rid = hashlib.sha1(f"{run_id_of(sc)} {tag}".encode()).hexdigest()[:12]
        runs.append(Run(len(runs), rid, params, sc))
    return Study(path=spec.path, name=f"{spec.name}/{name}", description=spec.description, doc=spec.doc,
                 text_sha256=spec.text_sha256, param_keys=keys, runs=tuple(runs))


def test_study(spec: FairSpec, d: Path) -> Study:
    """Every distinct end point (law, gains) of every measure on every test scenario, noise off and on."""
    items = []
    for m in spec.tune.measures:
        seen = set()
        for row in endpoints_table(d, m.name).itertuples(index=False):
            if (row.controller, row.gains_id) in seen:
                continue
            seen.add((row.controller, row.gains_id))
            g = endpoint_gains(d, m.name, row)
            for tname, over in spec.tests:
                for noise in ("off", "on"):
                    o = {**over, **(spec.noise if noise == "on" else {})}
                    items.append(({"measure": m.name, "controller": row.controller, "gains_id": row.gains_id,
                                   "test": tname, "noise": noise},
                                  _scenario(spec, o, row.controller, g, f"{spec.path}: test {tname}")))
    return _study(spec, "test", ("measure", "controller", "gains_id", "test", "noise"), items)


def _mc_overrides(spec: FairSpec) -> list[dict]:
    out = []
    for dr in draws(spec.mc_sample, spec.mc_n, spec.mc_seed):
        over = dict(spec.mc_scenario)
        for k, v in dr.items():
            over = set_flat(over, k, v)
        out.append((dr, over))
    return out


def mc_study(spec: FairSpec, d: Path) -> Study:
    """The reference-budget polished end points (every seed) of the first measure on the shared draws."""
    m = spec.tune.measures[0]
    items = []
    mc = _mc_overrides(spec)
    for c in spec.tune.controllers:
        for row in reference_rows(spec, d, m, c).itertuples(index=False):
            g = endpoint_gains(d, m.name, row)
            for i, (dr, over) in enumerate(mc):
                items.append(({"controller": c, "tune_seed": int(row.seed), "gains_id": row.gains_id, "draw": i, **dr},
                              _scenario(spec, over, c, g, f"{spec.path}: draw {i}")))
    return _study(spec, "monte_carlo", ("controller", "tune_seed", "gains_id", "draw", *spec.mc_sample), items)


def ablation_study(spec: FairSpec, d: Path) -> Study:
    """Every [[ablation]] variant with the reference-budget gains of each seed of its ``gains_from`` law."""
    from controllers.registry import CONTROLLERS

    m = spec.tune.measures[0]
    scen = list(spec.tests) + list(spec.ablation_scenarios)
    mc = [(f"{MC_TEST_PREFIX}{i:03d}", over) for i, (_dr, over) in enumerate(_mc_overrides(spec))] \
        if spec.mc_n and any(a.get("monte_carlo") for a in spec.ablations) else []
    items = []
    for a in spec.ablations:
        c = a["controller"]
        names = {fl.name for fl in dataclasses.fields(CONTROLLERS[c].default_gains(spec.tune.base.get("config",
                                                                                                        "realistic")))}
        for row in reference_rows(spec, d, m, a.get("gains_from", c)).itertuples(index=False):
            src = endpoint_gains(d, m.name, row)
            g = {**{k: v for k, v in src.items() if k in names}, **dict(a.get("gains") or {})}
            for tname, over in scen + (mc if a.get("monte_carlo") else []):
                items.append(({"variant": a.get("name", c), "tune_seed": int(row.seed), "test": tname},
                              _scenario(spec, over, c, g, f"{spec.path}: ablation {a.get('name', c)}")))
    return _study(spec, "ablations", ("variant", "tune_seed", "test"), items)


OUTCOME_METRICS = ("completed", "end_reason", "failure_time_s", "t_end_s", "rms_y_l_m", "max_abs_y_l_m", "rms_e_y_m",
                   "max_abs_e_y_m", "rms_delta_fb_rate_radps", "rms_delta_rate_radps", "saturated_fraction",
                   "rate_limited_fraction", "cmd_reversals_per_s")
"""The columns of a stage's ``outcomes.csv`` after its parameters: what the report reads."""


def write_outcomes(study: Study, stage_dir: Path) -> Path:
    """``outcomes.csv``: every run's id, the stage's parameters and :data:`OUTCOME_METRICS`, in the spec's order
    (deterministic; a metric the runs do not have is left out)."""
    import pandas as pd

    from ..sim.results import csv_text

    runs = pd.read_csv(stage_dir / "runs.csv", keep_default_na=True)
    cols = ["run_id", *study.param_keys, *(c for c in OUTCOME_METRICS if c in runs.columns)]
    rows = runs[cols].astype(object).where(runs[cols].notna(), None).values.tolist()
    p = stage_dir / "outcomes.csv"
    atomic_write_text(p, csv_text(cols, rows))
    return p


# ------------------------------------------------------------------------------------------- the pipeline
STAGES = ("tune", "test", "monte_carlo", "ablations", "report")


def run_fair(spec: FairSpec, out: Path, workers: int | None = None, resume: bool = False, progress: bool = True,
             stages=STAGES, argv=None) -> dict:
    """Run the stages of the pipeline into ``out``; returns the paths written."""
    from .batch import run_batch

    out = Path(out)
    if (out / "tune").exists() and not resume and "tune" in stages:
        raise UserError(f"{out} already holds a fair comparison; pass --resume to continue it, or choose "
                        "another --out")
    res = {}
    if "tune" in stages:
        for m in spec.tune.measures:
            run_replicated_tune(spec.tune, out / "tune", measure=m.name, workers=workers,
                                resume=(out / "tune" / m.name / "runs.jsonl").exists(), progress=progress)
    missing = [m.name for m in spec.tune.measures if not _tune_complete(spec, out, m)]
    if missing and set(stages) - {"tune"}:
        raise UserError(f"{out} holds no complete tune for measure(s) {', '.join(missing)} "
                        f"(tune/<measure>/endpoints.csv): run the tune stage first (--stages tune)")
    for stage, build in (("test", test_study), ("monte_carlo", mc_study), ("ablations", ablation_study)):
        if stage not in stages:
            continue
        if stage == "monte_carlo" and not spec.mc_n or stage == "ablations" and not spec.ablations:
            continue
        study = build(spec, out)
        res[stage] = run_batch(study, out / stage, workers=workers, resume=True, progress=progress, argv=argv,
                               sumo="auto", timeseries=False)
        if not res[stage].interrupted:
            write_outcomes(study, out / stage)
    if "report" in stages:
        from .fair_report import write_fair_report

        res["report"] = write_fair_report(spec, out)
    return res


def _tune_complete(spec: FairSpec, out: Path, m) -> bool:
    """Every law x budget x seed of the measure has its two end points in ``endpoints.csv``."""
    import pandas as pd

    p = out / "tune" / m.name / "endpoints.csv"
    if not p.is_file():
        return False
    ep = pd.read_csv(p)
    return len(ep) == 2 * len(spec.tune.controllers) * len(m.front) * len(spec.tune.replicates)


__all__ = ["FairSpec", "load_fair_spec", "run_fair", "STAGES", "test_study", "mc_study", "ablation_study",
           "MC_TEST_PREFIX", "endpoints_table", "endpoint_gains", "write_outcomes", "OUTCOME_METRICS"]
