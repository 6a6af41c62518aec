"""``docs/scenario.md``, generated from the Scenario fields' declarations:
``python -m sumo_bridge.sim.scenario_doc > docs/scenario.md`` (``tests/sim/test_fields.py`` fails while the
committed page is stale)."""

from __future__ import annotations

from .fields import field_table
from .scenario import SCENARIO_SPECS

DOC_HEAD = """\
# Scenario fields

Every field of a scenario (`sumo_bridge/sim/scenario.py`): its type, default, allowed values, unit, the
`lateral-study run` option that sets it, and its meaning. The same names are the keys of a scenario TOML
(`[scenario]`, `lateral-study examples example` shows every one with a comment) and of a study spec's
`[scenario]`, `[sweep]` and `[[runs]]` tables. A number may be written as an integer (`mu = 1` is
`mu = 1.0`: the same scenario and the same run id). "unset" leaves the value to the network or the
configuration, as the default column says. The three tables (`gains`, `vehicle`, `plant`) also take flat
names in studies (`gains.c_1ps`, `vehicle.mass_kg`; `sumo_bridge/sim/flat.py`).

Besides the per-field limits below, a few rules tie fields together (`cross_field_rules` in
`sumo_bridge/sim/scenario.py`): `sumo_step_s` is a whole number of milliseconds (SUMO's time resolution);
`duration_s` is at least one SUMO step and at most 2,000,000 of them; the control period (`dt_control_s`, or
the configuration's) divides `sumo_step_s`; `mu` and a `mu_profile` other than "none" exclude each other;
`actuator_tau_s` needs a rate-limited actuator (the `realistic` configuration's). In the tables, every gain
is finite (its name is checked against the controller's gains when the run is set up), every `vehicle`
entry a positive `VehicleParams` field and every `plant` entry a factor in (0, 10].

This page is generated from the declarations in `sumo_bridge/sim/scenario.py` (each field's
`declare(default, help, unit=..., gt=/ge=/le= or choices=..., flag=...)`, from which its validation and its
`lateral-study run` option come as well; a new field is appended: the order is that of scenario.json
and of the runs.csv columns);
after changing one, regenerate it with `python -m sumo_bridge.sim.scenario_doc > docs/scenario.md`
(`tests/sim/test_fields.py` fails while it is stale).

"""


def doc_page() -> str:
    """The whole of ``docs/scenario.md``."""
    return DOC_HEAD + field_table(SCENARIO_SPECS)


if __name__ == "__main__":  # python -m sumo_bridge.sim.scenario_doc > docs/scenario.md
    print(doc_page(), end="")
