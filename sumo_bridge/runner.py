"""The composition root: a Scenario becomes a run with a traffic backend.

``prepare`` resolves the scenario's road on its SUMO network (``sumo_bridge.sumo.road``) and the rest in
the SUMO-agnostic core (``sumo_bridge.sim.setup``); ``run_scenario`` runs it with libsumo, TraCI or no
SUMO; ``run_to_dir`` writes a run folder (``timeseries.csv``, ``summary.json``, ``scenario.json``, a PNG);
``execute_task`` is the per-task work the worker pool and the Dask helpers call.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import platform
import signal
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vehiclemodel.path import ReferencePath

from .sim.loop import NullBackend, RunInterrupted, TrafficBackend, run_episode
from .sim.results import RunSummary, write_json, write_timeseries
from .sim.scenario import Scenario
from .sim.setup import Road, RunSetup
from .sim.setup import prepare as prepare_on


def prepare(sc: Scenario, path: ReferencePath | None = None, start_s_m: float = 10.0) -> RunSetup:
    """The run set-up of a scenario: on its SUMO network, or offline on ``path`` when one is given."""
    if path is not None:
        return prepare_on(sc, Road.offline(path, start_s_m))
    return prepare_on(sc, road(sc))


ROAD_KEY_FIELDS = ("network", "route", "path_tol_m", "mu_profile", "duration_s", "sumocfg", "routes", "additional")
"""The Scenario fields a Road depends on (``sumo_bridge.sumo.road.road_of``)."""


def road(sc: Scenario) -> Road:
    """The scenario's Road, memoised in this process by the fields it depends on: a worker that runs many
    scenarios on one road (a tuner, a Monte Carlo study) builds its reference path once. A network file
    given by path is keyed on its modification time too, so an edited file is read again."""
    key = tuple(getattr(sc, f) for f in ROAD_KEY_FIELDS)
    p = Path(sc.network)
    stamp = p.stat().st_mtime_ns if p.is_file() else None
    return _road_cached(key + (stamp,), sc)


def _road_cached(key: tuple, sc: Scenario) -> Road:
    hit = _ROADS.get(key)
    if hit is None:
        from .sumo.road import road_of

        hit = road_of(sc)
        if len(_ROADS) >= 16:  # a few roads per worker at most; drop the oldest
            _ROADS.pop(next(iter(_ROADS)))
        _ROADS[key] = hit
    return hit


_ROADS: dict[tuple, Road] = {}


def sumo_version() -> str:
    """SUMO's version string (git describe of the wheel's build)."""
    from .sumo.session import sumo_version as version

    return version()


def is_catalogue_network(name: str) -> bool:
    """Whether ``name`` is a network of the shipped catalogue (else it is a path)."""
    from .sumo.network import catalogue

    return name in catalogue()


def check_network(sc: Scenario) -> None:
    """That the scenario's network, route and friction profile resolve (no path is built)."""
    from .sumo.road import check_network as check

    check(sc)


def make_backend(name: str, gui: bool = False) -> TrafficBackend:
    """``libsumo``, ``traci`` (a socket; also for ``gui``) or ``none`` (offline)."""
    if name == "none":
        return NullBackend()
    from .sumo.backend import SumoBackend

    return SumoBackend(api_name=name, gui=gui)


def attach_warmup(be: TrafficBackend, stop: threading.Event | None, progress) -> TrafficBackend:
    """``be`` with the run's stop flag ``stop``, which SUMO's warm-up before the ego departs also reads
    between its chunks, and the warm-up's progress line ``progress`` (``sumo_bridge.sumo.warmup.Progress``);
    a backend without a warm-up (offline) ignores both."""
    if hasattr(be, "warmup_progress"):
        be.should_stop = stop.is_set if stop is not None else None
        be.warmup_progress = progress
    return be


def warmup_line(sumo_time_s: float, depart_s: float, n_vehicles: int, wall_s: float, note: str) -> None:
    """The warm-up's progress line on stderr (``sumo_bridge.sumo.warmup.Progress``): on a terminal rewritten in
    place at most twice a second, elsewhere (a log) only its last state."""
    tty = sys.stderr.isatty()
    if not note and (not tty or wall_s - _WARMUP_SHOWN[0] < 0.5):
        return
    _WARMUP_SHOWN[0] = 0.0 if note else wall_s
    if note == "cached":
        text = f"warm-up: SUMO's state at {sumo_time_s:g} s taken from the cache"
    elif note == "start":
        text = f"warm-up: SUMO from {sumo_time_s:g} s to the ego's departure at {depart_s:g} s ..."
    else:
        text = (f"warm-up: SUMO time {sumo_time_s:.0f} / {depart_s:g} s, {n_vehicles} vehicles, {wall_s:.1f} s"
                + (f" ({note})" if note else ""))
    newline = note and (note != "start" or not tty)
    print(("\r" if tty else "") + text.ljust(72), end="\n" if newline else "", file=sys.stderr, flush=True)


