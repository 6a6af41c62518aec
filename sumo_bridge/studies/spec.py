"""Study specs: one TOML file -> a validated, ordered list of runs (mesa ``batch_run`` style).

A spec has these tables::

    [study]                 # optional: name, description
    [scenario]              # the base scenario: any Scenario field (and its [scenario.vehicle] / .gains tables)
    [sweep]                 # field = [values, ...]; the Cartesian product gives the runs
    [[runs]]                # optional explicit runs: base + these keys (appended after the sweep)

Sweep and run keys are Scenario fields or the flat names of :mod:`sumo_bridge.sim.flat`
(``"vehicle.mass_kg" = [1400.0, 1600.0]``, ``"gains.c_1ps" = [4.0, 5.0]``; written unquoted, TOML reads
``vehicle.mass_kg`` as a ``vehicle`` sub-table, which means the same); a flat name sets one entry of the
base's table and keeps the others. More top-level tables are added by registering a parser in
:data:`SECTION_PARSERS`: its parsed value lands in ``Study.sections``.

The sweep is expanded in the order its keys are written (the last key varies fastest). With neither a
sweep nor explicit runs the study is the base scenario alone. Every key is checked against the fields of
:class:`~sumo_bridge.sim.scenario.Scenario`, every value's type against the field's type, and every run is
built (so the scenario's own physical checks apply: mu > 0, duration > 0, ...) before anything runs;
the first problem is a :class:`~sumo_bridge.errors.UserError` naming the file, the table, the key and
the allowed values.

``run_id`` is the first 12 hex digits of the SHA-1 of the run's *resolved* scenario as canonical JSON
(sorted keys, ``mu = 1`` and ``mu = 1.0`` alike), leaving out the fields that equal the Scenario defaults.
So the id does not depend on how the spec spelled the run (sweep or explicit, key order, a default written
out or not); two specs that ask for the same run give it the same id; any change of a parameter gives a
new id; and adding a new Scenario field (with a default that keeps the old behaviour) keeps every existing
id, so ``--resume`` still recognises old runs. If a *default* changes, the id stays but the stored record's
resolved scenario no longer matches, and ``--resume`` reruns the run (see ``sumo_bridge.studies.batch.load_valid_record``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from ..errors import UserError
from ..sim.flat import TABLES, check_flat, flat_scenario, flatten_tables, is_flat, set_flat
from ..sim.fields import toml_type_ok, type_word
from ..sim.scenario import SCENARIO_FIELDS, SCENARIO_SPECS, Scenario, read_toml, scenario_from_mapping

TOP_LEVEL_KEYS = ("study", "scenario", "sweep", "runs", "monte_carlo")
STUDY_KEYS = ("name", "description")

SECTION_PARSERS: dict[str, Callable[[str, object], object]] = {}
"""Further top-level tables a spec may have: ``name -> parse(where, value) -> parsed``, called after the
runs are built; the parsed value is ``Study.sections[name]``. A parser raises UserError on bad input."""


@dataclass(frozen=True)
class Run:
    """One run of a study: its id, the parameters the spec set for it, and the resolved scenario."""

    index: int  # 0-based position in the spec's run order
    run_id: str
    params: dict  # the swept / explicitly listed parameters of this run (spec order; flat names)
    scenario: Scenario
    name: str = ""  # readable name: controller, the other parameters, seed (unique in the study)
    flat: dict = field(default_factory=dict, compare=False, repr=False)  # sumo_bridge.sim.flat names


@dataclass(frozen=True)
class Study:
    path: Path
    name: str
    description: str
    doc: dict  # the parsed TOML document
    text_sha256: str
    param_keys: tuple[str, ...]  # union of the sweep's and the explicit runs' keys, in spec order
    runs: tuple[Run, ...]
    sections: dict = field(default_factory=dict)  # parsed extra tables (SECTION_PARSERS)

    @property
    def n_runs(self) -> int:
        return len(self.runs)

    @property
    def spec_hash(self) -> str:
        """SHA-256 of the parsed spec as canonical JSON: the same for any spelling, comments or key
        order of one spec (``--resume`` refuses a folder made by another)."""
        return spec_hash(self.doc)


def spec_hash(doc: dict) -> str:
    """SHA-256 of a parsed spec document as canonical JSON (sorted keys, ``1`` and ``1.0`` alike)."""
    def canon(v):
        if isinstance(v, bool) or not isinstance(v, (int, float, dict, list, tuple)):
            return v
        if isinstance(v, (int, float)):
            return _canonical(float(v))
        if isinstance(v, dict):
            return {str(k): canon(x) for k, x in v.items()}
        return [canon(x) for x in v]

    blob = json.dumps(canon(doc), sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


def _canonical(v):
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        return float(repr(v)) if math.isfinite(v) else str(v)
    if isinstance(v, dict):
        return {str(k): _canonical(x) for k, x in sorted(v.items())}
    if isinstance(v, (list, tuple)):
        return [_canonical(x) for x in v]
    return v


def scenario_defaults() -> dict:
    """The default value of every Scenario field (as in ``Scenario.asdict``)."""
    out = {}
    for name, f in SCENARIO_FIELDS.items():
        if f.default is not dataclasses.MISSING:
            out[name] = f.default
        elif f.default_factory is not dataclasses.MISSING:  # pragma: no cover
            out[name] = f.default_factory()
    out["gains"] = dict(out.get("gains") or ())
    return out


def run_id_of(sc: Scenario) -> str:
    """Stable 12-hex-digit id of a resolved scenario (see the module docstring)."""
    d = _canonical(sc.asdict())
    defaults = _canonical(scenario_defaults())
    key = {k: v for k, v in d.items() if k not in defaults or defaults[k] != v}
    blob = json.dumps(key, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha1(blob.encode()).hexdigest()[:12]


def _check_type(where: str, key: str, value) -> None:
    """The value's type against the field's declaration (``sumo_bridge.sim.fields``); a flat name is a number."""
    if is_flat(key):  # vehicle.<field>, gains.<name>: numbers
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise UserError(f"{where}: {key} must be a number, got {value!r} ({type(value).__name__})")
        return
    spec = SCENARIO_SPECS[key]
    if not toml_type_ok(spec, value):
        hint = f"; default {spec.default!r}" if spec.default not in ((), None) else ""
        raise UserError(f"{where}: {key} must be {type_word(spec)}, got {value!r} ({type(value).__name__}){hint}")


def _check_keys(where: str, table: dict, flat_ok: bool = False) -> None:
    """Every key a Scenario field (or, with ``flat_ok``, a flat ``vehicle.``/``gains.`` name) of the right type."""
    unknown = [k for k in table if k not in SCENARIO_FIELDS and not (flat_ok and is_flat(k))]
    if unknown:
        raise UserError(f"{where}: unknown key(s) {unknown}; allowed: {', '.join(SCENARIO_FIELDS)}"
                        + (", vehicle.<field>, gains.<name>" if flat_ok else ""))
    for k, v in table.items():
        if flat_ok:
            check_flat(k, where)
        _check_type(f"{where}", k, v)


def _read(path: Path) -> tuple[dict, str]:
    return read_toml(path, "study spec")


def _meta(f: str, doc: dict) -> dict:
    meta = doc.get("study", {})
    if not isinstance(meta, dict):
        raise UserError(f"{f}: [study] must be a table with keys {', '.join(STUDY_KEYS)}")
    bad = [k for k in meta if k not in STUDY_KEYS]
    if bad:
        raise UserError(f"{f}: [study]: unknown key(s) {bad}; allowed: {', '.join(STUDY_KEYS)}")
    for k in STUDY_KEYS:
        if k in meta and not isinstance(meta[k], str):
            raise UserError(f"{f}: [study]: {k} must be a string, got {meta[k]!r}")
    return meta


def _sweep(f: str, doc: dict) -> dict:
    """The ``[sweep]`` table with flat keys (a ``vehicle``/``gains`` sub-table of lists is spread out; a
    list of whole tables stays one key)."""
    sweep = doc.get("sweep", {})
    if not isinstance(sweep, dict):
        raise UserError(f"{f}: [sweep] must be a table of field = [values]")
    flat = {}
    for k, vals in sweep.items():
        if k in TABLES and isinstance(vals, dict):
            flat.update({f"{k}.{x}": v for x, v in vals.items()})
        else:
            flat[k] = vals
    for k, vals in flat.items():
        if k not in SCENARIO_FIELDS and not is_flat(k):
            raise UserError(f"{f}: [sweep]: unknown key {k!r}; allowed: {', '.join(SCENARIO_FIELDS)}, "
                            "vehicle.<field>, gains.<name>")
        check_flat(k, f"{f}: [sweep]")
        if not isinstance(vals, list) or not vals:
            raise UserError(f"{f}: [sweep]: {k} must be a non-empty list of values, got {vals!r}")
        for v in vals:
            _check_type(f"{f}: [sweep]", k, v)
    return flat


def _explicit(f: str, doc: dict) -> list[dict]:
    explicit = doc.get("runs", [])
    if not isinstance(explicit, list) or not all(isinstance(r, dict) for r in explicit):
        raise UserError(f"{f}: runs must be an array of tables ([[runs]]) of Scenario fields")
    out = []
    for i, r in enumerate(explicit):
        r = flatten_tables(r)
        _check_keys(f"{f}: [[runs]] #{i + 1}", r, flat_ok=True)
        out.append(r)
    return out


def load_study(path: Path) -> Study:
    """Parse and fully validate a study spec; no SUMO is started."""
    path = Path(path)
    doc, text = _read(path)
    f = str(path)
    allowed = (*TOP_LEVEL_KEYS, *SECTION_PARSERS)
    unknown = [k for k in doc if k not in allowed]
    if unknown:
        raise UserError(f"{f}: unknown top-level key(s) {unknown}; allowed tables: "
                        + ", ".join(f"[[{k}]]" if k == "runs" else f"[{k}]" for k in allowed))
    if not any(k in doc for k in ("scenario", "sweep", "runs")):
        raise UserError(f"{f}: the spec is empty (it defines no runs); expected a [scenario] table and a [sweep] table "
                        "and/or [[runs]]")
    meta = _meta(f, doc)
    base = doc.get("scenario", {})
    if not isinstance(base, dict):
        raise UserError(f"{f}: [scenario] must be a table of Scenario fields")
    _check_keys(f"{f}: [scenario]", base)
    sweep = _sweep(f, doc)
    explicit = _explicit(f, doc)

    param_keys: list[str] = list(sweep)
    for r in explicit:
        param_keys += [k for k in r if k not in param_keys]

    combos: list[tuple[str, dict]] = []
    keys = list(sweep)
    if keys:
        for values in itertools.product(*(sweep[k] for k in keys)):
            p = dict(zip(keys, values))
            combos.append(("[sweep] " + ", ".join(f"{k} = {v!r}" for k, v in p.items()), p))
    for i, r in enumerate(explicit):
        combos.append((f"[[runs]] #{i + 1}", dict(r)))
    if not combos:
        combos.append(("[scenario]", {}))
    if "monte_carlo" in doc:  # N draws of the sampled fields, the same for every combination (paired)
        from .montecarlo import DRAW, cross, parse_section

        mc = parse_section(f"{f}: [monte_carlo]", doc["monte_carlo"])
        combos = cross(combos, mc)
        param_keys += [k for k in (*mc["sample"], DRAW) if k not in param_keys]

    runs: list[Run] = []
    seen: set[str] = set()
    for label, p in combos:
        mapping = dict(base)
        for k, v in p.items():
            if k != "draw":  # a Monte Carlo draw's number is a parameter of the run, not of its scenario
                mapping = set_flat(mapping, k, v)
        sc = scenario_from_mapping(mapping, where=f"{f}: {label}")
        try:
            flat = flat_scenario(sc)  # resolves the gains too: an unknown gain name fails here
        except UserError as exc:
            raise UserError(f"{f}: {label}: {exc}") from None
        rid = run_id_of(sc)
        if rid in seen:  # the same resolved run asked for twice: run it once
            continue
        seen.add(rid)
        runs.append(Run(len(runs), rid, p, sc, flat=flat))
    _check_networks(f, runs)
    runs = _named(runs)
    sections = {k: SECTION_PARSERS[k](f"{f}: [{k}]", doc[k]) for k in SECTION_PARSERS if k in doc}
    return Study(path=path, name=meta.get("name", path.stem), description=meta.get("description", ""),
                 doc=doc, text_sha256=hashlib.sha256(text.encode()).hexdigest(),
                 param_keys=tuple(param_keys), runs=tuple(runs), sections=sections)


def _check_networks(f: str, runs) -> None:
    """Every network, route and friction profile must resolve (cheap: reads the catalogue, not the path)."""
    from ..runner import check_network

    done: set[tuple[str, str, str]] = set()
    for r in runs:
        key = (r.scenario.network, r.scenario.route, r.scenario.mu_profile)
        if key in done:
            continue
        done.add(key)
        try:
            check_network(r.scenario)
        except UserError as exc:
            raise UserError(f"{f}: {exc}") from None


def param_value(run: Run, key: str):
    """The run's value of a spec parameter (resolved from the scenario, so defaults are filled in; a flat
    name from the resolved flat fields; a parameter that is no Scenario field, such as a Monte Carlo draw
    or a test's name, from the run)."""
    if is_flat(key):
        return (run.flat or flat_scenario(run.scenario)).get(key)
    if key not in SCENARIO_FIELDS:
        return run.params[key]
    v = getattr(run.scenario, key)
    if key in TABLES:  # a whole table swept as one value
        return ";".join(f"{k}={x:g}" for k, x in v)
    return v


