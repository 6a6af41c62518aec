"""Batch runs of a study: one SUMO per worker process, only the parent writes the tables.

Layout of a batch folder ``DIR``::

    DIR/runs/<run_id>.csv    time series of one run (results.write_timeseries)
    DIR/runs/<run_id>.json   that run's record: spec parameters, resolved scenario, summary, status
    DIR/runs.csv             one row per run: run_id, status, spec parameters, scenario, metrics
    DIR/timing.csv           attempts, wall time and worker of each run (not deterministic)
    DIR/manifest.json        the spec, versions (Python, SUMO, packages), git revision, sessions

Every file is written atomically (temporary file + rename), so a crash or a SIGKILL never leaves a
half-written one. The parent rewrites ``runs.csv`` after every finished run, so it always holds exactly the
runs finished so far, in the spec's order; its content depends only on the results, so two batches of the
same spec (any worker count, either backend, resumed or not) give byte-identical tables.

Faults. A run that diverges is a result (``completed = false``). A worker that dies (SIGKILL, OOM killer,
segfault in SUMO) loses only the run it was executing: the parent sees the process sentinel, starts a
replacement worker and queues the run again; a second death records it with ``status = crashed``. A
Python exception inside a run is also retried once (it is usually deterministic, but numba's cache can
fail transiently while code is being recompiled), then recorded with ``status = error``. Ctrl-C (or
SIGTERM to the parent, e.g. SLURM's scancel): the workers ignore SIGINT, the parent stops them (SIGTERM)
and keeps every finished run; ``--resume``
then skips each run whose record and time series are present and consistent (same resolved scenario,
``status = ok``, the CSV header and row count match), and reruns the rest.
"""

from __future__ import annotations

import json
import os
import platform
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

from .errors import UserError
from .results import (
    RUNS_CONTEXT_COLUMNS, RUNS_ID_COLUMNS, RUNS_METRICS, TIMESERIES_COLUMNS, TIMING_COLUMNS, _jsonable,
    atomic_write_text, csv_text, write_json, write_timeseries,
)
from .study import Run, Study, param_value

MAX_ATTEMPTS = 2  # a run whose worker dies is tried once more, then recorded as crashed
PACKAGES = ("lateral-study", "eclipse-sumo", "libsumo", "sumolib", "traci", "numpy", "scipy", "pandas",
            "numba", "matplotlib", "tqdm", "dask", "distributed")


# --------------------------------------------------------------------------------------------- worker side
def execute_task(task: dict) -> dict:
    """Run one scenario in *this* process (libsumo: one simulation per process at a time).

    ``task``: ``run_id``, ``scenario`` (a Scenario), ``attempt``, ``ts_path`` (write the time series
    there) or None (return the rows in the result instead, for remote workers).
    """
    from .runner import run_scenario

    t0 = time.perf_counter()
    try:
        _setup, rows, summary = run_scenario(task["scenario"], backend="libsumo")
    except Exception as exc:  # the parent retries once, then records status = error
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        return {"run_id": task["run_id"], "status": "error", "error": f"{type(exc).__name__}: {msg}",
                "wall_s": time.perf_counter() - t0, "worker": _worker_name()}
    res = {"run_id": task["run_id"], "status": "ok", "summary": summary, "n_rows": int(len(rows)),
           "wall_s": summary.get("wall_s", time.perf_counter() - t0), "worker": _worker_name(), "rows": None}
    if task.get("ts_path"):
        write_timeseries(Path(task["ts_path"]), rows)
    else:
        res["rows"] = rows
    return res


def _worker_name() -> str:
    return f"{platform.node()}:{os.getpid()}"


def _on_sigterm(signum, frame):  # pragma: no cover - runs in the worker
    raise SystemExit(128 + signum)


