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
                 stop: threading.Event | None = None, trace: list | None = None, bound=None, out: Path | None = None,
                 note=None, record_neighbours_m: float | None = None):
    """Prepare and run; returns (setup, timeseries rows, summary). ``stop`` set (by
    :func:`stop_on_signals`) ends the run after the current SUMO step with
    :class:`~sumo_bridge.sim.loop.RunInterrupted`; ``trace``: a list that receives the control-rate trace
    of the scenario's trace window (:data:`sumo_bridge.sim.loop.TRACE_COLUMNS`). ``backend`` ``auto``:
    offline without traffic (:func:`backend_for`). ``bound``: a cost bound that may stop the run
    (:class:`sumo_bridge.sim.bounds.CostBound`). ``out``: the run's folder, where SUMO writes the
    outputs the user's configuration names and ``sumo.log`` (None: a temporary folder, removed after the
    run); ``note(line)`` receives each note (an overridden option) at start; ``record_neighbours_m``:
    record the vehicles within this radius of the ego into ``out/neighbours.csv``."""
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

    be = run_backend(backend if setup.net_file else "none", setup, out, gui=gui, note=note,
                     record_neighbours_m=record_neighbours_m)
    attach_warmup(getattr(be, "inner", be), stop, warmup_line if progress else None)
    try:
        rows, summary = run_episode(setup, be, progress=cb, should_stop=stop.is_set if stop is not None else None,
                                    trace=trace, bound=bound)
    except RunInterrupted as exc:  # the same header on the partial summary, then on up
        exc.summary = finish_summary(sc, setup, exc.summary, be)
        exc.setup = setup
        raise
    finally:
        if bar is not None:
            bar.close()
    return setup, rows, finish_summary(sc, setup, summary, be)


def run_backend(name: str, setup: RunSetup, out: Path | None = None, gui=False, note=None,
                record_neighbours_m: float | None = None) -> TrafficBackend:
    """:func:`make_backend` for one run, with its folder ``out`` (None: a temporary one) for what SUMO
    writes: the outputs of the user's configuration, moved there (``sumo_bridge.sumo.outputs``), and
    ``sumo.log``; with ``record_neighbours_m``, the traffic around the ego in ``neighbours.csv``."""
    be = make_backend(name, gui)
    if name == "none" or not hasattr(be, "outputs"):
        return be
    import tempfile

    from .sumo.outputs import plan_outputs

    folder = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix="lateral-study-sumo-"))
    be.outputs = plan_outputs(setup.road.sumo_config, folder.resolve())
    be.run_folder, be.temp_folder, be.note = folder, out is None, note
    if record_neighbours_m:
        from .sumo.neighbours import NEIGHBOURS_FILE, NeighbourRecorder

        be = NeighbourRecorder(be, record_neighbours_m, folder / NEIGHBOURS_FILE)
    return be


def finish_summary(sc: Scenario, setup: RunSetup, summary: RunSummary, be, controller: str | None = None) -> dict:
    """A run's summary record (:func:`summary_record`) with what SUMO said: ``sumo_warnings`` (the
    warnings in ``sumo.log``), ``sumo_notes`` (the options of the user's configuration the run overrode),
    ``sumo_outputs`` (the files SUMO wrote into the run's folder, relative to it); the ego's end in SUMO's
    tripinfo output. A temporary run folder is removed."""
    summary = summary_record(sc, setup, summary)
    if controller is not None:
        summary["controller"] = controller
    plan = getattr(be, "outputs", None)
    if plan is None:
        return summary
    from .sumo.outputs import annotate_ego_tripinfo, count_warnings

    summary["sumo_warnings"] = count_warnings(plan.log)
    summary["sumo_notes"] = list(getattr(be, "notes", ()))
    if not getattr(be, "temp_folder", False):  # the outputs of the user's configuration, in the run's folder
        root = plan.log.parent
        summary["sumo_outputs"] = [str(f.relative_to(root)) for _n, f in plan.files if f.is_file()]
    if plan.tripinfo is not None:
        t_abs = getattr(be, "t0", math.nan) + summary.get("t_end_s", math.nan)
        annotate_ego_tripinfo(plan.tripinfo, "ego", f"the ego's run ended at t = {summary.get('t_end_s', math.nan):.2f} s "
                              f"(SUMO time {t_abs:.2f} s): {summary.get('end_reason')}"
                              + (f" ({summary['failure_reason']})" if summary.get("failure_reason") else "")
                              + "; removed through TraCI then, so SUMO writes vaporized=\"traci\"")
    if getattr(be, "temp_folder", False):
        import shutil

        shutil.rmtree(be.run_folder, ignore_errors=True)
    return summary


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
        "plant_step_s": sc.resolved_dt_control_s / sc.resolved_plant_substeps,
        "plant_integrator": sc.resolved_plant_integrator,
        "route_length_m": setup.path.length_m,
        "path_smoothing_max_dev_m": setup.path.info.get("smoothing_max_dev_m", math.nan),
        "network_file": str(setup.net_file) if setup.net_file else "",
        "route_edges": list(setup.route_edges),
    }