_WARMUP_SHOWN = [0.0]  # wall time of the warm-up line last shown


def run_scenario(sc: Scenario, backend: str = "libsumo", gui: bool = False, progress: bool = False,
                 stop: threading.Event | None = None, trace: list | None = None):
    """Prepare and run; returns (setup, timeseries rows, summary). ``stop`` set (by
    :func:`stop_on_signals`) ends the run after the current SUMO step with
    :class:`~sumo_bridge.sim.loop.RunInterrupted`; ``trace``: a list that receives the control-rate trace
    of the scenario's trace window (:data:`sumo_bridge.sim.loop.TRACE_COLUMNS`). ``backend`` ``auto``:
    offline without traffic (:func:`backend_for`)."""
    backend = backend_for(sc, backend)
    setup = prepare(sc)
    bar = None
    cb = None
    if progress:
        from tqdm import tqdm

        n = int(round(sc.duration_s / sc.sumo_step_s))

        def cb(i, n_steps):  # the bar from the first step on: the warm-up's line comes before it
            nonlocal bar
            if bar is None:
                bar = tqdm(total=n, unit="step", desc=f"{sc.controller} [{sc.config}]", file=sys.stderr,
                           leave=False, mininterval=0.5, disable=None)
            bar.n = i
            bar.refresh()

    try:
        be = attach_warmup(make_backend(backend if setup.net_file else "none", gui), stop,
                           warmup_line if progress else None)
        rows, summary = run_episode(setup, be, progress=cb, should_stop=stop.is_set if stop is not None else None,
                                    trace=trace)
    except RunInterrupted as exc:  # the same header on the partial summary, then on up
        exc.summary = summary_record(sc, setup, exc.summary)
        exc.setup = setup
        raise
    finally:
        if bar is not None:
            bar.close()
    return setup, rows, summary_record(sc, setup, summary)


@contextlib.contextmanager
def stop_on_signals():
    """An event that Ctrl-C (SIGINT) and SIGTERM (``kill``, SLURM's ``scancel``) set while inside, instead
    of raising wherever the program happens to be (inside the compiled kernel a KeyboardInterrupt would
    surface as a SystemError): the loop checks it after every SUMO step and ends the run as interrupted,
    its rows kept. A second signal raises KeyboardInterrupt at once. Main thread only (elsewhere the event
    is never set)."""
    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def handler(signum, frame):
        if stop.is_set():
            raise KeyboardInterrupt
        stop.set()

    old_int = signal.signal(signal.SIGINT, handler)
    old_term = signal.signal(signal.SIGTERM, handler)
    try:
        yield stop
    finally:
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)


def scenario_label(sc: Scenario) -> str:
    """What a run drives on, for its summary and messages: the network, or the SUMO configuration."""
    return f"{sc.network}" if not sc.sumocfg else f"sumocfg {sc.sumocfg}"


def summary_header(sc: Scenario, setup: RunSetup) -> dict:
    """The scenario's identifying fields at the head of a run's summary."""
    return {
        "network": scenario_label(sc), "route": sc.route or "default", "controller": sc.controller,
        "config": sc.config, "speed_profile": sc.speed_profile, "seed": sc.seed, "traffic": sc.traffic,
        "uncertainty": sc.uncertainty, "tyre": sc.resolved_tyre, "disturbance": sc.disturbance,
        "dt_control_s": sc.resolved_dt_control_s, "sumo_step_s": sc.sumo_step_s,
        "route_length_m": setup.path.length_m,
        "path_smoothing_max_dev_m": setup.path.info.get("smoothing_max_dev_m", math.nan),
    }


def summary_record(sc: Scenario, setup: RunSetup, summary: RunSummary) -> dict:
    """The summary record of a run, as ``summary.json`` holds it: :func:`summary_header`, then the metrics
    of :class:`~sumo_bridge.sim.results.RunSummary` in :data:`~sumo_bridge.sim.results.SUMMARY_METRICS`
    order."""
    return {**summary_header(sc, setup), **summary.as_dict()}


def run_to_dir(sc: Scenario, out: Path, backend: str = "libsumo", gui: bool = False, progress: bool = False,
               plot: bool = True) -> dict:
    """Run a scenario into the folder ``out``; returns the summary.

    Ctrl-C or SIGTERM during the run writes the time series so far and a summary with ``completed =
    false, end_reason = "interrupted"`` (no figure), then re-raises :class:`~sumo_bridge.sim.loop.RunInterrupted`.
    """
    return run_into_dir(sc, out, backend, gui, progress, plot)[2]


