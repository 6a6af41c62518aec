"""Batch runs of a study: one SUMO per worker process, only the parent writes the tables.

Layout of a batch folder ``DIR``::

    DIR/runs/<run_id>.csv    time series of one run (results.write_timeseries)
    DIR/runs/<run_id>.json   that run's record: spec parameters, resolved scenario, summary, status
    DIR/runs.csv             one row per run: run_id, name, status, spec parameters, every resolved
                             scenario field (flat names: vehicle.mass_kg, gains.c_1ps), metrics
    DIR/timing.csv           attempts, wall time and worker of each run (not deterministic)
    DIR/manifest.json        the spec and its hash, versions (Python, SUMO, packages), git revision, sessions

``name`` is the run's readable name (controller, the other spec parameters, seed:
``st-smc_traffic=15_seed=0``): ``lateral-study compare DIR/runs/<name>`` finds a run by it or by its id.

Every file is written atomically (temporary file + rename), so a crash or a SIGKILL never leaves a
half-written one. The parent rewrites ``runs.csv`` as runs finish, so it holds the runs finished so far in
the spec's order: after each run while a rewrite is cheap, and at most every 20 times the last rewrite's
duration once it is not (a table of thousands of runs takes seconds to format; rewriting it after every
run would cost the batch time quadratic in its size), and always at the end. The records
(``runs/<run_id>.json``) are what ``--resume`` reads, written as each run finishes. The table's content
depends only on the results, so two batches of the same spec (any worker count, either backend, resumed or
not) give byte-identical tables.

Faults. A run that diverges is a result (``completed = false``). A worker that dies (SIGKILL, OOM killer,
segfault in SUMO) loses only the run it was executing: the parent sees the process sentinel, starts a
replacement worker and queues the run again; a second death records it with ``status = crashed``. A
Python exception inside a run is also retried once (it is usually deterministic, but numba's cache can
fail transiently while code is being recompiled), then recorded with ``status = error``. Ctrl-C (or
SIGTERM to the parent, e.g. SLURM's scancel): the workers ignore SIGINT, the parent stops them (SIGTERM)
and keeps every finished run; ``--resume``
then skips each run whose record and time series are present and consistent (same resolved scenario,
``status = ok``, the CSV header and row count match), and reruns the rest. ``--resume`` into a folder
made by another spec (``spec_hash`` in the manifest) is refused before anything is written.
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import signal
import subprocess
import sys
import threading
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

from ..errors import UserError
from ..package_data import checkout_root
from ..sim.flat import flat_scenario
from ..sim.results import (
    RUNS_CONTEXT_COLUMNS, RUNS_ID_COLUMNS, RUNS_METRICS, TIMESERIES_COLUMNS, TIMING_COLUMNS, _jsonable,
    atomic_write_bytes, atomic_write_text, csv_text, write_json, write_timeseries,
)
from ..runner import RunTask, TaskResult, sumo_version
from .dask_backend import run_dask
from .pool import run_process_pool
from .spec import Run, Study, format_identical, name_of, param_value, scenario_defaults, spec_hash

MAX_ATTEMPTS = 2  # a run whose worker dies is tried once more, then recorded as crashed
TABLE_REWRITE_FACTOR = 20.0  # runs.csv is rewritten again no sooner than 20 x its last rewrite's duration
PACKAGES = ("lateral-study", "eclipse-sumo", "libsumo", "sumolib", "traci", "numpy", "scipy", "pandas",
            "numba", "matplotlib", "tqdm", "dask", "distributed")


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
    cur = _scenario_record(run)
    defaults = _json_roundtrip(scenario_defaults())
    if any(k not in cur for k in stored):  # a field that no longer exists
        return False
    return all(stored.get(k, defaults.get(k)) == v for k, v in cur.items())


def make_record(run: Run, result: TaskResult, attempts: int) -> dict:
    """A run's record as it is stored in ``runs/<run_id>.json`` (and read back on --resume)."""
    rec = {
        "run_id": run.run_id, "name": name_of(run), "index": run.index, "status": result.status,
        "attempts": attempts,
        "error": result.error, "params": {k: param_value(run, k) for k in run.params},
        "scenario": run.scenario.asdict(), "summary": result.summary,
        "n_rows": result.n_rows, "wall_s": result.wall_s, "worker": result.worker,
    }
    return _json_roundtrip(rec)