def _worker_main(conn, kill_on: dict | None = None) -> None:  # pragma: no cover - runs in the worker
    """Loop of a spawned worker: receive a task, run it, send the result; ``None`` or EOF ends it.

    ``kill_on`` (fault injection for tests): ``{run_id: n}`` makes the worker SIGKILL itself when it
    starts attempts 1..n of that run, as the OOM killer would.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    signal.signal(signal.SIGTERM, _on_sigterm)
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            break
        if task is None:
            break
        if kill_on and task["attempt"] <= kill_on.get(task["run_id"], 0):
            os.kill(os.getpid(), signal.SIGKILL)
        conn.send(execute_task(task))


# --------------------------------------------------------------------------------------------- parent side
@dataclass
class _Slot:
    proc: object
    conn: object
    task: dict | None = None


def run_process_pool(tasks: list[dict], workers: int, on_result, on_crash, kill_on: dict | None = None) -> None:
    """Execute ``tasks`` on ``workers`` spawned processes, one SUMO each.

    ``on_result(task, result)`` is called in this process for every finished task and ``on_crash(task,
    reason)`` when a worker died during it; either returns True to queue the task again (``attempt + 1``).
    """
    import multiprocessing as mp
    from multiprocessing.connection import wait

    ctx = mp.get_context("spawn")  # never fork: libsumo and numba hold process-global state
    pending = deque(tasks)
    slots: list[_Slot] = []

    def start() -> _Slot:
        parent_conn, child_conn = ctx.Pipe(duplex=True)
        p = ctx.Process(target=_worker_main, args=(child_conn, kill_on), daemon=True,
                        name="lateral-study-worker")
        p.start()
        child_conn.close()
        return _Slot(p, parent_conn)

    def assign(s: _Slot) -> None:
        s.task = None
        if not pending:
            return
        t = pending.popleft()
        try:
            s.conn.send(t)
        except (OSError, BrokenPipeError):  # the worker died while idle: replace it, nothing is lost
            s.proc.join(1.0)
            s.conn.close()
            fresh = start()
            s.proc, s.conn = fresh.proc, fresh.conn
            s.conn.send(t)
        s.task = t

    clean = False
    try:
        for _ in range(min(workers, len(pending))):
            slots.append(start())
        for s in slots:
            assign(s)
        while pending or any(s.task is not None for s in slots):
            busy = [s for s in slots if s.task is not None]
            if not busy:  # every worker died while idle: start fresh ones
                slots = [start() for _ in range(min(workers, len(pending)))]
                for s in slots:
                    assign(s)
                continue
            ready = set(wait([s.conn for s in busy] + [s.proc.sentinel for s in busy]))
            for s in busy:
                res = None
                if s.conn in ready or s.proc.sentinel in ready:
                    try:
                        if s.conn.poll():
                            res = s.conn.recv()
                    except (EOFError, OSError):
                        res = None
                if res is not None:
                    t = s.task
                    if on_result(t, res):
                        pending.appendleft({**t, "attempt": t["attempt"] + 1})
                    assign(s)
                elif s.proc.sentinel in ready or not s.proc.is_alive():
                    t = s.task
                    s.proc.join(1.0)
                    code = s.proc.exitcode
                    s.conn.close()
                    why = (f"killed by {signal.Signals(-code).name}" if code is not None and code < 0
                           else f"exit code {code}")
                    if on_crash(t, f"worker process died ({why})"):
                        pending.appendleft({**t, "attempt": t["attempt"] + 1})
                    slots.remove(s)
                    if pending:
                        n = start()
                        slots.append(n)
                        assign(n)
        clean = True
    finally:
        for s in slots:
            if clean:
                try:
                    s.conn.send(None)
                except (OSError, BrokenPipeError):
                    pass
            else:
                s.proc.terminate()
        for s in slots:
            s.proc.join(5.0)
            if s.proc.is_alive():
                s.proc.kill()
                s.proc.join(1.0)
            s.conn.close()


# --------------------------------------------------------------------------------------------- records
def _json_roundtrip(obj):
    return json.loads(json.dumps(_jsonable(obj)))


def _scenario_record(run: Run) -> dict:
    return _json_roundtrip(run.scenario.asdict())


def _same_scenario(stored, run: Run) -> bool:
    """The stored resolved scenario equals the run's; a field the record lacks (added to Scenario after
    the run) counts as its default."""
    if not isinstance(stored, dict):
        return False
    from .study import scenario_defaults

    cur = _scenario_record(run)
    defaults = _json_roundtrip(scenario_defaults())
    if any(k not in cur for k in stored):  # a field that no longer exists
        return False
    return all(stored.get(k, defaults.get(k)) == v for k, v in cur.items())


def make_record(run: Run, result: dict, attempts: int) -> dict:
    """A run's record as it is stored in ``runs/<run_id>.json`` (and read back on --resume)."""
    rec = {
        "run_id": run.run_id, "index": run.index, "status": result["status"], "attempts": attempts,
        "error": result.get("error", ""), "params": {k: param_value(run, k) for k in run.params},
        "scenario": run.scenario.asdict(), "summary": result.get("summary"),
        "n_rows": result.get("n_rows"), "wall_s": result.get("wall_s"), "worker": result.get("worker", ""),
    }
    return _json_roundtrip(rec)


