"""lateral-study: lateral path-following control studies on SUMO road networks with real traffic.

Four rooms whose imports run one way (``tests/test_layering.py`` pins the rules):

- ``sim``: the SUMO-agnostic core (scenario, set-up, the loop, the compiled kernel, results);
- ``sumo``: the only code that talks to SUMO (sessions, the ego, traffic, networks, routes, OSM);
- ``studies``: many runs (specs, the worker pool, batches, Dask, tables);
- ``paper``: the paper reproduction, an application of the three.

At the top: ``runner`` (the composition root: a Scenario becomes a run with a backend), ``cli``,
``bench`` and ``errors``.
"""