# ------------------------------------------------------------------------------------- readable names
def _name_part(v) -> str:
    text = _fmt(v)
    return "".join(ch if ch.isalnum() or ch in "-+.=" else "-" for ch in text)


def run_name(run: Run) -> str:
    """A readable name of a run: its controller, its other spec parameters (``key=value``) and its seed,
    e.g. ``st-smc_traffic=15_seed=0``. Together with the run id it names the run in ``runs.csv``, the
    records and ``compare``."""
    sc = run.scenario
    parts = [_name_part(sc.controller)]
    for k in run.params:
        if k in ("controller", "seed"):
            continue
        parts.append(f"{k.removeprefix('gains.').removeprefix('vehicle.')}={_name_part(param_value(run, k))}")
    parts.append(f"seed={sc.seed}")
    return "_".join(parts)


def name_of(run: Run) -> str:
    """The run's readable name (one made by :func:`run_name` for a Run built outside :func:`load_study`)."""
    return run.name or run_name(run)


def _named(runs: list[Run]) -> list[Run]:
    """The runs with their readable names; a name two runs would share gets the run id's first digits."""
    names = [run_name(r) for r in runs]
    count: dict[str, int] = {}
    for n in names:
        count[n] = count.get(n, 0) + 1
    return [dataclasses.replace(r, name=n if count[n] == 1 else f"{n}_{r.run_id[:6]}") for r, n in zip(runs, names)]


