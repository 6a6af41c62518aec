"""The SUMO-agnostic simulation core: Scenario -> RunSetup -> run_episode -> rows and a RunSummary.

- ``scenario``: the frozen Scenario (from the command line or TOML, validated at the boundary) and the
  configurations; ``setup``: Road + Scenario -> the frozen, typed RunSetup (plant, controller, speed
  profile, feasibility, the E4 stability check);
- ``loop``: ``run_episode`` and ``episode`` (the one loop, as a generator with stage points), the coupling
  health and the summary; ``context``: the ``TrafficBackend`` protocol, the per-step ``TrafficContext`` and
  the offline ``NullBackend`` (re-exported by ``loop``); ``model_side``: the model side of one run (state
  arrays, kernel calls, rows); ``episode``: offline stretches in one compiled call; ``bounds``: running
  lower bounds for early stopping; ``planning``: the MPC's planner between kernel calls; ``stage``: the
  step API's stage points; ``kernel``: the compiled plant + controller between two SUMO steps;
- ``traffic``: where background vehicles start (pure); ``results``: the one results schema (the time-series
  columns, the ``RunSummary`` dataclass whose fields are the summary metrics), the atomic writers and the
  one markdown-table writer; ``flat``: the flat, stable names of a resolved scenario (``vehicle.mass_kg``, ``gains.c_1ps``);
  ``plots``: figures from saved CSVs (matplotlib's object API, no backend switched).

May import ``vehiclemodel``, ``controllers`` and ``sumo_bridge.errors``; never libsumo, traci, sumolib,
nor ``sumo_bridge.sumo``, ``studies``, ``paper``, ``runner``, ``cli`` or ``bench``.
"""
