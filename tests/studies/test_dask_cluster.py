"""Batches on a real Dask cluster (issue 18): ``dask scheduler`` and ``dask worker`` started as
subprocesses, the worker from the installed wheel only (no checkout, no PYTHONPATH, its own folder).

- a catalogue network runs on it; a network given by path is shipped to the worker (by content hash) and
  gives the same time series as a local run;
- a path network that cannot be shipped and is missing on the worker fails with the path to share;
- a scheduler that does not answer fails in under 10 s, saying "connecting to ..." first.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pandas as pd
import pytest

from netgen import straight_net
from sumo_bridge.runner import run_scenario
from sumo_bridge.sim.results import write_timeseries
from sumo_bridge.studies import dask_backend
from sumo_bridge.studies.batch import run_batch
from sumo_bridge.studies.spec import load_study

pytestmark = pytest.mark.slow  # the whole module: its tests run real studies (pytest -m "not slow" skips it)

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def cluster(wheel_env, tmp_path_factory):
    """(scheduler address, the worker's TMPDIR): one scheduler, one single-threaded worker."""
    d = tmp_path_factory.mktemp("dask")
    sched_file = d / "scheduler.json"
    wtmp = d / "worker-tmp"
    wtmp.mkdir()
    procs = []
    try:
        procs.append(subprocess.Popen(
            [str(wheel_env.python), "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", "0",
             "--no-dashboard", "--scheduler-file", str(sched_file)],
            cwd=d, env=wheel_env.env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        deadline = time.time() + 60
        while not sched_file.exists() and time.time() < deadline:
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        procs.append(subprocess.Popen(
            [str(wheel_env.python), "-m", "dask", "worker", "--scheduler-file", str(sched_file), "--nworkers", "1",
             "--nthreads", "1", "--no-dashboard", "--local-directory", str(d / "worker-space")],
            cwd=wtmp, env=wheel_env.env(TMPDIR=str(wtmp)), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(address, timeout="30s") as c:
            c.wait_for_workers(1, timeout=90)
        yield address, wtmp
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                p.kill()


def _spec(tmp_path: Path, body: str) -> Path:
    p = tmp_path / "spec.toml"
    p.write_text(textwrap.dedent(body))
    return p


def test_worker_with_only_the_package_runs_catalogue_and_shipped_path_networks(cluster, tmp_path):
    address, wtmp = cluster
    net = straight_net(tmp_path / "net", length_m=600.0, n_edges=3)
    spec = _spec(tmp_path, f"""\
        [scenario]
        duration_s = 2.0
        [[runs]]
        network = "paper_track"
        traffic = 0
        [[runs]]
        network = "{net}"
        route = "e0,e1,e2"
        traffic = 2
        """)
    study = load_study(spec)
    out = tmp_path / "out"
    res = run_batch(study, out, backend="dask", scheduler=address, progress=False)
    assert res.n_ran == 2 and res.n_missing == 0 and res.n_failed == 0
    df = pd.read_csv(out / "runs.csv")
    assert list(df.status) == ["ok", "ok"] and df.completed.all()
    assert list(df.network) == ["paper_track", str(net)]
    # the path network travelled with the task: the worker ran on its copy, named by the content hash
    sha = hashlib.sha256(net.read_bytes()).hexdigest()
    assert (wtmp / "lateral-study-nets" / sha / net.name).read_bytes() == net.read_bytes()
    rid = study.runs[1].run_id
    rec = json.loads((out / "runs" / f"{rid}.json").read_text())
    assert rec["summary"]["network"] == str(net)  # the client's name for it, not the worker's copy
    _setup, rows, _summ = run_scenario(study.runs[1].scenario)  # the same run, here, on the original file
    write_timeseries(tmp_path / "local.csv", rows)
    assert (out / "runs" / f"{rid}.csv").read_bytes() == (tmp_path / "local.csv").read_bytes()


def test_unshipped_path_network_missing_on_the_worker_names_the_path(cluster, tmp_path, monkeypatch):
    address, _ = cluster
    net = straight_net(tmp_path / "net", length_m=600.0, n_edges=3)
    spec = _spec(tmp_path, f"""\
        [scenario]
        network = "{net}"
        route = "e0,e1,e2"
        duration_s = 1.0
        traffic = 0
        """)
    study = load_study(spec)
    shutil.rmtree(net.parent)  # gone, as on a worker that does not share the client's disk
    monkeypatch.setattr(dask_backend, "SHIP_MAX_BYTES", 0)
    res = run_batch(study, tmp_path / "out", backend="dask", scheduler=address, progress=False)
    assert res.n_failed == 1
    df = pd.read_csv(tmp_path / "out" / "runs.csv")
    msg = df.failure_reason.iloc[0]
    assert df.status.iloc[0] == "error" and str(net) in msg and "every worker shares" in msg, msg


def _silent_port():
    """A port that accepts TCP connections and never says a word (a wrong service, a hung scheduler)."""
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(8)
    return s


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("kind", ["silent", "closed"])
def test_scheduler_that_does_not_answer_fails_fast_and_says_where(tmp_path, kind):
    spec = _spec(tmp_path, "[scenario]\nduration_s = 1.0\ntraffic = 0\n")
    sock = _silent_port() if kind == "silent" else None
    port = sock.getsockname()[1] if sock else _free_port()
    out = tmp_path / "out"
    try:
        t0 = time.monotonic()
        r = subprocess.run([sys.executable, "-m", "sumo_bridge.cli", "batch", str(spec), "--out", str(out),
                            "--backend", "dask", "--scheduler", f"tcp://127.0.0.1:{port}"],
                           capture_output=True, text=True, timeout=60, cwd=tmp_path,
                           env={**os.environ, "PYTHONPATH": str(REPO)})
        wall = time.monotonic() - t0
    finally:
        if sock:
            sock.close()
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, r.stderr
    assert wall < 10.0, wall
    assert lines[0].startswith(f"connecting to the Dask scheduler tcp://127.0.0.1:{port}"), lines
    assert lines[-1].startswith(f"error: no answer from the Dask scheduler tcp://127.0.0.1:{port}"), lines
    assert "Traceback" not in r.stderr and not out.exists()

