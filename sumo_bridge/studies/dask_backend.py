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

What a worker needs: ``pip install "lateral-study[dask]"`` (the same version as the client), nothing else.
The catalogue networks ship inside the package. A network given by path (``network = "/data/x.net.xml"``)
is read by the client and shipped to the workers once per content (``client.scatter``, keyed by its
SHA-256); each worker keeps it in ``$TMPDIR/lateral-study-nets/<sha256>/`` and runs on that copy. A file
larger than :data:`SHIP_MAX_BYTES` is not shipped: the task then names the path, and a worker that lacks it
fails the run with an error saying which path it must share.

Connecting: the client says ``connecting to the Dask scheduler ADDRESS ...`` first and gives up after
:data:`CONNECT_TIMEOUT_S` (a wrong address fails in seconds, not after a frozen progress bar).
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import pickle
import platform
import struct
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

from ..errors import UserError
from ..runner import RunTask, TaskResult

_local = threading.local()

CONNECT_TIMEOUT_S = 5.0
"""How long the client waits for the scheduler to answer."""

SHIP_MAX_BYTES = int(float(os.environ.get("LATERAL_STUDY_SHIP_MAX_MB", "256")) * 1e6)
"""Networks given by path up to this size travel with the tasks (``LATERAL_STUDY_SHIP_MAX_MB``)."""


@dataclasses.dataclass(frozen=True)
class NetBlob:
    """A network file shipped to the workers: its name, SHA-256 and bytes."""

    name: str
    sha256: str
    data: bytes


def _path_network(network: str) -> Path | None:
    """The path of a scenario's network if it is given by path (None for a catalogue name)."""
    from ..runner import is_catalogue_network

    if is_catalogue_network(network):
        return None
    return Path(network).expanduser()


def _local_copy(blob: NetBlob) -> Path:
    """The worker's copy of a shipped network (written once per content, atomically)."""
    folder = Path(tempfile.gettempdir()) / "lateral-study-nets" / blob.sha256
    path = folder / blob.name
    if not path.is_file():
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{blob.name}.")
        with os.fdopen(fd, "wb") as fh:
            fh.write(blob.data)
        os.replace(tmp, path)
    return path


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


def run_task(task: RunTask, blob: NetBlob | None = None) -> TaskResult:
    """The Dask task: run ``task`` (see :func:`sumo_bridge.runner.execute_task`) in this thread's helper;
    ``blob`` is the scenario's network file when the client shipped it."""
    sc = task.scenario
    network = sc.network
    if blob is not None:
        sc = dataclasses.replace(sc, network=str(_local_copy(blob)))
    elif task.network_path and not Path(task.network_path).is_file():
        return TaskResult(task.run_id, "error", 0.0, _worker_name(),
                          error=f"network file {task.network_path} does not exist on Dask worker {_worker_name()}: "
                                "put it at that path on a filesystem every worker shares")
    p = _helper()
    try:
        _send(p.stdin, dataclasses.replace(task, scenario=sc, ts_path=None))
        res = _recv(p.stdout)
    except (EOFError, OSError, pickle.UnpicklingError):
        code = p.wait()
        _local.proc = None
        raise HelperDied(f"helper process died (exit code {code})") from None
    if blob is not None and res.summary is not None:
        res.summary["network"] = network  # the client's name for it, not the worker's copy
    return res


def _worker_name() -> str:
    return f"{platform.node()}:{os.getpid()}"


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


def _connect(client_cls, scheduler, timeout_s: float):
    """``Client(scheduler)`` within ``timeout_s``: distributed bounds the TCP connect by its timeout but not
    the handshake, so a port that accepts and never answers would hang; the client is made in a thread
    and given up after the timeout (the thread is a daemon and dies with the process)."""
    box: dict = {}

    def make():
        try:
            box["client"] = client_cls(scheduler, timeout=f"{timeout_s}s")
        except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread
            box["exc"] = exc

    th = threading.Thread(target=make, name="dask-connect", daemon=True)
    th.start()
    th.join(timeout_s + 0.5)
    if th.is_alive():
        raise TimeoutError(f"no handshake within {timeout_s:g} s")
    if "exc" in box:
        raise box["exc"]
    return box["client"]


def run_dask(tasks: list[RunTask], scheduler, on_result, on_crash, workers: int = 2, on_connected=None) -> None:
    """Submit ``tasks`` to the Dask scheduler at ``scheduler`` (an address, a cluster object, or
    ``"local"`` for a loopback ``LocalCluster`` of ``workers`` single-threaded processes) and hand each
    result to ``on_result`` in this process; ``on_crash(task, reason)`` decides on a retry.
    ``on_connected()`` is called once the scheduler answered (the caller's progress bar starts there)."""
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
    where = getattr(scheduler, "scheduler_address", scheduler)
    print(f"connecting to the Dask scheduler {where} (timeout {CONNECT_TIMEOUT_S:g} s) ...", file=sys.stderr,
          flush=True)
    try:
        client = _connect(Client, scheduler, CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError) as exc:
        if cluster is not None:
            cluster.close()
        raise UserError(f"no answer from the Dask scheduler {where} within {CONNECT_TIMEOUT_S:g} s "
                        f"({type(exc).__name__}: {' '.join(str(exc).split())[:200]}); is `dask scheduler` running "
                        "there, and is the address (tcp://HOST:8786) right?") from None
    futures = {}
    try:
        n_workers = len(client.scheduler_info().get("workers", {}))
        print(f"connected to {where}: {n_workers} worker(s)" + ("; waiting for workers to join" if not n_workers
                                                               else ""), file=sys.stderr, flush=True)
        if on_connected is not None:
            on_connected()
        blobs = {}  # network -> (scattered NetBlob future, or None and the path the workers must share)
        for t in tasks:
            net = t.scenario.network
            p = None if net in blobs else _path_network(net)
            if p is None:
                blobs.setdefault(net, (None, None))  # a catalogue network: every worker has it
                continue
            if not p.is_file() or p.stat().st_size > SHIP_MAX_BYTES:
                blobs[net] = (None, str(p.resolve()))
                continue
            data = p.read_bytes()
            blob = NetBlob(p.name, hashlib.sha256(data).hexdigest(), data)
            blobs[net] = (client.scatter(blob, broadcast=False, hash=False), None)

        def submit(t):
            fut, unshipped = blobs.get(t.scenario.network, (None, None))
            args = (t, fut) if fut is not None else (dataclasses.replace(t, network_path=unshipped),)
            f = client.submit(run_task, *args, pure=False,
                              key=f"lateral-run-{t.run_id}-a{t.attempt}-{os.getpid()}")
            futures[f] = t
            return f

        ac = as_completed([submit(t) for t in tasks])
        for fut in ac:
            t = futures.pop(fut)
            try:
                res = fut.result()
            except Exception as exc:  # the helper or the Dask worker died during the run
                if on_crash(t, f"{type(exc).__name__}: {exc}"):
                    ac.add(submit(t.retry()))
                continue
            if on_result(t, res):
                ac.add(submit(t.retry()))
    finally:
        if futures:
            client.cancel(list(futures))
        client.close()
        if cluster is not None:
            cluster.close()


if __name__ == "__main__":  # pragma: no cover
    _serve()
