"""Study specs: one TOML file -> a validated, ordered list of runs (mesa ``batch_run`` style).

A spec has three tables::

    [study]                 # optional: name, description
    [scenario]              # the base scenario: any Scenario field
    [sweep]                 # field = [values, ...]; the Cartesian product gives the runs
    [[runs]]                # optional explicit runs: base + these keys (appended after the sweep)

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
from dataclasses import dataclass
from pathlib import Path

from ..errors import UserError
from ..sim.scenario import SCENARIO_FIELDS, Scenario, read_toml, scenario_from_mapping

TOP_LEVEL_KEYS = ("study", "scenario", "sweep", "runs")
STUDY_KEYS = ("name", "description")


@dataclass(frozen=True)
class Run:
    """One run of a study: its id, the parameters the spec set for it, and the resolved scenario."""

    index: int  # 0-based position in the spec's run order
    run_id: str
    params: dict  # the swept / explicitly listed parameters of this run (spec order)
    scenario: Scenario


@dataclass(frozen=True)
class Study:
    path: Path
    name: str
    description: str
    doc: dict  # the parsed TOML document
    text_sha256: str
    param_keys: tuple[str, ...]  # union of the sweep's and the explicit runs' keys, in spec order
    runs: tuple[Run, ...]

    @property
    def n_runs(self) -> int:
        return len(self.runs)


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


_TYPE_WORDS = {
    "str": ("a string", (str,)),
    "str | None": ("a string", (str,)),
    "int": ("an integer", (int,)),
    "float": ("a number", (int, float)),
    "float | None": ("a number", (int, float)),
    "bool": ("true or false", (bool,)),
    "tuple": ("a table of name = number", (dict,)),
}


def _check_type(where: str, key: str, value) -> None:
    ann = str(SCENARIO_FIELDS[key].type)
    word, types = _TYPE_WORDS.get(ann, (None, None))
    if types is None:  # pragma: no cover - a new field type: let Scenario validate it
        return
    ok = isinstance(value, types) and (bool in types or not isinstance(value, bool))
    if not ok:
        default = SCENARIO_FIELDS[key].default
        hint = f"; default {default!r}" if default not in ((), None) else ""
        raise UserError(f"{where}: {key} must be {word}, got {value!r} ({type(value).__name__}){hint}")


def _check_keys(where: str, table: dict) -> None:
    unknown = [k for k in table if k not in SCENARIO_FIELDS]
    if unknown:
        raise UserError(f"{where}: unknown key(s) {unknown}; allowed: {', '.join(SCENARIO_FIELDS)}")
    for k, v in table.items():
        _check_type(f"{where}", k, v)


def _read(path: Path) -> tuple[dict, str]:
    return read_toml(path, "study spec")


def load_study(path: Path) -> Study:
    """Parse and fully validate a study spec; no SUMO is started."""
    path = Path(path)
    doc, text = _read(path)
    f = str(path)
    unknown = [k for k in doc if k not in TOP_LEVEL_KEYS]
    if unknown:
        raise UserError(f"{f}: unknown top-level key(s) {unknown}; allowed tables: "
                        "[study], [scenario], [sweep], [[runs]]")
    if not any(k in doc for k in ("scenario", "sweep", "runs")):
        raise UserError(f"{f}: the spec is empty (it defines no runs); expected a [scenario] table and a [sweep] table "
                        "and/or [[runs]]")
    meta = doc.get("study", {})
    if not isinstance(meta, dict):
        raise UserError(f"{f}: [study] must be a table with keys {', '.join(STUDY_KEYS)}")
    bad = [k for k in meta if k not in STUDY_KEYS]
    if bad:
        raise UserError(f"{f}: [study]: unknown key(s) {bad}; allowed: {', '.join(STUDY_KEYS)}")
    for k in STUDY_KEYS:
        if k in meta and not isinstance(meta[k], str):
            raise UserError(f"{f}: [study]: {k} must be a string, got {meta[k]!r}")
    base = doc.get("scenario", {})
    if not isinstance(base, dict):
        raise UserError(f"{f}: [scenario] must be a table of Scenario fields")
    _check_keys(f"{f}: [scenario]", base)
    sweep = doc.get("sweep", {})
    if not isinstance(sweep, dict):
        raise UserError(f"{f}: [sweep] must be a table of field = [values]")
    for k, vals in sweep.items():
        if k not in SCENARIO_FIELDS:
            raise UserError(f"{f}: [sweep]: unknown key {k!r}; allowed: {', '.join(SCENARIO_FIELDS)}")
        if not isinstance(vals, list) or not vals:
            raise UserError(f"{f}: [sweep]: {k} must be a non-empty list of values, got {vals!r}")
        for v in vals:
            _check_type(f"{f}: [sweep]", k, v)
    explicit = doc.get("runs", [])
    if not isinstance(explicit, list) or not all(isinstance(r, dict) for r in explicit):
        raise UserError(f"{f}: runs must be an array of tables ([[runs]]) of Scenario fields")
    for i, r in enumerate(explicit):
        _check_keys(f"{f}: [[runs]] #{i + 1}", r)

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

    runs: list[Run] = []
    seen: set[str] = set()
    for label, p in combos:
        sc = scenario_from_mapping({**base, **p}, where=f"{f}: {label}")
        rid = run_id_of(sc)
        if rid in seen:  # the same resolved run asked for twice: run it once
            continue
        seen.add(rid)
        runs.append(Run(len(runs), rid, p, sc))
    _check_networks(f, runs)
    return Study(path=path, name=meta.get("name", path.stem), description=meta.get("description", ""),
                 doc=doc, text_sha256=hashlib.sha256(text.encode()).hexdigest(),
                 param_keys=tuple(param_keys), runs=tuple(runs))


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
    """The run's value of a spec parameter (resolved from the scenario, so defaults are filled in; a
    parameter that is no Scenario field, such as a Monte Carlo draw or a test's name, from the run)."""
    if key not in SCENARIO_FIELDS:
        return run.params[key]
    v = getattr(run.scenario, key)
    if key == "gains":
        return ";".join(f"{k}={x:g}" for k, x in v)
    return v


def format_run_list(study: Study) -> str:
    """The ``--dry-run`` listing: one line per run with its id and its spec parameters."""
    keys = list(study.param_keys)
    head = ["#", "run_id", *keys]
    rows = [[str(r.index + 1), r.run_id, *(_fmt(param_value(r, k)) for k in keys)] for r in study.runs]
    widths = [max(len(h), *(len(row[i]) for row in rows)) for i, h in enumerate(head)]
    lines = [f"{study.path}: {study.n_runs} run(s)" + (f" ({study.name})" if study.name else "")]
    if study.doc.get("sweep"):
        sw = study.doc["sweep"]
        lines.append("sweep: " + " x ".join(f"{k} ({len(v)})" for k, v in sw.items())
                     + (f" + {len(study.doc.get('runs', []))} explicit run(s)" if study.doc.get("runs") else ""))
    lines.append("  ".join(h.ljust(w) for h, w in zip(head, widths)))
    for row in rows:
        lines.append("  ".join(c.ljust(w) for c, w in zip(row, widths)))
    return "\n".join(line.rstrip() for line in lines)


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)