# ------------------------------------------------------------------------------------- identical runs
def inert_fields(sc: Scenario) -> tuple[str, ...]:
    """The fields of ``sc`` that cannot change its run: without traffic, the seed (it seeds only the
    traffic and SUMO's own randomness, which only the traffic uses), ``traffic_speed_factor`` and
    ``traffic_refill``; with ``disturbance = "none"``, the disturbance's amplitude, start and period.
    The seed also draws the sensor noise, so with any noise it matters; extend this when another field
    draws on it."""
    out: list[str] = []
    if sc.traffic == 0:
        out += ["traffic_speed_factor", "traffic_refill"]
        if not any(getattr(sc, "noise_std", ())):
            out.append("seed")
    if sc.disturbance == "none":
        out += ["d_amp_mps", "d_t0_s", "d_period_s"]
    return tuple(out)


def identical_groups(study: Study) -> list[tuple[list[Run], list[str]]]:
    """Groups of two or more runs of ``study`` that cannot differ: their resolved scenarios are equal
    once the fields without effect (:func:`inert_fields`) are left out. Each group comes with the fields
    in which its runs do differ."""
    groups: dict[str, list[Run]] = {}
    for r in study.runs:
        flat = r.flat or flat_scenario(r.scenario)
        inert = set(inert_fields(r.scenario))
        key = json.dumps({k: _canonical(v) for k, v in flat.items() if k not in inert}, sort_keys=True,
                         default=str)
        groups.setdefault(key, []).append(r)
    out = []
    for runs in groups.values():
        if len(runs) < 2:
            continue
        flats = [r.flat or flat_scenario(r.scenario) for r in runs]
        differ = [k for k in flats[0] if any(fl.get(k) != flats[0].get(k) for fl in flats[1:])]
        out.append((runs, differ))
    return out