def summary_record(sc: Scenario, setup: RunSetup, summary: RunSummary) -> dict:
    """The summary record of a run, as ``summary.json`` holds it: :func:`summary_header`, then the metrics
    of :class:`~sumo_bridge.sim.results.RunSummary` in :data:`~sumo_bridge.sim.results.SUMMARY_METRICS`
    order."""
    return {**summary_header(sc, setup), **summary.as_dict()}


def run_to_dir(sc: Scenario, out: Path, backend: str = "libsumo", gui: bool = False, progress: bool = False,
               plot: bool = True, check_integration: bool = False, note=None,
               record_neighbours_m: float | None = None) -> dict:
    """Run a scenario into the folder ``out``; returns the summary.

    Ctrl-C or SIGTERM during the run writes the time series so far and a summary with ``completed =
    false, end_reason = "interrupted"`` (no figure), then re-raises :class:`~sumo_bridge.sim.loop.RunInterrupted`.
    """
    return run_into_dir(sc, out, backend, gui, progress, plot, check_integration, note, record_neighbours_m)[2]


def run_into_dir(sc: Scenario, out: Path, backend: str = "libsumo", gui: bool = False, progress: bool = False,
                 plot: bool = True, check_integration: bool = False, note=None,
                 record_neighbours_m: float | None = None):
    """:func:`run_to_dir` returning (setup, timeseries rows, summary); ``check_integration``: add
    :func:`integration_check`'s estimate to the summary (a second run with the plant step halved)."""
    out = Path(out)
    trace: list = []
    try:
        with stop_on_signals() as stop:
            setup, rows, summary = run_scenario(sc, backend, gui, progress, stop=stop, trace=trace, out=out,
                                                note=note, record_neighbours_m=record_neighbours_m)
            if check_integration:
                summary = {**summary, **integration_check(sc, rows, backend, stop=stop)}
    except RunInterrupted as exc:
        with _deferred_sigint():
            write_run_files(out, sc, exc.setup, exc.rows, exc.summary, trace)
        raise
    write_run_files(out, sc, setup, rows, summary, trace)
    if plot:
        from .sim.plots import plot_run

        plot_run(out)
    return setup, rows, summary


INTEGRATION_TOLERANCE_M = 1e-6
"""The stated accuracy of the plant step: its error in e_y over a run, against a much finer step
(docs/model.md, plant step)."""