def load_valid_record(out: Path, run: Run) -> dict | None:
    """The stored record of ``run`` if it and its time series are complete and consistent, else None."""
    jp, cp = out / "runs" / f"{run.run_id}.json", out / "runs" / f"{run.run_id}.csv"
    try:
        rec = json.loads(jp.read_text())
        if rec.get("run_id") != run.run_id or rec.get("status") != "ok" or not rec.get("summary"):
            return None
        if not _same_scenario(rec.get("scenario"), run):
            return None
        if any(m not in rec["summary"] for m in RUNS_METRICS):
            return None
        data = cp.read_bytes()
    except (OSError, ValueError, AttributeError):
        return None
    header = (",".join(TIMESERIES_COLUMNS) + "\n").encode()
    if not data.startswith(header) or not data.endswith(b"\n"):
        return None
    if data.count(b"\n") != int(rec.get("n_rows") or -1) + 1:
        return None
    return rec


def runs_columns(study: Study) -> tuple[str, ...]:
    params = [k for k in study.param_keys if k not in RUNS_ID_COLUMNS and k not in RUNS_METRICS]
    ctx = [c for c in RUNS_CONTEXT_COLUMNS if c not in params]
    return (*RUNS_ID_COLUMNS, *params, *ctx, *RUNS_METRICS)


def _context(run: Run, rec: dict) -> dict:
    sc = run.scenario
    summ = rec.get("summary") or {}
    return {
        "network": sc.network, "route": sc.route or "default", "controller": sc.controller,
        "config": sc.config, "duration_s": sc.duration_s, "traffic": sc.traffic, "seed": sc.seed, "mu": sc.mu,
        "uncertainty": sc.uncertainty, "tyre": sc.resolved_tyre, "disturbance": sc.disturbance,
        "speed_profile": sc.speed_profile, "dt_control_s": sc.resolved_dt_control_s,
        "sumo_step_s": sc.sumo_step_s, "route_length_m": summ.get("route_length_m", float("nan")),
        "path_smoothing_max_dev_m": summ.get("path_smoothing_max_dev_m", float("nan")),
    }


def runs_row(study: Study, run: Run, rec: dict) -> list:
    cols = runs_columns(study)
    summ = rec.get("summary") or {}
    vals = {"run_id": run.run_id, "status": rec["status"], **_context(run, rec),
            **{k: param_value(run, k) for k in study.param_keys}}
    for m in RUNS_METRICS:
        vals[m] = summ.get(m, float("nan"))
    if rec["status"] != "ok":
        vals["completed"] = False
        vals["failure_reason"] = rec.get("error") or "not run"
    return [float("nan") if vals.get(c) is None and c in RUNS_METRICS else vals.get(c) for c in cols]


def runs_csv_text(study: Study, records: dict) -> str:
    rows = [runs_row(study, r, records[r.run_id]) for r in study.runs if r.run_id in records]
    return csv_text(runs_columns(study), rows)


