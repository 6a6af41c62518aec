"""Run ids depend on values, not spellings (issue 22): ``traffic_speed_factor = 2`` and ``= 2.0`` are one run,
so ``--resume`` of a spec that changed only in such a spelling reruns nothing; and the ids of canonical
(float-spelled) scenarios, which committed results carry, do not change."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from sumo_bridge.errors import UserError
from sumo_bridge.sim.scenario import SCENARIO_SPECS, Scenario, scenario_from_mapping
from sumo_bridge.studies.spec import load_study, run_id_of

REPO = Path(__file__).resolve().parents[2]
NUMBERS = [n for n, s in SCENARIO_SPECS.items() if s.kind is float]


def _context(name: str) -> dict:
    return {"sumo_step_s": 1.0} if name == "dt_control_s" else {}


def _integer_for(name: str) -> int:
    """A small integer that is a valid value of the number field ``name`` (and not its default)."""
    for v in (2, 1, 3, 0):
        try:
            sc = Scenario(**_context(name), **{name: float(v)})
        except UserError:
            continue
        if getattr(sc, name) != SCENARIO_SPECS[name].default:
            return v
    raise AssertionError(f"no small integer is valid for {name}")


def _toml(v) -> str:
    return repr(v) if isinstance(v, float) else str(v)


def test_the_reported_drift_is_gone():
    assert run_id_of(scenario_from_mapping({"traffic_speed_factor": 2})) == \
        run_id_of(scenario_from_mapping({"traffic_speed_factor": 2.0}))
    assert run_id_of(scenario_from_mapping({"sumo_lateral_resolution_m": 1})) == \
        run_id_of(scenario_from_mapping({"sumo_lateral_resolution_m": 1.0}))


@pytest.mark.parametrize("name", NUMBERS)
def test_int_and_float_spellings_of_every_number_give_one_run_id(name, tmp_path):
    v = _integer_for(name)
    ctx = _context(name)
    ids = {run_id_of(Scenario(**ctx, **{name: v})), run_id_of(Scenario(**ctx, **{name: float(v)})),
           run_id_of(scenario_from_mapping({**ctx, name: v}))}
    assert len(ids) == 1, (name, ids)
    assert ids != {run_id_of(Scenario(**ctx))}  # the value does change the id
    for spelling in (v, float(v)):  # as a study spec writes it: base and sweep
        base = "".join(f"{k} = {_toml(x)}\n" for k, x in ctx.items())
        p = tmp_path / f"s_{type(spelling).__name__}.toml"
        p.write_text(f"[scenario]\n{base}[sweep]\n{name} = [{_toml(spelling)}]\n")
        ids.add(load_study(p).runs[0].run_id)
    assert len(ids) == 1, (name, ids)


def test_int_and_float_spellings_of_table_entries_give_one_run_id():
    for table, key in (("gains", "c_1ps"), ("vehicle", "mass_kg"), ("plant", "mass_kg")):
        a = scenario_from_mapping({table: {key: 2}})
        assert run_id_of(a) == run_id_of(scenario_from_mapping({table: {key: 2.0}})) == \
            run_id_of(Scenario(**{table: ((key, 2),)})), table


FAIR = REPO / "results" / "fair_comparison"


@pytest.mark.xfail(not (FAIR / "tune" / "feedback" / "endpoints.csv").exists(), strict=True,
                   reason="results/fair_comparison still holds the second edition: it needs regenerating with the "
                          "third edition's pipeline (the lead runs it from scratch)")
def test_the_committed_fair_comparison_keeps_its_run_ids():
    """The run lists of results/fair_comparison's batches, rebuilt by the current code from the committed
    spec and tuned end points, have exactly the ids of the committed outcomes.csv files."""
    from sumo_bridge.studies.fair import ablation_study, load_fair_spec, mc_study, test_study

    d = FAIR
    spec = load_fair_spec(REPO / "networks" / "studies" / "fair_comparison.toml")
    for stage, study in (("test", test_study), ("monte_carlo", mc_study), ("ablations", ablation_study)):
        committed = pd.read_csv(d / stage / "outcomes.csv", dtype={"run_id": str}).run_id.tolist()
        ids = [r.run_id for r in study(spec, d).runs]
        assert sorted(ids) == sorted(committed), stage


@pytest.mark.slow
def test_resume_of_a_spec_that_changed_only_its_spelling_reruns_nothing(tmp_path):
    from sumo_bridge.studies.batch import run_batch

    spec = tmp_path / "s.toml"
    spec.write_text('[scenario]\nnetwork = "paper_track"\nduration_s = 0.5\ntraffic = 0\n'
                    "traffic_speed_factor = 2.0\n[sweep]\nsumo_lateral_resolution_m = [0.0, 1.0]\n")
    out = tmp_path / "out"
    first = run_batch(load_study(spec), out, workers=1, progress=False)
    assert first.n_ran == 2 and first.n_missing == 0
    before = (out / "runs.csv").read_bytes()
    spec.write_text(spec.read_text().replace("2.0", "2").replace("[0.0, 1.0]", "[0, 1]"))
    again = run_batch(load_study(spec), out, workers=1, resume=True, progress=False)
    assert again.n_skipped == 2 and again.n_ran == 0
    assert (out / "runs.csv").read_bytes() == before
