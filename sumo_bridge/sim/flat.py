"""Flat, stable names for every resolved field of a scenario: the ``runs.csv`` columns and sweep keys.

A scenario's scalar fields keep their names (``controller``, ``traffic``, ``mu``; ``tyre``, ``dt_control_s``,
``plant_substeps`` and ``plant_integrator`` resolved from the configuration, ``route`` "default" for the
network's default); its two
tables are spread out with a prefix, each field resolved (defaults filled in):

- ``vehicle.<field>`` for every field of :class:`vehiclemodel.params.VehicleParams` (``vehicle.mass_kg``);
- ``plant.<field>``: the plant-only factor of each of those fields (1 unless the scenario's ``plant`` table
  says otherwise; Monte Carlo draws live there);
- ``gains.<field>`` for every gain of the scenario's controller in its configuration (``gains.c_1ps``).

``actuator_tau_s`` is resolved from the configuration (None for an actuator without a lag).
The same names are sweepable in a study spec (``[sweep] "vehicle.mass_kg" = [1400.0, 1600.0]``) and
accepted by the Python API's keyword overrides; :func:`set_flat` writes one into a scenario mapping.
"""

from __future__ import annotations

import dataclasses

from vehiclemodel.params import VehicleParams

from ..errors import UserError, did_you_mean
from .scenario import SCENARIO_FIELDS, SCENARIO_TABLES, Scenario
from .setup import controller_gains

TABLES: tuple[str, ...] = SCENARIO_TABLES
"""The scenario tables whose fields get flat ``<table>.<field>`` names (gains, vehicle, plant)."""

VEHICLE_FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(VehicleParams))


def flat_scenario(sc: Scenario) -> dict:
    """Every resolved field of ``sc`` under its flat name (see the module docstring), in a fixed order:
    the Scenario's fields as declared, then ``vehicle.*``, then ``gains.*`` in the law's field order."""
    out: dict = {}
    for name in SCENARIO_FIELDS:
        if name in TABLES:
            continue
        out[name] = getattr(sc, name)
    out["route"] = sc.route or "default"
    out["tyre"] = sc.resolved_tyre
    out["dt_control_s"] = sc.resolved_dt_control_s
    out["plant_substeps"] = sc.resolved_plant_substeps
    out["plant_integrator"] = sc.resolved_plant_integrator
    if "actuator_tau_s" in out:
        act = sc.actuator
        out["actuator_tau_s"] = act.tau_s if act.mode == "rate" else None
    vehicle = VehicleParams(**sc.vehicle_dict())
    for name in VEHICLE_FIELDS:
        out[f"vehicle.{name}"] = getattr(vehicle, name)
    plant = dict(getattr(sc, "plant", ()))
    if "plant" in TABLES:
        for name in VEHICLE_FIELDS:
            out[f"plant.{name}"] = float(plant.get(name, 1.0))
    _spec, gains = controller_gains(sc)
    for f in dataclasses.fields(gains):
        out[f"gains.{f.name}"] = float(getattr(gains, f.name))
    return out


def is_flat(key: str) -> bool:
    """Whether ``key`` is a ``<table>.<field>`` name."""
    table, dot, field = key.partition(".")
    return bool(dot) and table in TABLES and bool(field)


def check_flat(key: str, where: str) -> None:
    """A UserError unless ``key`` is a scenario field or a valid flat name (a gain's name is checked when the
    run is built, against its controller)."""
    if key in SCENARIO_FIELDS:
        return
    table, dot, field = key.partition(".")
    if not is_flat(key):
        raise UserError(f"{where}: unknown key {key!r}{did_you_mean(key, SCENARIO_FIELDS)}; allowed: "
                        f"{', '.join(SCENARIO_FIELDS)}, "
                        f"vehicle.<field> or gains.<name>")
    if table in ("vehicle", "plant") and field not in VEHICLE_FIELDS:
        raise UserError(f"{where}: unknown {table} parameter {field!r} in {key!r}"
                        f"{did_you_mean(field, VEHICLE_FIELDS)}; known: "
                        f"{', '.join(VEHICLE_FIELDS)}")


def set_flat(mapping: dict, key: str, value) -> dict:
    """A copy of the scenario mapping ``mapping`` with ``key`` set: a scenario field replaces its value, a
    flat name sets one entry of its table and keeps the table's other entries."""
    out = dict(mapping)
    if not is_flat(key):
        out[key] = value
        return out
    table, _, field = key.partition(".")
    cur = out.get(table) or {}
    cur = dict(cur.items() if isinstance(cur, dict) else cur)
    cur[field] = value
    out[table] = cur
    return out


def flatten_tables(mapping: dict) -> dict:
    """A mapping whose ``vehicle`` / ``gains`` sub-tables are spread into flat names (``{"vehicle":
    {"mass_kg": 1}}`` -> ``{"vehicle.mass_kg": 1}``); other keys as they are."""
    out = {}
    for k, v in mapping.items():
        if k in TABLES and isinstance(v, dict):
            for f, x in v.items():
                out[f"{k}.{f}"] = x
        else:
            out[k] = v
    return out


__all__ = ["flat_scenario", "is_flat", "check_flat", "set_flat", "flatten_tables", "TABLES", "VEHICLE_FIELDS"]
