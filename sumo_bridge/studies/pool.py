"""The one worker pool: spawned processes, one SUMO each (libsumo allows one simulation per process).

Used by every caller that runs many scenarios on this machine: ``batch`` (process backend), the paper
reproduction, the tuner. A worker that dies (SIGKILL, the OOM killer, a segfault in SUMO) loses only the
task it was executing: the parent sees the process sentinel, starts a replacement and lets the caller
decide on a retry. Workers ignore SIGINT (Ctrl-C is the parent's to handle); the parent stops them with
SIGTERM when it is interrupted.
"""

from __future__ import annotations

import os
import signal
from collections import deque
from dataclasses import dataclass


def _on_sigterm(signum, frame):  # pragma: no cover - runs in the worker
    raise SystemExit(128 + signum)


def _worker_main(conn, work, kill_on: dict | None = None) -> None:  # pragma: no cover - runs in the worker
    """Loop of a spawned worker: receive a task, ``work(task)``, send the result; ``None`` or EOF ends it.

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
        conn.send(work(task))


@dataclass
class _Slot:
    proc: object
    conn: object
    task: dict | None = None


def run_process_pool(tasks: list[dict], workers: int, on_result, on_crash, work=None,
                     kill_on: dict | None = None) -> None:
    """Execute ``tasks`` on ``workers`` spawned processes, one SUMO each, in the order given.

    Each task is a dict with at least ``run_id`` and ``attempt``; ``work(task) -> result`` (a module-level
    function, default :func:`sumo_bridge.runner.execute_task`) runs it in a worker. ``on_result(task,
    result)`` is called in this process for every finished task and ``on_crash(task, reason)`` when a
    worker died during it; either returns True to queue the task again (``attempt + 1``).
    """
    if work is None:
        from ..runner import execute_task as work
    import multiprocessing as mp
    from multiprocessing.connection import wait

    ctx = mp.get_context("spawn")  # never fork: libsumo and numba hold process-global state
    pending = deque(tasks)
    slots: list[_Slot] = []

    def start() -> _Slot:
        parent_conn, child_conn = ctx.Pipe(duplex=True)
        p = ctx.Process(target=_worker_main, args=(child_conn, work, kill_on), daemon=True,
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
