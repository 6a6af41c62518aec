"""The one declaration per Scenario field (sumo_bridge/sim/fields.py): validation, coercion and the docs'
field table all come from it."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import pytest

from sumo_bridge.errors import UserError
from sumo_bridge.sim.fields import check, field_table, type_word
from sumo_bridge.sim.scenario import SCENARIO_SPECS, Scenario, scenario_from_mapping
from sumo_bridge.sim.scenario_doc import doc_page

REPO = Path(__file__).resolve().parents[2]
NUMBERS = {n: s for n, s in SCENARIO_SPECS.items() if s.kind is float}
UNIT_OF_SUFFIX = {"_s": "s", "_m": "m", "_mps": "m/s", "_mps2": "m/s^2", "_rad": "rad", "_radps": "rad/s"}


def test_the_committed_field_table_is_the_generated_one():
    """docs/scenario.md is generated (python -m sumo_bridge.sim.scenario_doc > docs/scenario.md)."""
    committed = (REPO / "docs" / "scenario.md").read_text()
    assert committed == doc_page(), "docs/scenario.md is stale: python -m sumo_bridge.sim.scenario_doc > docs/scenario.md"
    for name in SCENARIO_SPECS:
        assert f"| `{name}` |" in committed


def test_every_field_is_declared_in_order_with_its_unit():
    assert list(SCENARIO_SPECS) == [f.name for f in dataclasses.fields(Scenario)]
    for name, s in SCENARIO_SPECS.items():
        assert s.help, name
        assert s.default == getattr(Scenario(), name) or s.kind is tuple, name
        if s.optional:  # what "unset" means is said
            assert s.default is None and s.default_text, name
        suffix = next((sfx for sfx in sorted(UNIT_OF_SUFFIX, key=len, reverse=True) if name.endswith(sfx)), None)
        if s.kind is float and suffix:
            assert s.unit == UNIT_OF_SUFFIX[suffix], name


def test_an_integer_spelling_of_every_number_is_its_float():
    """``mu = 1`` is ``mu = 1.0``: the Scenario, its JSON and so its run id (tests/studies/test_run_ids.py)."""
    for name, s in NUMBERS.items():
        value = _valid_integer(name)
        extra = _context(name)
        a = Scenario(**extra, **{name: value})
        b = Scenario(**extra, **{name: float(value)})
        assert type(getattr(a, name)) is float, name
        assert a == b and json.dumps(a.asdict()) == json.dumps(b.asdict()), name
        assert scenario_from_mapping({**extra, name: value}) == b, name
    for table in ("gains", "vehicle", "plant"):
        key = {"gains": "c_1ps", "vehicle": "mass_kg", "plant": "mass_kg"}[table]
        a = Scenario(**{table: ((key, 2),)})
        assert a == Scenario(**{table: ((key, 2.0),)}) == Scenario(**{table: {key: 2}})
        assert type(dict(getattr(a, table))[key]) is float


def _context(name: str) -> dict:
    """Other fields a value of ``name`` needs (a 1 s control period needs a 1 s SUMO step)."""
    return {"sumo_step_s": 1.0} if name == "dt_control_s" else {}


def _valid_integer(name: str) -> int:
    for v in (1, 2, 3, 0):
        try:
            Scenario(**_context(name), **{name: float(v)})
            return v
        except UserError:
            continue
    raise AssertionError(f"no small integer is valid for {name}")


@pytest.mark.parametrize("name", [n for n, s in SCENARIO_SPECS.items() if s.kind in (int, float)])
def test_every_declared_bound_is_enforced_with_the_field_named(name):
    s = SCENARIO_SPECS[name]
    outside = [s.gt] if s.gt is not None else []
    outside += [s.ge - 1] if s.ge is not None else []
    outside += [s.le + 1] if s.le is not None else []
    assert outside or name in ("d_amp_mps", "d_t0_s", "e_y0_m"), f"{name} has no bound"
    bad_types = ["1", True] + ([float("nan"), float("inf")] if s.kind is float else [1.5])
    for v in [s.kind(x) for x in outside] + bad_types:
        with pytest.raises(UserError, match=name):
            Scenario(**_context(name), **{name: v})


@pytest.mark.parametrize("name", [n for n, s in SCENARIO_SPECS.items() if s.choices])
def test_every_declared_choice_is_enforced(name):
    s = SCENARIO_SPECS[name]
    for good in s.choice_names():
        Scenario(**{name: good})
    with pytest.raises(UserError) as exc:
        Scenario(**{name: "no-such-name"})
    msg = str(exc.value)
    assert "no-such-name" in msg and all(c in msg for c in s.choice_names())
    assert (f"unknown {s.noun}" in msg) if s.noun else (f"{name} must be one of" in msg)


def test_the_messages_keep_their_words():
    cases = {"traffic": (-1, "traffic must be an integer >= 0"), "seed": (2**31, "seed must be an integer in 0.."),
             "delay_periods": (10_001, "delay_periods must be an integer in 0..10000 (control periods)"),
             "traffic_refill": (1, "traffic_refill must be true or false"),
             "controller": ("pid9000", "unknown controller 'pid9000'; known: "),
             "config": ("fast", "unknown configuration 'fast'; known: paper, realistic"),
             "mu": (0.0, "mu must be > 0"), "dt_control_s": (0.0, "dt_control_s must be >= 1e-06"),
             "duration_s": (float("inf"), "duration_s must be finite"),
             "sumocfg": (3, "sumocfg must be a string")}
    for name, (v, words) in cases.items():
        with pytest.raises(UserError) as exc:
            Scenario(**{name: v})
        assert str(exc.value).startswith(words), (name, str(exc.value))


def test_the_cross_field_rules_stay():
    for kw, words in (({"mu": 0.5, "mu_profile": "paper-cos"}, "either mu"),
                      ({"dt_control_s": 0.003}, "must divide the SUMO step"),
                      ({"config": "paper", "actuator_tau_s": 0.01}, "needs a rate-limited actuator"),
                      ({"sumo_step_s": 0.0015, "dt_control_s": 0.0005}, "time resolution"),
                      ({"duration_s": 0.001}, "shorter than one SUMO step"),
                      ({"mu_profile": " "}, "mu_profile must be 'none'"),
                      ({"gains": {"c_1ps": float("nan")}}, "gain c_1ps must be finite"),
                      ({"plant": {"mass_kg": 11.0}}, "plant mass_kg (a factor) must be <= 10"),
                      ({"vehicle": {"wheels": 3.0}}, "unknown vehicle parameter 'wheels'")):
        with pytest.raises(UserError, match=re.escape(words)):
            Scenario(**kw)


def test_the_type_words_are_the_study_specs():
    assert type_word(SCENARIO_SPECS["duration_s"]) == "a number" and type_word(SCENARIO_SPECS["traffic"]) == "an integer"
    check(SCENARIO_SPECS["mu"], None)  # an optional field may be unset
    with pytest.raises(UserError, match="duration_s must be a number"):
        check(SCENARIO_SPECS["duration_s"], None)
    table = field_table({"mu": SCENARIO_SPECS["mu"]})
    assert table.splitlines()[2].startswith("| `mu` | number or unset | the lanes' friction | > 0, <= 2 |")