def timing_csv_text(study: Study, records: dict) -> str:
    rows = []
    for r in study.runs:
        rec = records.get(r.run_id)
        if rec is not None:
            rows.append([r.run_id, rec["status"], rec.get("attempts", 1), rec.get("wall_s"), rec.get("worker", "")])
    return csv_text(TIMING_COLUMNS, rows)


# --------------------------------------------------------------------------------------------- manifest
def versions() -> dict:
    from importlib import metadata

    out = {"python": platform.python_version(), "python_implementation": platform.python_implementation(),
           "platform": platform.platform()}
    try:
        import sumolib.version

        out["sumo"] = sumolib.version.gitDescribe()
    except Exception:  # pragma: no cover
        out["sumo"] = "unknown"
    pk = {}
    for name in PACKAGES:
        try:
            pk[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pk[name] = None
    out["packages"] = pk
    return out


def git_revision() -> dict:
    repo = Path(__file__).resolve().parent.parent
    try:
        rev = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=10)
        if rev.returncode != 0:
            return {"revision": None}
        st = subprocess.run(["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
                            capture_output=True, text=True, timeout=10)
        return {"revision": rev.stdout.strip(), "dirty": bool(st.stdout.strip())}
    except (OSError, subprocess.SubprocessError):
        return {"revision": None}


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


# --------------------------------------------------------------------------------------------- the batch
@dataclass
class BatchOutcome:
    n_runs: int
    n_skipped: int  # already complete (--resume)
    n_ran: int  # finished in this session
    n_failed: int  # completed = false or status != ok, over all recorded runs
    n_missing: int  # not recorded (interrupted)
    interrupted: bool
    ran_ids: tuple[str, ...]


def existing_batch(out: Path) -> bool:
    return (out / "runs.csv").exists() or any((out / "runs").glob("*.json"))


def run_batch(study: Study, out: Path, workers: int | None = None, backend: str = "process",
              scheduler=None, resume: bool = False, progress: bool = True, argv=None,
              _kill_on: dict | None = None) -> BatchOutcome:
    """Run every run of ``study`` into ``out`` (see the module docstring); returns the counts.

    ``backend``: ``process`` (``workers`` spawned processes on this machine) or ``dask`` (the Dask
    scheduler at ``scheduler``, an address or ``"local"``). ``_kill_on`` is the tests' fault injection
    (see :func:`_worker_main`; process backend only).
    """
    out = Path(out)
    workers = max(1, int(workers or os.cpu_count() or 1))
    if backend not in ("process", "dask"):
        raise UserError(f"unknown batch backend {backend!r}; expected 'process' or 'dask'")
    if backend == "dask" and not scheduler:
        raise UserError("--backend dask needs --scheduler ADDRESS (e.g. tcp://host:8786, or 'local')")
    if existing_batch(out) and not resume:
        raise UserError(f"{out} already holds a batch (runs.csv or runs/*.json); pass --resume to continue "
                        "it, or choose another --out")
    (out / "runs").mkdir(parents=True, exist_ok=True)

    records: dict[str, dict] = {}
    if resume:
        for r in study.runs:
            rec = load_valid_record(out, r)
            if rec is not None:
                records[r.run_id] = rec
    n_skipped = len(records)
    todo = [r for r in study.runs if r.run_id not in records]
    by_id = {r.run_id: r for r in study.runs}

    manifest_path = out / "manifest.json"
    sessions = []
    if resume and manifest_path.exists():
        try:
            sessions = list(json.loads(manifest_path.read_text()).get("sessions", []))
        except (OSError, ValueError):
            sessions = []
    session = {"started_utc": _now(), "argv": list(argv) if argv else None, "backend": backend,
               "workers": workers, "scheduler": str(scheduler) if scheduler else None,
               "resumed": bool(resume), "skipped": n_skipped, "to_run": len(todo)}
    sessions.append(session)

    def write_manifest() -> None:
        write_json(manifest_path, {
            "study": study.name, "description": study.description, "spec_path": str(study.path),
            "spec_sha256": study.text_sha256, "spec": json.loads(json.dumps(study.doc, default=str)), "n_runs": study.n_runs,
            "runs": [{"run_id": r.run_id, **{k: param_value(r, k) for k in r.params}} for r in study.runs],
            "versions": versions(), "git": git_revision(), "sessions": sessions,
        })

    def write_tables() -> None:
        atomic_write_text(out / "runs.csv", runs_csv_text(study, records))
        atomic_write_text(out / "timing.csv", timing_csv_text(study, records))

    write_manifest()
    write_tables()

    ran: list[str] = []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=study.n_runs, initial=n_skipped, unit="run", desc=study.name, file=sys.stderr,
                   dynamic_ncols=True, mininterval=0.5, smoothing=0.1)

    def n_failed() -> int:
        return sum(1 for rec in records.values()
                   if rec["status"] != "ok" or not (rec.get("summary") or {}).get("completed"))

    def record(task: dict, result: dict, attempts: int) -> None:
        run = by_id[task["run_id"]]
        if result.get("rows") is not None:  # remote worker: the parent writes the time series
            write_timeseries(out / "runs" / f"{run.run_id}.csv", result["rows"])
        rec = make_record(run, result, attempts)
        write_json(out / "runs" / f"{run.run_id}.json", rec)
        records[run.run_id] = rec
        ran.append(run.run_id)
        write_tables()
        if bar is not None:
            bar.update(1)
            bar.set_postfix(failed=n_failed(), refresh=False)

    def on_result(task: dict, result: dict) -> bool:
        if result["status"] == "error" and task["attempt"] < MAX_ATTEMPTS:
            # usually deterministic, but not always (e.g. numba failing to write its cache while
            # another process recompiles): one more try, in whichever worker is free
            _note(bar, f"run {task['run_id']}: {result.get('error')} (attempt {task['attempt']} of "
                       f"{MAX_ATTEMPTS}); retrying")
            return True
        record(task, result, task["attempt"])
        return False

    def on_crash(task: dict, reason: str) -> bool:
        msg = f"run {task['run_id']}: {reason} (attempt {task['attempt']} of {MAX_ATTEMPTS})"
        if task["attempt"] < MAX_ATTEMPTS:
            _note(bar, msg + "; retrying")
            return True
        _note(bar, msg + "; recorded as crashed")
        record(task, {"run_id": task["run_id"], "status": "crashed",
                      "error": f"{reason} on {MAX_ATTEMPTS} attempts", "wall_s": None, "worker": ""},
               task["attempt"])
        return False

    tasks = [{"run_id": r.run_id, "scenario": r.scenario, "attempt": 1,
              "ts_path": str(out / "runs" / f"{r.run_id}.csv") if backend == "process" else None}
             for r in todo]
    interrupted = False
    old_term = None
    if threading.current_thread() is threading.main_thread():  # SIGTERM (kill, SLURM scancel) = Ctrl-C
        old_term = signal.signal(signal.SIGTERM, _term_to_interrupt)
    try:
        if tasks:
            if backend == "process":
                run_process_pool(tasks, workers, on_result, on_crash, kill_on=_kill_on)
            else:
                from .dask_backend import run_dask

                run_dask(tasks, scheduler, on_result, on_crash, workers=workers)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)
        if bar is not None:
            bar.close()
        write_tables()
        session["finished_utc"] = _now()
        session["ran"] = len(ran)
        session["interrupted"] = interrupted
        write_manifest()
    return BatchOutcome(n_runs=study.n_runs, n_skipped=n_skipped, n_ran=len(ran), n_failed=n_failed(),
                        n_missing=study.n_runs - len(records), interrupted=interrupted, ran_ids=tuple(ran))


def _term_to_interrupt(signum, frame):
    raise KeyboardInterrupt


def _note(bar, msg: str) -> None:
    if bar is not None:
        bar.write(msg, file=sys.stderr)
    else:
        print(msg, file=sys.stderr)