def integration_check(sc: Scenario, rows, backend: str = "libsumo", stop: threading.Event | None = None) -> dict:
    """The step-doubling estimate of the plant step's error over a run: the same scenario again with the
    plant step halved (``plant_substeps`` doubled; the same backend), and

        integration_error_m = 4/3 max_t |e_y(h) - e_y(h/2)|

    over the SUMO steps both runs reach: the error of the run's step h for any method of order 2 or more
    (the factor is 2^p / (2^p - 1) <= 4/3; 16/15 for RK4 where the right-hand side is smooth). Returns the
    summary keys ``integration_error_m``, ``integration_tolerance_m`` (:data:`INTEGRATION_TOLERANCE_M`),
    ``integration_ok`` and ``integration_plant_step_s`` (the run's step)."""
    from .sim.results import Col

    finer = dataclasses.replace(sc, plant_substeps=2 * sc.resolved_plant_substeps)
    _setup, rows2, _s = run_scenario(finer, backend, stop=stop)
    m = min(len(rows), len(rows2))
    d = np.abs(np.asarray(rows)[:m, Col.E_Y_M] - rows2[:m, Col.E_Y_M])
    est = 4.0 / 3.0 * float(np.nanmax(d)) if m and np.isfinite(d).any() else math.nan
    return {"integration_error_m": est, "integration_tolerance_m": INTEGRATION_TOLERANCE_M,
            "integration_ok": bool(est <= INTEGRATION_TOLERANCE_M),
            "integration_plant_step_s": sc.resolved_dt_control_s / sc.resolved_plant_substeps}


RUN_FILES = ("timeseries.csv", "scenario.json", "summary.json", "lateral_error.png", "trace.csv", "sumo.log",
             "neighbours.csv")
"""The files of a run folder."""


def write_run_files(out: Path, sc: Scenario, setup: RunSetup, rows, summary: dict, trace=None) -> None:
    """``timeseries.csv``, ``scenario.json``, ``summary.json`` and, with a trace window, ``trace.csv`` of a
    run (each written atomically)."""
    write_timeseries(out / "timeseries.csv", rows)
    if sc.trace_duration_s > 0:
        from .sim.loop import TRACE_COLUMNS
        from .sim.results import atomic_write_text, csv_text

        atomic_write_text(out / "trace.csv", csv_text(TRACE_COLUMNS, trace or []))
    write_json(out / "scenario.json", scenario_record(sc, setup, summary))
    write_json(out / "summary.json", summary)


def scenario_record(sc: Scenario, setup: RunSetup, summary: dict) -> dict:
    """``scenario.json``: the scenario's fields, the resolved gains, and what it resolved to: the network
    (for a ``.sumocfg`` run its net-file, which the configuration names), its file and the route's edges."""
    rec = {**sc.asdict(), "gains_resolved": setup.gains_dict()}
    if sc.sumocfg and setup.net_file:
        rec["network"] = str(setup.net_file)
    if summary.get("controller", sc.controller) != sc.controller:  # a Python controller (the step API)
        rec["controller"], rec["gains_resolved"] = summary["controller"], {}
    rec["network_file"] = str(setup.net_file) if setup.net_file else ""
    rec["route_edges"] = list(setup.route_edges)
    return rec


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
    ``cost_bound``: a picklable :class:`sumo_bridge.sim.bounds.CostBound` the run is checked against (the
    tuner's early stopping, ``sumo_bridge.studies.early_stop``), or None.
    ``out_dir``: the run's own folder for what SUMO writes (the outputs of the user's configuration,
    ``sumo.log``, kept only if it has something in it); ``files``: write them into a temporary folder and
    return them in the result instead (a remote worker: the client writes them).
    """

    run_id: str
    scenario: Scenario
    attempt: int = 1
    sumo: str = "libsumo"
    ts_path: str | None = None
    rows: bool = True
    network_path: str | None = None
    cost_bound: object | None = None
    out_dir: str | None = None
    files: bool = False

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
    time (None when unknown); ``worker``: ``host:pid`` of the process that ran it; ``task_s`` [s] the
    worker's whole time on the task (set-up, run, results) and ``task_cpu_s`` its CPU time.
    """

    run_id: str
    status: str
    wall_s: float | None = None
    worker: str = ""
    summary: dict | None = None
    n_rows: int | None = None
    rows: np.ndarray | None = None
    error: str = ""
    task_s: float | None = None
    task_cpu_s: float | None = None
    files: dict[str, bytes] | None = None  # {path in the run's folder: content}, for RunTask.files


