"""The summary schema is declared once (``RunSummary``): the loop fills it, ``SUMMARY_METRICS`` and the
``runs.csv`` metrics are its field names, ``summary.json`` writes them in that order after the header."""

from __future__ import annotations

import dataclasses
import json
import math

from sumo_bridge.runner import RunTask, TaskResult, execute_task, prepare, summary_header, summary_record
from sumo_bridge.sim.loop import NullBackend, run_episode
from sumo_bridge.sim.results import RUNS_METRICS, SUMMARY_METRICS, WALL_METRICS, RunSummary, write_json
from sumo_bridge.sim.scenario import Scenario
from vehiclemodel.path import PathCol, circle_path


def _setup():
    sc = Scenario(controller="stanley", traffic=0, duration_s=0.2)
    return sc, prepare(sc, path=circle_path(80.0, 200.0).with_column(PathCol.VREF_MPS, 10.0))


def test_the_metrics_are_the_fields_of_run_summary():
    assert SUMMARY_METRICS == tuple(f.name for f in dataclasses.fields(RunSummary))
    # the wall-clock times (the run's, and the MPC planner's per solve) stay out of runs.csv
    assert set(WALL_METRICS) == {m for m in SUMMARY_METRICS if m.startswith("wall") or m.startswith("mpc_solve_")}
    assert RUNS_METRICS == tuple(m for m in SUMMARY_METRICS if m not in WALL_METRICS)
    assert len(SUMMARY_METRICS) == 47 and len(set(SUMMARY_METRICS)) == 47  # + the traffic rules (issue 25): 47


def test_a_run_fills_every_metric_and_the_record_keeps_the_order(tmp_path):
    sc, setup = _setup()
    _rows, summ = run_episode(setup, NullBackend())
    assert isinstance(summ, RunSummary) and summ.completed and summ.end_reason == "duration"
    assert summ.wall_s >= summ.wall_loop_s > 0.0  # set by the loop, not left at the NaN default
    assert list(summ.as_dict()) == list(SUMMARY_METRICS)
    rec = summary_record(sc, setup, summ)
    assert list(rec) == [*summary_header(sc, setup), *SUMMARY_METRICS]
    write_json(tmp_path / "summary.json", rec)
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert list(saved) == list(rec)
    assert saved["max_sumo_drift_m"] is None and math.isnan(summ.max_sumo_drift_m)  # offline: no SUMO pose


def test_execute_task_returns_a_typed_result():
    sc, _setup_unused = _setup()
    ok = execute_task(RunTask("a", dataclasses.replace(sc, network="paper_track"), sumo="none", rows=False))
    assert isinstance(ok, TaskResult) and ok.status == "ok" and ok.rows is None and ok.error == ""
    assert ok.n_rows == 21 and list(ok.summary)[-len(SUMMARY_METRICS):] == list(SUMMARY_METRICS)
    bad = execute_task(RunTask("b", dataclasses.replace(sc, network="no_such_network"), sumo="none"))
    assert bad.status == "error" and bad.summary is None and "no_such_network" in bad.error
    assert RunTask("c", sc).retry().attempt == 2


def test_the_nominal_model_and_the_plant_hold_the_vehicle_alike():
    """controllers and vehiclemodel do not import each other, so each declares where the vehicle's six
    parameters sit in its array; they must agree (names, order, values)."""
    from controllers.base import NOM_VEHICLE_FIELDS, Nom, nominal_array
    from vehiclemodel.dynamics import P, plant_array
    from vehiclemodel.params import SINGLE_TRACK_LAYOUT, ActuatorParams, VehicleParams

    assert [m.name for m in Nom][:6] == [m.name for m in P][:6] == [n for n, _ in SINGLE_TRACK_LAYOUT]
    assert NOM_VEHICLE_FIELDS == tuple(f for _, f in SINGLE_TRACK_LAYOUT)
    v = VehicleParams().perturbed(0.1)
    assert list(nominal_array(v, 5.0, 0.5)[:6]) == list(plant_array(v, ActuatorParams())[:6]) == [
        getattr(v, f) for f in NOM_VEHICLE_FIELDS]