def run_into_dir(sc: Scenario, out: Path, backend: str = "libsumo", gui: bool = False, progress: bool = False,
                 plot: bool = True):
    """:func:`run_to_dir` returning (setup, timeseries rows, summary)."""
    out = Path(out)
    trace: list = []
    try:
        with stop_on_signals() as stop:
            setup, rows, summary = run_scenario(sc, backend, gui, progress, stop=stop, trace=trace)
    except RunInterrupted as exc:
        with _deferred_sigint():
            write_run_files(out, sc, exc.setup, exc.rows, exc.summary, trace)
        raise
    write_run_files(out, sc, setup, rows, summary, trace)
    if plot:
        from .sim.plots import plot_run

        plot_run(out)
    return setup, rows, summary


RUN_FILES = ("timeseries.csv", "scenario.json", "summary.json", "lateral_error.png", "trace.csv")
"""The files of a run folder."""


def write_run_files(out: Path, sc: Scenario, setup: RunSetup, rows, summary: dict, trace=None) -> None:
    """``timeseries.csv``, ``scenario.json``, ``summary.json`` and, with a trace window, ``trace.csv`` of a
    run (each written atomically)."""
    write_timeseries(out / "timeseries.csv", rows)
    if sc.trace_duration_s > 0:
        from .sim.loop import TRACE_COLUMNS
        from .sim.results import atomic_write_text, csv_text

        atomic_write_text(out / "trace.csv", csv_text(TRACE_COLUMNS, trace or []))
    write_json(out / "scenario.json", {**sc.asdict(), "gains_resolved": setup.gains_dict()})
    write_json(out / "summary.json", summary)


@contextlib.contextmanager
def _deferred_sigint():
    """A second Ctrl-C while the partial results are written must not cut them short (main thread)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got = []
    old = signal.signal(signal.SIGINT, lambda signum, frame: got.append(signum))
    old_term = signal.signal(signal.SIGTERM, lambda signum, frame: got.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
        signal.signal(signal.SIGTERM, old_term)


def worker_name() -> str:
    return f"{platform.node()}:{os.getpid()}"


@dataclass(frozen=True)
class RunTask:
    """One run for a worker (:func:`execute_task`): the pool, the Dask helpers, the batch and the tuner pass
    these.

    ``sumo``: the backend, as :func:`backend_for` takes it (``libsumo``, ``traci``, ``none``, or ``auto``:
    offline when the scenario has no traffic). ``ts_path``: write the time series there; without one the
    rows come back in the result (``rows`` True, for remote workers) or are dropped (``rows`` False: the
    summary alone). ``network_path``: a network file the Dask client did not ship, which every worker must
    have at that path. ``attempt`` counts from 1; a retry is the same task with ``attempt + 1``.
    """

    run_id: str
    scenario: Scenario
    attempt: int = 1
    sumo: str = "libsumo"
    ts_path: str | None = None
    rows: bool = True
    network_path: str | None = None

    def retry(self) -> "RunTask":
        """The same task, one attempt later."""
        return dataclasses.replace(self, attempt=self.attempt + 1)


@dataclass
class TaskResult:
    """What a worker returns for a :class:`RunTask`.

    ``status``: ``ok`` (the run produced its results; see ``summary["completed"]``), ``error`` (it raised:
    ``error`` says what) or ``crashed`` (its worker died; set by the caller). ``summary``: the summary record
    (:func:`summary_record`, the keys of ``summary.json``) of an ``ok`` run; ``n_rows`` its time-series
    rows; ``rows`` the time series itself when the task asked for it back; ``wall_s`` [s] the run's wall
    time (None when unknown); ``worker``: ``host:pid`` of the process that ran it.
    """

    run_id: str
    status: str
    wall_s: float | None = None
    worker: str = ""
    summary: dict | None = None
    n_rows: int | None = None
    rows: np.ndarray | None = None
    error: str = ""


def execute_task(task: RunTask) -> TaskResult:
    """Run one scenario in *this* process (libsumo: one simulation per process at a time). Never raises:
    an exception is a result of status ``error`` (the caller retries once, then records it)."""
    t0 = time.perf_counter()
    try:
        sc = task.scenario
        _setup, rows, summary = run_scenario(sc, backend=backend_for(sc, task.sumo))
    except Exception as exc:  # the parent retries once, then records status = error
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        return TaskResult(task.run_id, "error", time.perf_counter() - t0, worker_name(),
                          error=f"{type(exc).__name__}: {msg}")
    res = TaskResult(task.run_id, "ok", summary.get("wall_s", time.perf_counter() - t0), worker_name(),
                     summary=summary, n_rows=int(len(rows)))
    if task.ts_path:
        write_timeseries(Path(task.ts_path), rows)
    elif task.rows:
        res.rows = rows
    return res


def backend_for(sc: Scenario, sumo: str = "libsumo") -> str:
    """The backend a run uses: ``sumo`` as given, except ``auto``, which runs a scenario without traffic
    offline (``none``: the kernel alone; SUMO would only add the traffic, so the lateral errors are the
    same) and one with traffic through libsumo."""
    if sumo == "auto":  # the user's own demand is traffic too
        return "none" if sc.traffic == 0 and not (sc.sumocfg or sc.routes or sc.additional) else "libsumo"
    return sumo