def format_identical(study: Study) -> list[str]:
    """``note:`` lines naming the runs that cannot differ (empty when there are none)."""
    groups = identical_groups(study)
    if not groups:
        return []
    n = sum(len(g) for g, _ in groups)
    lines = [f"note: {n} of {study.n_runs} runs cannot differ from another run of the study (they differ only "
             f"in fields that have no effect on them); they will give the same results:"]
    for runs, differ in groups:
        why = ", ".join(differ) or "no scenario field (one scenario under other parameters)"
        because = ", ".join(dict.fromkeys(_INERT_BECAUSE.get(k, "-") for k in differ)) or "-"
        lines.append(f"note:   #{', #'.join(str(r.index + 1) for r in runs)} ("
                     f"{', '.join(r.name for r in runs[:3])}{', ...' if len(runs) > 3 else ''}) differ only in "
                     f"{why}, without effect with {because}")
    return lines


_INERT_BECAUSE = {"seed": "traffic = 0 and no sensor noise", "traffic_speed_factor": "traffic = 0", "traffic_refill": "traffic = 0",
                  "d_amp_mps": "disturbance = none", "d_t0_s": "disturbance = none",
                  "d_period_s": "disturbance = none"}


def format_run_list(study: Study) -> str:
    """The ``--dry-run`` listing: one line per run with its id, readable name and spec parameters, then the
    runs that cannot differ (if any)."""
    keys = list(study.param_keys)
    head = ["#", "run_id", "name", *keys]
    rows = [[str(r.index + 1), r.run_id, r.name, *(_fmt(param_value(r, k)) for k in keys)] for r in study.runs]
    widths = [max(len(h), *(len(row[i]) for row in rows)) for i, h in enumerate(head)]
    lines = [f"{study.path}: {study.n_runs} run(s)" + (f" ({study.name})" if study.name else "")]
    if study.doc.get("sweep"):
        sw = _sweep(str(study.path), study.doc)
        lines.append("sweep: " + " x ".join(f"{k} ({len(v)})" for k, v in sw.items())
                     + (f" + {len(study.doc.get('runs', []))} explicit run(s)" if study.doc.get("runs") else ""))
    lines.append("  ".join(h.ljust(w) for h, w in zip(head, widths)))
    for row in rows:
        lines.append("  ".join(c.ljust(w) for c, w in zip(row, widths)))
    lines += format_identical(study)
    return "\n".join(line.rstrip() for line in lines)


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)