def execute_task(task: RunTask) -> TaskResult:
    """Run one scenario in *this* process (libsumo: one simulation per process at a time). Never raises:
    an exception is a result of status ``error`` (the caller retries once, then records it)."""
    import shutil
    import tempfile

    t0, c0 = time.perf_counter(), time.process_time()
    folder = Path(task.out_dir) if task.out_dir else None
    if task.files:
        folder = Path(tempfile.mkdtemp(prefix="lateral-study-run-"))
    try:
        sc = task.scenario
        _setup, rows, summary = run_scenario(sc, backend=backend_for(sc, task.sumo), out=folder,
                                             bound=task.cost_bound)
    except Exception as exc:  # the parent retries once, then records status = error
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        return TaskResult(task.run_id, "error", time.perf_counter() - t0, worker_name(),
                          error=f"{type(exc).__name__}: {msg}")
    finally:
        if folder is not None:
            _drop_empty(folder)
    res = TaskResult(task.run_id, "ok", summary.get("wall_s", time.perf_counter() - t0), worker_name(),
                     summary=summary, n_rows=int(len(rows)))
    if task.files and folder is not None:
        res.files = {str(f.relative_to(folder)): f.read_bytes() for f in sorted(folder.rglob("*")) if f.is_file()}
        shutil.rmtree(folder, ignore_errors=True)
    if task.ts_path:
        write_timeseries(Path(task.ts_path), rows)
    elif task.rows:
        res.rows = rows
    res.task_s, res.task_cpu_s = time.perf_counter() - t0, time.process_time() - c0
    return res


def _drop_empty(folder: Path) -> None:
    """A batch run's folder keeps only what has something in it: an empty ``sumo.log`` (no warnings) goes,
    and the folder too when nothing is left."""
    log = folder / "sumo.log"
    if log.is_file() and log.stat().st_size == 0:
        log.unlink()
    if folder.is_dir() and not any(folder.iterdir()):
        folder.rmdir()


def backend_for(sc: Scenario, sumo: str = "libsumo") -> str:
    """The backend a run uses: ``sumo`` as given, except ``auto``, which runs a scenario without traffic
    offline (``none``: the kernel alone; SUMO would only add the traffic, so the lateral errors are the
    same) and one with traffic through libsumo."""
    if sumo == "auto":  # the user's own demand is traffic too
        return "none" if sc.traffic == 0 and not (sc.sumocfg or sc.routes or sc.additional) else "libsumo"
    return sumo


def sumo_notes(sc: Scenario, out: Path, label: str | None = None) -> list[str]:
    """The notes of a run into the folder ``out`` before it starts: each option of the user's SUMO
    configuration the run overrides, each of its outputs moved into ``out`` (named ``label`` in the lines:
    a batch says ``DIR/runs/<run_id>``), each output its additional files write
    (``sumo_bridge.sumo.outputs.scenario_notes``)."""
    if not (sc.sumocfg or sc.additional):
        return []
    from .sumo.outputs import scenario_notes

    return scenario_notes(sc, Path(out).resolve(), label)


def run_network_file(run_dir: Path) -> Path | None:
    """The network file a run folder drove on: ``scenario.json``'s ``network_file``, else (a folder of an
    older version) its network resolved again; None for an offline run."""
    import json

    p = Path(run_dir) / "scenario.json"
    rec = json.loads(p.read_text()) if p.is_file() else {}
    if rec.get("network_file"):
        return Path(rec["network_file"])
    if "network_file" in rec:  # "": offline
        return None
    from .sumo.network import resolve_network

    try:
        return resolve_network(rec.get("network") or Scenario().network).net_file
    except Exception:
        return None


def road_polygons(net_file: Path | None) -> list:
    """The outline polygons (lanes and junctions) of a network file, for map views and animations (none
    for None)."""
    if net_file is None:
        return []
    from .errors import UserError
    from .sumo.netshapes import net_shapes

    if not Path(net_file).is_file():
        raise UserError(f"the run's network {net_file} does not exist any more: the map needs it")
    s = net_shapes(net_file)
    return s.outlines() + list(s.junctions)