def load_valid_record(out: Path, run: Run, timeseries: bool = True) -> dict | None:
    """The stored record of ``run`` if it and (``timeseries``) its time series are complete and
    consistent, else None."""
    jp, cp = out / "runs" / f"{run.run_id}.json", out / "runs" / f"{run.run_id}.csv"
    try:
        rec = json.loads(jp.read_text())
        if rec.get("run_id") != run.run_id or rec.get("status") != "ok" or not rec.get("summary"):
            return None
        if not _same_scenario(rec.get("scenario"), run):
            return None
        if any(m not in rec["summary"] for m in RUNS_METRICS):
            return None
        if not timeseries:
            return rec
        data = cp.read_bytes()
    except (OSError, ValueError, AttributeError):
        return None
    header = (",".join(TIMESERIES_COLUMNS) + "\n").encode()
    if not data.startswith(header) or not data.endswith(b"\n"):
        return None
    if data.count(b"\n") != int(rec.get("n_rows") or -1) + 1:
        return None
    return rec


def _flat(run: Run) -> dict:
    return run.flat or flat_scenario(run.scenario)


def runs_columns(study: Study) -> tuple[str, ...]:
    """``run_id, name, status``, the spec's parameters, every other resolved scenario field (flat names;
    ``gains.*`` as the union over the study's controllers, in order of appearance), the route's length and
    smoothing deviation, the metrics."""
    params = [k for k in study.param_keys if k not in RUNS_ID_COLUMNS and k not in RUNS_METRICS]
    fields: dict[str, None] = {}
    for r in study.runs:
        fields.update(dict.fromkeys(_flat(r)))
    ctx = [c for c in (*fields, *RUNS_CONTEXT_COLUMNS) if c not in params and c not in RUNS_METRICS]
    return (*RUNS_ID_COLUMNS, *params, *dict.fromkeys(ctx), *RUNS_METRICS)


def _context(run: Run, rec: dict) -> dict:
    summ = rec.get("summary") or {}
    return {**_flat(run), "route_length_m": summ.get("route_length_m", float("nan")),
            "path_smoothing_max_dev_m": summ.get("path_smoothing_max_dev_m", float("nan"))}


def runs_row(study: Study, run: Run, rec: dict, cols: tuple[str, ...] | None = None) -> list:
    cols = cols or runs_columns(study)
    summ = rec.get("summary") or {}
    vals = {"run_id": run.run_id, "name": name_of(run), "status": rec["status"], **_context(run, rec),
            **{k: param_value(run, k) for k in study.param_keys}}
    for m in RUNS_METRICS:
        vals[m] = summ.get(m, float("nan"))
    if rec["status"] != "ok":
        vals["completed"] = False
        vals["failure_reason"] = rec.get("error") or "not run"
    return [float("nan") if vals.get(c) is None and c in RUNS_METRICS else vals.get(c) for c in cols]


