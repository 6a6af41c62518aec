"""Run a batch on a Dask distributed cluster (``lateral-study batch --backend dask --scheduler ADDRESS``).

libsumo allows one simulation per *process*, and a Dask worker runs tasks in threads, so a task never
runs SUMO in the worker itself: each worker thread owns a helper subprocess (``python -m
sumo_bridge.studies.dask_backend``) that executes the runs one at a time, and the task only ships the run to it
and the result back. The helper is started on the thread's first task and reused (imports and numba's
cache are paid once per thread, not per run); it exits when its pipe closes, i.e. with the worker. If the
helper dies during a run, the task raises :class:`HelperDied`, and the client queues the run once more
(like the process backend). Time series come back to the client, which writes every file, so workers
need no shared filesystem.

Outputs are those of the process backend, byte for byte (``runs.csv`` depends only on the results).
"""

from __future__ import annotations

import os
import pickle
import struct
import subprocess
import sys
import threading

from ..errors import UserError

_local = threading.local()


class HelperDied(RuntimeError):
    """The helper subprocess running a task died (killed, out of memory, crashed in SUMO)."""


def _send(fh, obj) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    fh.write(struct.pack("<Q", len(data)))
    fh.write(data)
    fh.flush()


def _recv(fh):
    head = fh.read(8)
    if len(head) < 8:
        raise EOFError
    (n,) = struct.unpack("<Q", head)
    data = fh.read(n)
    if len(data) < n:
        raise EOFError
    return pickle.loads(data)


def _helper() -> subprocess.Popen:
    p = getattr(_local, "proc", None)
    if p is None or p.poll() is not None:
        env = dict(os.environ)
        env.setdefault("LIBSUMO_AS_TRACI", "quiet")
        p = subprocess.Popen([sys.executable, "-m", "sumo_bridge.studies.dask_backend"], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, env=env)
        _local.proc = p
    return p


def run_task(task: dict) -> dict:
    """The Dask task: run ``task`` (see :func:`sumo_bridge.runner.execute_task`) in this thread's helper."""
    p = _helper()
    try:
        _send(p.stdin, {**task, "ts_path": None})
        return _recv(p.stdout)
    except (EOFError, OSError, pickle.UnpicklingError):
        code = p.wait()
        _local.proc = None
        raise HelperDied(f"helper process died (exit code {code})") from None


def _serve() -> None:  # pragma: no cover - runs in the helper subprocess
    """Helper main: tasks in on stdin, results out on the original stdout; SUMO's own prints go to stderr."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    proto_out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # anything SUMO or a library prints must not corrupt the result stream
    sys.stdout = sys.stderr
    proto_in = sys.stdin.buffer
    from ..runner import execute_task

    while True:
        try:
            task = _recv(proto_in)
        except EOFError:
            break
        _send(proto_out, execute_task(task))


def run_dask(tasks: list[dict], scheduler, on_result, on_crash, workers: int = 2) -> None:
    """Submit ``tasks`` to the Dask scheduler at ``scheduler`` (an address, a cluster object, or
    ``"local"`` for a loopback ``LocalCluster`` of ``workers`` single-threaded processes) and hand each
    result to ``on_result`` in this process; ``on_crash(task, reason)`` decides on a retry."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise UserError("--backend dask needs dask[distributed]: pip install 'lateral-study[dask]'") from None
    cluster = None
    if scheduler == "local":
        from distributed import LocalCluster

        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None)
        scheduler = cluster
    try:
        client = Client(scheduler, timeout="60s")
    except (OSError, TimeoutError) as exc:
        if cluster is not None:
            cluster.close()
        raise UserError(f"cannot connect to the Dask scheduler {scheduler}: {exc}") from None
    futures = {}
    try:
        def submit(t):
            f = client.submit(run_task, t, pure=False, key=f"lateral-run-{t['run_id']}-a{t['attempt']}-{os.getpid()}")
            futures[f] = t
            return f

        ac = as_completed([submit(t) for t in tasks])
        for fut in ac:
            t = futures.pop(fut)
            try:
                res = fut.result()
            except Exception as exc:  # the helper or the Dask worker died during the run
                if on_crash(t, f"{type(exc).__name__}: {exc}"):
                    ac.add(submit({**t, "attempt": t["attempt"] + 1}))
                continue
            if on_result(t, res):
                ac.add(submit({**t, "attempt": t["attempt"] + 1}))
    finally:
        if futures:
            client.cancel(list(futures))
        client.close()
        if cluster is not None:
            cluster.close()


if __name__ == "__main__":  # pragma: no cover
    _serve()
