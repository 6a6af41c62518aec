"""The one worker pool: spawned processes, one SUMO each (libsumo allows one simulation per process).

Used by every caller that runs many scenarios on this machine: ``batch`` (process backend), the paper
reproduction, the tuner. A worker that dies (SIGKILL, the OOM killer, a segfault in SUMO) loses only the
task it was executing: the parent sees the process sentinel, starts a replacement and lets the caller
decide on a retry. Workers ignore SIGINT (Ctrl-C is the parent's to handle); the parent stops them with
SIGTERM when it is interrupted.
"""

from __future__ import annotations

import dataclasses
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
        if kill_on and task.attempt <= kill_on.get(task.run_id, 0):
            os.kill(os.getpid(), signal.SIGKILL)
        conn.send(work(task))


@dataclass
class _Slot:
    proc: object
    conn: object
    task: object | None = None


def _retry(task):
    """The same task one attempt later (any dataclass with an ``attempt`` field)."""
    return dataclasses.replace(task, attempt=task.attempt + 1)


def run_process_pool(tasks: list, workers: int, on_result, on_crash, work=None,
                     kill_on: dict | None = None) -> None:
    """Execute ``tasks`` on ``workers`` spawned processes, one SUMO each, in the order given (a one-shot
    :class:`WorkerPool`; see there for ``work``, ``on_result`` and ``on_crash``)."""
    with WorkerPool(min(workers, max(len(tasks), 1)), work, kill_on) as pool:
        pool.run(tasks, on_result, on_crash)


class WorkerPool:
    """Spawned worker processes that stay up between :meth:`run` calls (a tuner evaluates one
    generation per call; the workers keep their compiled kernels and caches).

    Each task is a picklable dataclass with at least ``run_id`` and ``attempt`` (a
    :class:`sumo_bridge.runner.RunTask` for the default work); ``work(task) -> result`` (a module-level
    function, default :func:`sumo_bridge.runner.execute_task`, which returns a
    :class:`~sumo_bridge.runner.TaskResult`) runs it in a worker. ``on_result(task, result)`` is called in
    this process for every finished task and ``on_crash(task, reason)`` when a worker died during it; either
    returns True to queue the task again (``attempt + 1``). Leaving the
    ``with`` block normally asks the workers to exit; an exception (Ctrl-C) terminates them.
    """

    def __init__(self, workers: int, work=None, kill_on: dict | None = None):
        import multiprocessing as mp

        if work is None:
            from ..runner import execute_task as work
        self.workers = max(1, int(workers))
        self.work, self.kill_on = work, kill_on
        self.ctx = mp.get_context("spawn")  # never fork: libsumo and numba hold process-global state
        self.slots: list[_Slot] = []
        self.pending: deque = deque()

    def __enter__(self) -> "WorkerPool":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(clean=exc_type is None)

    def _start(self) -> _Slot:
        parent_conn, child_conn = self.ctx.Pipe(duplex=True)
        p = self.ctx.Process(target=_worker_main, args=(child_conn, self.work, self.kill_on), daemon=True,
                             name="lateral-study-worker")
        p.start()
        child_conn.close()
        return _Slot(p, parent_conn)

    def _assign(self, s: _Slot) -> None:
        s.task = None
        if not self.pending:
            return
        t = self.pending.popleft()
        try:
            s.conn.send(t)
        except (OSError, BrokenPipeError):  # the worker died while idle: replace it, nothing is lost
            s.proc.join(1.0)
            s.conn.close()
            fresh = self._start()
            s.proc, s.conn = fresh.proc, fresh.conn
            s.conn.send(t)
        s.task = t

    def run(self, tasks: list, on_result, on_crash) -> None:
        """Run ``tasks`` to the end (retries included) on the pool's workers."""
        from multiprocessing.connection import wait

        self.pending = deque(tasks)
        while len(self.slots) < min(self.workers, len(self.pending)):
            self.slots.append(self._start())
        for s in self.slots:
            self._assign(s)
        while self.pending or any(s.task is not None for s in self.slots):
            busy = [s for s in self.slots if s.task is not None]
            if not busy:  # every worker died while idle: start fresh ones
                self.close(clean=False)
                self.slots = [self._start() for _ in range(min(self.workers, len(self.pending)))]
                for s in self.slots:
                    self._assign(s)
                continue
            ready = set(wait([s.conn for s in busy] + [s.proc.sentinel for s in busy]))
            for s in busy:
                self._collect(s, ready, on_result, on_crash)

    def _collect(self, s: _Slot, ready: set, on_result, on_crash) -> None:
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
                self.pending.appendleft(_retry(t))
            self._assign(s)
        elif s.proc.sentinel in ready or not s.proc.is_alive():
            t = s.task
            s.proc.join(1.0)
            code = s.proc.exitcode
            s.conn.close()
            why = (f"killed by {signal.Signals(-code).name}" if code is not None and code < 0
                   else f"exit code {code}")
            if on_crash(t, f"worker process died ({why})"):
                self.pending.appendleft(_retry(t))
            self.slots.remove(s)
            if self.pending:
                n = self._start()
                self.slots.append(n)
                self._assign(n)

    def close(self, clean: bool = True) -> None:
        """Stop the workers: ask them to exit (``clean``) or terminate them."""
        for s in self.slots:
            if clean:
                try:
                    s.conn.send(None)
                except (OSError, BrokenPipeError):
                    pass
            else:
                s.proc.terminate()
        for s in self.slots:
            s.proc.join(5.0)
            if s.proc.is_alive():
                s.proc.kill()
                s.proc.join(1.0)
            s.conn.close()
        self.slots = []