def runs_csv_text(study: Study, records: dict) -> str:
    cols = runs_columns(study)
    rows = [runs_row(study, r, records[r.run_id], cols) for r in study.runs if r.run_id in records]
    return csv_text(cols, rows)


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
    out["sumo"] = sumo_version()
    pk = {}
    for name in PACKAGES:
        try:
            pk[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pk[name] = None
    out["packages"] = pk
    return out


def git_revision() -> dict:
    """The checkout's git revision and whether it has uncommitted changes; for an installed package (no
    checkout) its version instead (a folder around site-packages may be some other repository)."""
    repo = checkout_root()
    if repo is None:
        from importlib import metadata

        try:
            return {"revision": None, "installed": metadata.version("lateral-study")}
        except metadata.PackageNotFoundError:  # pragma: no cover
            return {"revision": None}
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
    out: Path | None = None  # the batch folder

    def runs(self):
        """``runs.csv`` as a pandas DataFrame (one row per recorded run)."""
        import pandas as pd

        return pd.read_csv(Path(self.out) / "runs.csv")


BATCH_FILES = ("runs.csv", "timing.csv", "manifest.json")
"""The batch's own files in its folder (besides ``runs/``)."""


def existing_batch(out: Path) -> bool:
    return (out / "runs.csv").exists() or any((out / "runs").glob("*.json"))


def _nonempty(out: Path) -> bool:
    return out.is_dir() and any(not p.name.startswith(".write_probe.") for p in out.iterdir())


def clear_batch(out: Path) -> None:
    """``--overwrite``: remove an earlier batch's outputs from ``out`` (``runs/``, ``runs.csv``,
    ``timing.csv``, ``manifest.json``, the ``table`` command's ``table_*`` files and ``figures/``)."""
    import shutil

    for name in ("runs", "figures"):
        if (out / name).is_dir():
            shutil.rmtree(out / name)
    for p in [*(out / n for n in BATCH_FILES), *out.glob("table_*.csv"), *out.glob("table_*.md")]:
        if p.is_file():
            p.unlink()


def sumo_config_notes(study: Study, out: Path) -> list[str]:
    """``note:`` lines, each once for the whole batch: the options of the runs' SUMO configurations that the
    runs override, and their outputs, which go into each run's own ``DIR/runs/<run_id>/``."""
    from ..runner import sumo_notes

    lines: list[str] = []
    seen: set = set()
    for r in study.runs:
        key = (r.scenario.sumocfg, r.scenario.additional, r.scenario.sumo_step_s, r.scenario.seed,
               r.scenario.sumo_lateral_resolution_m)
        if key in seen or not (r.scenario.sumocfg or r.scenario.additional):
            continue
        seen.add(key)
        for n in sumo_notes(r.scenario, out / "runs" / r.run_id, label=f"{out}/runs/<run_id>"):
            if f"note: {n}" not in lines:
                lines.append(f"note: {n}")
    return lines


def check_resumable(study: Study, out: Path) -> None:
    """UserError (one line) unless ``out`` was made by this very spec (its ``spec_hash`` in the
    manifest; a manifest written before the hash existed is compared by its stored spec)."""
    mp = out / "manifest.json"
    if not mp.exists():
        return
    try:
        man = json.loads(mp.read_text())
    except (OSError, ValueError) as exc:
        raise UserError(f"{mp} cannot be read ({exc}); cannot tell which spec made {out}") from None
    stored = man.get("spec_hash") or (spec_hash(man["spec"]) if isinstance(man.get("spec"), dict) else None)
    if stored is not None and stored != study.spec_hash:
        raise UserError(f"{out} holds a batch of another spec ({man.get('spec_path', '?')}, spec hash "
                        f"{stored[:12]}; {study.path} has {study.spec_hash[:12]}); --resume continues only the "
                        "same spec: choose another --out, or --overwrite to start afresh")


def run_batch(study: Study, out: Path, workers: int | None = None, backend: str = "process",
              scheduler=None, resume: bool = False, progress: bool = True, argv=None,
              overwrite: bool = False, _kill_on: dict | None = None, sumo: str = "libsumo",
              timeseries: bool = True) -> BatchOutcome:
    """Run every run of ``study`` into ``out`` (see the module docstring); returns the counts.

    ``backend``: ``process`` (``workers`` spawned processes on this machine) or ``dask`` (the Dask
    scheduler at ``scheduler``, an address or ``"local"``). A non-empty ``out`` needs ``resume`` (continue
    the batch of the same spec) or ``overwrite`` (remove the earlier batch's outputs first). ``sumo``:
    ``libsumo`` or ``auto`` (runs without traffic offline, :func:`sumo_bridge.runner.backend_for`).
    ``timeseries`` False keeps only the records and tables (a large study). ``_kill_on`` is the tests'
    fault injection (see :func:`sumo_bridge.studies.pool._worker_main`; process backend only).
    """
    out = Path(out)
    workers = max(1, int(workers or os.cpu_count() or 1))
    if backend not in ("process", "dask"):
        raise UserError(f"unknown batch backend {backend!r}; expected 'process' or 'dask'")
    if backend == "dask" and not scheduler:
        raise UserError("--backend dask needs --scheduler ADDRESS (e.g. tcp://host:8786, or 'local')")
    if resume and overwrite:
        raise UserError("give --resume (continue the batch) or --overwrite (start afresh), not both")
    if out.exists() and not out.is_dir():
        raise UserError(f"output folder {out} is an existing file, not a folder")
    if resume:
        check_resumable(study, out)
    elif overwrite:
        clear_batch(out)
    elif _nonempty(out):
        what = "a batch (runs.csv or runs/*.json)" if existing_batch(out) else "files"
        raise UserError(f"output folder {out} is not empty (it holds {what}); pass --resume to continue the "
                        "batch, --overwrite to start afresh, or choose another --out")
    for line in format_identical(study) + sumo_config_notes(study, out):
        print(line, file=sys.stderr)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    b = _Batch(study, out, resume, timeseries)
    todo = [r for r in study.runs if r.run_id not in b.records]
    b.session.update(argv=list(argv) if argv else None, backend=backend, workers=workers,
                     scheduler=str(scheduler) if scheduler else None, to_run=len(todo))
    b.write_manifest()
    b.write_tables()
    tasks = [RunTask(r.run_id, r.scenario, sumo=sumo, rows=timeseries,
                     ts_path=str(out / "runs" / f"{r.run_id}.csv") if (backend == "process" and timeseries) else None,
                     out_dir=str(out / "runs" / r.run_id))  # SUMO's outputs and log: each run its own folder
             for r in todo]

    def start_bar():
        if progress:
            from tqdm import tqdm

            b.bar = tqdm(total=study.n_runs, initial=b.n_skipped, unit="run", desc=study.name,
                         file=sys.stderr, dynamic_ncols=True, mininterval=0.5, smoothing=0.1)

    interrupted = aborted = False
    old_term = None
    if threading.current_thread() is threading.main_thread():  # SIGTERM (kill, SLURM scancel) = Ctrl-C
        old_term = signal.signal(signal.SIGTERM, _term_to_interrupt)
    try:
        if tasks and backend == "process":
            start_bar()
            run_process_pool(tasks, workers, b.on_result, b.on_crash, kill_on=_kill_on)
        elif tasks:  # the bar starts once the scheduler answered
            run_dask(tasks, scheduler, b.on_result, b.on_crash, workers=workers, on_connected=start_bar)
    except KeyboardInterrupt:
        interrupted = True
    except UserError:
        if not resume and not b.ran:  # e.g. no scheduler: leave no half-made batch behind
            aborted = True
            if b.bar is not None:
                b.bar.close()
            clear_batch(out)
            with contextlib.suppress(OSError):
                out.rmdir()
        raise
    finally:
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)
        if not aborted:
            b.finish(interrupted)
    return BatchOutcome(n_runs=study.n_runs, n_skipped=b.n_skipped, n_ran=len(b.ran), n_failed=b.n_failed(),
                        n_missing=study.n_runs - len(b.records), interrupted=interrupted, ran_ids=tuple(b.ran),
                        out=out)


