"""A fair controller comparison, one command: ``lateral-study fair SPEC --out DIR``.

Stages (each resumable, each deterministic for the spec):

1. ``DIR/tune/<measure>/``: every controller of ``[tune]`` tuned to the budget of each effort measure
   (:mod:`sumo_bridge.studies.tune`) on the training scenarios;
2. ``DIR/test/``: every tuned law on the *held-back* test scenarios (``[[evaluate.test]]``: other roads,
   speeds, frictions, plants), each without and with the sensor noise of ``[evaluate] noise``, under the
   gains of every measure;
3. ``DIR/monte_carlo/``: every tuned law (first measure) on ``[monte_carlo] n`` draws of the sampled
   parameters, the same draws for every law (paired design);
4. ``DIR/ablations/``: variants of the tuned laws (``[[ablation]]``: e.g. the DOB off, the fuzzy system
   off, DOB against DOB-FS at l2 != 0) on the test scenarios and ``[[ablation.scenario]]``;
5. ``DIR/report.md`` and ``DIR/figures/``, from the tables only.

Stages 2-4 are batches (``runs.csv``, ``manifest.json``, records; time series are not kept). Runs without
traffic are offline (the kernel alone, no SUMO), which the report says.
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass
from pathlib import Path

from ..errors import UserError
from ..sim.scenario import NOISE_FIELDS, Scenario, load_scenario_toml, read_toml, scenario_from_mapping
from ..sim.flat import set_flat
from .fair_report import MC_TEST_PREFIX
from .montecarlo import check_sample, draws
from .spec import Run, Study, run_id_of
from .tune import TuneSpec, load_tune_spec, run_tune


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
def tuned_gains(d: Path, measure: str, ctrl: str) -> dict:
    p = d / "tune" / measure / "gains" / f"{ctrl}.toml"
    return dict(load_scenario_toml(p).gains)


def _scenario(spec: FairSpec, over: dict, ctrl: str, gains: dict, where: str) -> Scenario:
    m = {**spec.tune.base, **over, "controller": ctrl}
    m["gains"] = {**dict(m.get("gains") or {}), **gains}
    return scenario_from_mapping(m, where=where)


def _study(spec: FairSpec, name: str, keys: tuple[str, ...], items: list[tuple[dict, Scenario]]) -> Study:
    """A batch of the stage. A run's id covers its parameters too: two measures whose tuning ended on the
    same gains give the same scenario, and both rows belong in the table."""
    import json

    runs = []
    for params, sc in items:
        tag = json.dumps({k: v for k, v in params.items()}, sort_keys=True, default=str)
        rid = hashlib.sha1(f"{run_id_of(sc)} {tag}".encode()).hexdigest()[:12]
        runs.append(Run(len(runs), rid, params, sc))
    return Study(path=spec.path, name=f"{spec.name}/{name}", description=spec.description, doc=spec.doc,
                 text_sha256=spec.text_sha256, param_keys=keys, runs=tuple(runs))


def test_study(spec: FairSpec, d: Path) -> Study:
    items = []
    for m in spec.tune.measures:
        for c in spec.tune.controllers:
            g = tuned_gains(d, m.name, c)
            for tname, over in spec.tests:
                for noise in ("off", "on"):
                    o = {**over, **(spec.noise if noise == "on" else {})}
                    items.append(({"measure": m.name, "controller": c, "test": tname, "noise": noise},
                                  _scenario(spec, o, c, g, f"{spec.path}: test {tname}")))
    return _study(spec, "test", ("measure", "controller", "test", "noise"), items)


def mc_study(spec: FairSpec, d: Path) -> Study:
    m = spec.tune.measures[0]
    ds = draws(spec.mc_sample, spec.mc_n, spec.mc_seed)
    items = []
    for c in spec.tune.controllers:
        g = tuned_gains(d, m.name, c)
        for i, dr in enumerate(ds):
            over = dict(spec.mc_scenario)
            for k, v in dr.items():
                over = set_flat(over, k, v)
            items.append(({"controller": c, "draw": i, **dr}, _scenario(spec, over, c, g, f"{spec.path}: draw {i}")))
    return _study(spec, "monte_carlo", ("controller", "draw", *spec.mc_sample), items)


def ablation_study(spec: FairSpec, d: Path) -> Study:
    from controllers.registry import CONTROLLERS

    m = spec.tune.measures[0]
    scen = list(spec.tests) + list(spec.ablation_scenarios)
    mc = []  # the Monte Carlo draws, for variants with monte_carlo = true: the same draws as the MC stage
    if spec.mc_n and any(a.get("monte_carlo") for a in spec.ablations):
        for i, dr in enumerate(draws(spec.mc_sample, spec.mc_n, spec.mc_seed)):
            over = dict(spec.mc_scenario)
            for k, v in dr.items():
                over = set_flat(over, k, v)
            mc.append((f"{MC_TEST_PREFIX}{i:03d}", over))
    items = []
    for a in spec.ablations:
        c = a["controller"]
        src = tuned_gains(d, m.name, a.get("gains_from", c))
        names = {fl.name for fl in dataclasses.fields(CONTROLLERS[c].default_gains(spec.tune.base.get("config",
                                                                                                        "realistic")))}
        g = {**{k: v for k, v in src.items() if k in names}, **dict(a.get("gains") or {})}
        for tname, over in scen + (mc if a.get("monte_carlo") else []):
            items.append(({"variant": a.get("name", c), "test": tname},
                          _scenario(spec, over, c, g, f"{spec.path}: ablation {a.get('name', c)}")))
    return _study(spec, "ablations", ("variant", "test"), items)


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
            run_tune(spec.tune, out / "tune", measure=m.name, workers=workers,
                     resume=(out / "tune" / m.name / "runs.jsonl").exists(), progress=progress)
    missing = [m.name for m in spec.tune.measures if not (out / "tune" / m.name / "tuned.csv").is_file()]
    if missing and set(stages) - {"tune"}:
        raise UserError(f"{out} holds no tuned gains for measure(s) {', '.join(missing)} "
                        f"(tune/<measure>/tuned.csv): run the tune stage first (--stages tune)")
    for stage, build in (("test", test_study), ("monte_carlo", mc_study), ("ablations", ablation_study)):
        if stage not in stages:
            continue
        if stage == "monte_carlo" and not spec.mc_n or stage == "ablations" and not spec.ablations:
            continue
        study = build(spec, out)
        res[stage] = run_batch(study, out / stage, workers=workers, resume=True, progress=progress, argv=argv,
                               sumo="auto", timeseries=False)
    if "report" in stages:
        from .fair_report import write_fair_report

        res["report"] = write_fair_report(spec, out)
    return res


__all__ = ["FairSpec", "load_fair_spec", "run_fair", "STAGES", "test_study", "mc_study", "ablation_study",
           "MC_TEST_PREFIX"]
