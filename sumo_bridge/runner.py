"""Run one scenario into a folder: ``timeseries.csv``, ``summary.json``, ``scenario.json`` and a PNG."""

from __future__ import annotations

import math
import sys
from pathlib import Path

from .loop import NullBackend, prepare, run_episode
from .results import write_json, write_timeseries
from .scenario import Scenario


def make_backend(name: str, gui: bool = False):
    if name == "none":
        return NullBackend()
    from .backend import SumoBackend

    return SumoBackend(api_name=name, gui=gui)


def run_scenario(sc: Scenario, backend: str = "libsumo", gui: bool = False, progress: bool = False):
    """Prepare and run; returns (setup, timeseries rows, summary)."""
    setup = prepare(sc)
    bar = None
    cb = None
    if progress:
        from tqdm import tqdm

        n = int(round(sc.duration_s / sc.sumo_step_s))
        bar = tqdm(total=n, unit="step", desc=f"{sc.controller} [{sc.config}]", file=sys.stderr,
                   leave=False, mininterval=0.5, disable=None)

        def cb(i, n_steps):
            bar.n = i
            bar.refresh()

    try:
        rows, summary = run_episode(setup, make_backend(backend if setup.net_file else "none", gui), progress=cb)
    finally:
        if bar is not None:
            bar.close()
    summary = {**summary_header(sc, setup), **summary}
    return setup, rows, summary


def summary_header(sc: Scenario, setup) -> dict:
    return {
        "network": sc.network, "route": sc.route or "default", "controller": sc.controller,
        "config": sc.config, "speed_profile": sc.speed_profile, "seed": sc.seed, "traffic": sc.traffic,
        "uncertainty": sc.uncertainty, "tyre": sc.resolved_tyre, "disturbance": sc.disturbance,
        "dt_control_s": sc.resolved_dt_control_s, "sumo_step_s": sc.sumo_step_s,
        "route_length_m": setup.path.length_m, "path_smoothing_max_dev_m": setup.path.info.get("smoothing_max_dev_m", math.nan),
    }


def run_to_dir(sc: Scenario, out: Path, backend: str = "libsumo", gui: bool = False, progress: bool = False,
               plot: bool = True) -> dict:
    out = Path(out)
    setup, rows, summary = run_scenario(sc, backend, gui, progress)
    write_timeseries(out / "timeseries.csv", rows)
    write_json(out / "scenario.json", {**sc.asdict(), "gains_resolved": _gains_dict(setup)})
    write_json(out / "summary.json", summary)
    if plot:
        from .plots import plot_run

        plot_run(out)
    return summary


def _gains_dict(setup) -> dict:
    import dataclasses

    return {f.name: getattr(setup.gains, f.name) for f in dataclasses.fields(setup.gains)}