class _Batch:
    """The parent's side of a batch: the records, the tables and manifest, the retry policy."""

    def __init__(self, study: Study, out: Path, resume: bool, timeseries: bool = True):
        self.study, self.out = study, out
        self.by_id = {r.run_id: r for r in study.runs}
        self.records: dict[str, dict] = {}
        if resume:
            for r in study.runs:
                rec = load_valid_record(out, r, timeseries)
                if rec is not None:
                    self.records[r.run_id] = rec
        self.n_skipped = len(self.records)
        self.ran: list[str] = []
        self.warned: set[str] = set()
        self._next_write = 0.0
        self.bar = None
        self.manifest_path = out / "manifest.json"
        self.sessions = []
        if resume and self.manifest_path.exists():
            try:
                self.sessions = list(json.loads(self.manifest_path.read_text()).get("sessions", []))
            except (OSError, ValueError):
                self.sessions = []
        self.session = {"started_utc": _now(), "argv": None, "backend": None, "workers": None,
                        "scheduler": None, "resumed": bool(resume), "skipped": self.n_skipped, "to_run": 0}
        self.sessions.append(self.session)

    def write_manifest(self) -> None:
        study = self.study
        write_json(self.manifest_path, {
            "study": study.name, "description": study.description, "spec_path": str(study.path),
            "spec_sha256": study.text_sha256, "spec_hash": study.spec_hash,
            "spec": json.loads(json.dumps(study.doc, default=str)), "n_runs": study.n_runs,
            "runs": [{"run_id": r.run_id, "name": name_of(r), **{k: param_value(r, k) for k in r.params}}
                     for r in study.runs],
            "versions": versions(), "git": git_revision(), "sessions": self.sessions,
        })

    def write_tables(self) -> None:
        import time

        t0 = time.monotonic()
        atomic_write_text(self.out / "runs.csv", runs_csv_text(self.study, self.records))
        atomic_write_text(self.out / "timing.csv", timing_csv_text(self.study, self.records))
        t1 = time.monotonic()
        self._next_write = t1 + TABLE_REWRITE_FACTOR * (t1 - t0)  # the rewrites cost at most 1/20 of the time

    def maybe_write_tables(self) -> None:
        import time

        if time.monotonic() >= self._next_write:
            self.write_tables()

    def n_failed(self) -> int:
        return sum(1 for rec in self.records.values()
                   if rec["status"] != "ok" or not (rec.get("summary") or {}).get("completed"))

    def record(self, task: RunTask, result: TaskResult, attempts: int) -> None:
        run = self.by_id[task.run_id]
        if result.rows is not None:  # remote worker: the parent writes the time series
            write_timeseries(self.out / "runs" / f"{run.run_id}.csv", result.rows)
        for rel, data in (result.files or {}).items():  # ... and what its SUMO wrote
            atomic_write_bytes(self.out / "runs" / run.run_id / rel, data)
        rec = make_record(run, result, attempts)
        write_json(self.out / "runs" / f"{run.run_id}.json", rec)
        self.records[run.run_id] = rec
        self._warn(run, rec)
        self.ran.append(run.run_id)
        self.maybe_write_tables()
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(failed=self.n_failed(), refresh=False)

    def _warn(self, run: Run, rec: dict) -> None:
        """A run's set-up warnings (a route no speed can steer, a stability bound) as ``warning:`` lines,
        each text once per batch (its row in runs.csv has them all)."""
        for w in filter(None, str((rec.get("summary") or {}).get("warnings") or "").split("; ")):
            if w not in self.warned:
                self.warned.add(w)
                _note(self.bar, f"warning: run {run.name or run.run_id}: {w}")

    def on_result(self, task: RunTask, result: TaskResult) -> bool:
        if result.status == "error" and task.attempt < MAX_ATTEMPTS:
            # usually deterministic, but not always (e.g. numba failing to write its cache while
            # another process recompiles): one more try, in whichever worker is free
            _note(self.bar, f"run {task.run_id}: {result.error} (attempt {task.attempt} of "
                            f"{MAX_ATTEMPTS}); retrying")
            return True
        self.record(task, result, task.attempt)
        return False

    def on_crash(self, task: RunTask, reason: str) -> bool:
        msg = f"run {task.run_id}: {reason} (attempt {task.attempt} of {MAX_ATTEMPTS})"
        if task.attempt < MAX_ATTEMPTS:
            _note(self.bar, msg + "; retrying")
            return True
        _note(self.bar, msg + "; recorded as crashed")
        self.record(task, TaskResult(task.run_id, "crashed", error=f"{reason} on {MAX_ATTEMPTS} attempts"),
                    task.attempt)
        return False

    def finish(self, interrupted: bool) -> None:
        if self.bar is not None:
            self.bar.close()
        self.write_tables()
        self.session.update(finished_utc=_now(), ran=len(self.ran), interrupted=interrupted)
        self.write_manifest()


def _term_to_interrupt(signum, frame):
    raise KeyboardInterrupt


def _note(bar, msg: str) -> None:
    if bar is not None:
        bar.write(msg, file=sys.stderr)
    else:
        print(msg, file=sys.stderr)
