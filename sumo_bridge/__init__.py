"""lateral-study: lateral path-following control studies on SUMO road networks with real traffic.

The Python API (``docs/api.md``)::

    from sumo_bridge import Scenario, run, run_batch, load_study

    res = run(controller="afsmc-dob", duration_s=20.0, traffic=0)
    res.summary["max_abs_e_y_m"], res.timeseries[["t_s", "e_y_m"]]

The names are imported on first use (``sumo_bridge.api``), so ``import sumo_bridge`` itself stays cheap.

Four rooms whose imports run one way (``tests/test_layering.py`` pins the rules):

- ``sim``: the SUMO-agnostic core (scenario, set-up, the loop, the compiled kernel, results);
- ``sumo``: the only code that talks to SUMO (sessions, the ego, traffic, networks, routes, OSM);
- ``studies``: many runs (specs, the worker pool, batches, Dask, tables, compare);
- ``paper``: the paper reproduction, an application of the three.

At the top: ``runner`` (the composition root: a Scenario becomes a run with a backend), ``api`` (the Python
API), ``cli``, ``bench``, ``package_data`` (the shipped catalogue, default output folders) and ``errors``.
"""

_API = ("Scenario", "RunResult", "run", "run_batch", "load_study", "make_scenario", "RunInterrupted")
_STEP_API = ("Env", "Observation")  # your own controller in Python (docs/step_api.md)

__all__ = [*_API, *_STEP_API, "__version__"]


def __getattr__(name: str):
    if name in _API:
        from . import api

        return getattr(api, name)
    if name in _STEP_API:
        from . import env

        return getattr(env, name)
    if name == "__version__":
        from importlib import metadata

        try:
            return metadata.version("lateral-study")
        except metadata.PackageNotFoundError:  # a checkout on sys.path, not installed
            return "0+unknown"
    raise AttributeError(f"module 'sumo_bridge' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *__all__])
