"""Batch studies against real SUMO (libsumo in spawned workers, and on a loopback Dask cluster).

One small spec (6 runs of 3 s on the paper track, traffic 0-5) is run once as the reference; the other
batches (other worker count, a killed worker, an interrupted + resumed batch, Dask) must reproduce its
``runs.csv`` byte for byte.
"""

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

from sumo_bridge.studies.batch import run_batch
from sumo_bridge.cli import main
from sumo_bridge.sim.results import RUNS_METRICS, TIMESERIES_COLUMNS
from sumo_bridge.studies.spec import load_study, run_id_of

pytestmark = pytest.mark.slow  # the whole module: its tests run real studies (pytest -m "not slow" skips it)

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "networks" / "studies" / "traffic_density.toml"
# legitimately empty for a completed, coupled run: no failure time, no first off-route time (text metrics
# such as failure_reason are "")
MAY_BE_EMPTY = {"failure_time_s", "first_off_route_time_s", "min_ttc_s", "min_leader_gap_m",  # NaN: none happened,
                "first_red_light_violation_s", "first_right_of_way_violation_s"}  # no leader, no violation

SPEC = """\
[study]
name = "tiny"

[scenario]
network = "paper_track"
config = "realistic"
duration_s = 3.0

[sweep]
controller = ["st-smc", "smc"]
traffic = [0, 3, 5]
"""


@pytest.fixture(scope="module")
def spec(tmp_path_factory):
    p = tmp_path_factory.mktemp("spec") / "tiny.toml"
    p.write_text(SPEC)
    return p


@pytest.fixture(scope="module")
def reference(spec, tmp_path_factory):
    out = tmp_path_factory.mktemp("ref")
    res = run_batch(load_study(spec), out, workers=2, progress=False)
    assert res.n_ran == 6 and res.n_missing == 0 and not res.interrupted
    return out


def _write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def test_reference_batch_outputs(reference, spec):
    study = load_study(spec)
    df = pd.read_csv(reference / "runs.csv")
    assert list(df.run_id) == [r.run_id for r in study.runs]  # one row per run, in spec order
    assert (df.status == "ok").all() and df.completed.all()
    summ = json.loads((reference / "runs" / f"{df.run_id[0]}.json").read_text())["summary"]
    for m in RUNS_METRICS:
        assert m in df.columns
        if m not in MAY_BE_EMPTY and not isinstance(summ[m], str):  # text fields are "" when nothing happened
            assert df[m].notna().all(), m
    assert "wall_s" not in df.columns  # wall-clock lives in timing.csv
    assert {"controller", "traffic", "seed", "mu"} <= set(df.columns)
    for rid in df.run_id:
        ts = pd.read_csv(reference / "runs" / f"{rid}.csv")
        assert tuple(ts.columns) == TIMESERIES_COLUMNS and len(ts) == 301
    man = json.loads((reference / "manifest.json").read_text())
    assert man["versions"]["sumo"] and man["versions"]["python"] and man["versions"]["packages"]["numpy"]
    assert "revision" in man["git"] and man["spec"]["sweep"]["traffic"] == [0, 3, 5]
    timing = pd.read_csv(reference / "timing.csv")
    assert list(timing.run_id) == list(df.run_id) and (timing.attempts == 1).all()


def test_same_spec_other_worker_count_is_byte_identical(reference, spec, tmp_path):
    run_batch(load_study(spec), tmp_path, workers=1, progress=False)
    assert (tmp_path / "runs.csv").read_bytes() == (reference / "runs.csv").read_bytes()


def _cpu_ticks(pid):
    f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return int(f[11]) + int(f[12])  # utime + stime


def test_sigkill_of_a_worker_loses_only_its_run(tmp_path):
    import multiprocessing as mp

    # runs long enough (20 s simulated, about half a second each) that a worker seen busy is mid-run: the
    # tiny spec's 3 s runs take ~0.1 s once paths and kernels are cached, shorter than the busy check below
    spec = _write(tmp_path, """\
        [scenario]
        network = "paper_track"
        duration_s = 20.0

        [sweep]
        traffic = [0, 5]
        seed = [0, 1]
        """)
    reference = tmp_path / "reference"
    run_batch(load_study(spec), reference, workers=2, progress=False)
    study = load_study(spec)
    tmp_path = tmp_path / "killed"
    box = {}
    th = threading.Thread(target=lambda: box.setdefault("res", run_batch(study, tmp_path, workers=2,
                                                                            progress=False)))
    th.start()
    killed = None
    deadline = time.time() + 60
    while killed is None and time.time() < deadline and th.is_alive():
        if len(list((tmp_path / "runs").glob("*.json"))) >= 1:  # workers are warm and mid-batch
            for p in mp.active_children():
                if p.name == "lateral-study-worker" and p.is_alive():
                    c0 = _cpu_ticks(p.pid)
                    time.sleep(0.15)
                    if _cpu_ticks(p.pid) > c0:  # busy with a run, not idle between runs
                        os.kill(p.pid, signal.SIGKILL)
                        killed = p.pid
                        break
        time.sleep(0.05)
    th.join(120)
    assert killed is not None, "no busy worker to kill"
    res = box["res"]
    assert res.n_missing == 0 and not res.interrupted
    df = pd.read_csv(tmp_path / "runs.csv")
    assert len(df) == study.n_runs and (df.status == "ok").all()
    timing = pd.read_csv(tmp_path / "timing.csv")
    assert sorted(timing.attempts) == [1] * (study.n_runs - 1) + [2]  # only the killed run was redone
    assert (tmp_path / "runs.csv").read_bytes() == (reference / "runs.csv").read_bytes()


def test_worker_killed_twice_records_the_run_as_crashed(tmp_path):
    spec = _write(tmp_path, """\
        [scenario]
        duration_s = 3.0
        traffic = 0
        [sweep]
        controller = ["st-smc", "smc"]
        """)
    study = load_study(spec)
    victim = study.runs[0].run_id
    res = run_batch(study, tmp_path / "out", workers=2, progress=False, _kill_on={victim: 2})
    assert res.n_missing == 0 and res.n_failed == 1
    df = pd.read_csv(tmp_path / "out" / "runs.csv").set_index("run_id")
    assert df.loc[victim, "status"] == "crashed" and not df.loc[victim, "completed"]
    assert "SIGKILL" in df.loc[victim, "failure_reason"]
    assert df.loc[study.runs[1].run_id, "status"] == "ok"
    assert pd.read_csv(tmp_path / "out" / "timing.csv").set_index("run_id").loc[victim, "attempts"] == 2


def test_ctrl_c_keeps_finished_runs_and_resume_runs_only_the_rest(reference, spec, tmp_path):
    out = tmp_path / "b"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    p = subprocess.Popen([sys.executable, "-m", "sumo_bridge.cli", "batch", str(spec), "--out", str(out),
                          "--workers", "2", "--quiet"], env=env, start_new_session=True,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while time.time() < deadline and p.poll() is None:
        if len(list((out / "runs").glob("*.json"))) >= 2:
            break
        time.sleep(0.05)
    assert p.poll() is None, "the batch finished before it could be interrupted"
    os.killpg(p.pid, signal.SIGINT)  # what Ctrl-C does: the whole foreground process group
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "--resume" in err
    done = pd.read_csv(out / "runs.csv")
    assert 2 <= len(done) < 6 and (done.status == "ok").all()
    mtimes = {rid: (out / "runs" / f"{rid}.csv").stat().st_mtime_ns for rid in done.run_id}

    study = load_study(spec)
    res = run_batch(study, out, workers=2, resume=True, progress=False)
    assert res.n_skipped == len(done)
    assert set(res.ran_ids) == {r.run_id for r in study.runs} - set(done.run_id)
    assert all((out / "runs" / f"{rid}.csv").stat().st_mtime_ns == t for rid, t in mtimes.items())
    assert (out / "runs.csv").read_bytes() == (reference / "runs.csv").read_bytes()
    assert [s["resumed"] for s in json.loads((out / "manifest.json").read_text())["sessions"]] == [False, True]
    # a second resume has nothing to do; a damaged time series is detected and rerun
    rid = study.runs[0].run_id
    ts = out / "runs" / f"{rid}.csv"
    ts.write_text(ts.read_text()[:500])
    res2 = run_batch(study, out, workers=1, resume=True, progress=False)
    assert res2.ran_ids == (rid,)
    assert (out / "runs.csv").read_bytes() == (reference / "runs.csv").read_bytes()


def test_dask_local_cluster_gives_the_same_runs_csv(reference, spec, tmp_path):
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        res = run_batch(load_study(spec), tmp_path, backend="dask", scheduler=cluster.scheduler_address,
                        progress=False)
    assert res.n_ran == 6 and res.n_missing == 0
    assert (tmp_path / "runs.csv").read_bytes() == (reference / "runs.csv").read_bytes()
    for rid in pd.read_csv(tmp_path / "runs.csv").run_id:
        a = (tmp_path / "runs" / f"{rid}.csv").read_bytes()
        assert a == (reference / "runs" / f"{rid}.csv").read_bytes()


def test_table_groups_and_writes_csv_markdown_and_figure(reference, capsys):
    assert main(["table", str(reference), "--by", "controller,traffic"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("| controller | traffic | n | failed | rms_y_l_m | max_abs_e_y_m | rms_delta_fb_rate_radps |")
    t = pd.read_csv(reference / "table_controller_traffic.csv")
    assert len(t) == 6 and (t.n_runs == 1).all() and (t.completion_rate == 1.0).all() and (t.n_failed == 0).all()
    for c in ("max_abs_e_y_m_mean", "max_abs_e_y_m_median", "max_abs_e_y_m_p95", "max_abs_e_y_m_max",
              "rms_e_y_m_mean", "max_abs_y_l_m_p95", "max_abs_e_y_m_ci_lo", "rms_delta_fb_rate_radps_mean",
              "cmd_reversals_per_s_median"):
        assert t[c].notna().all()
    assert (reference / "table_controller_traffic.md").read_text().count("\n") == 10  # 6 groups + note
    assert (reference / "figures" / "max_abs_e_y_m_controller_traffic.png").stat().st_size > 1000
    assert main(["table", str(reference), "--by", "controller", "--no-plot"]) == 0
    t = pd.read_csv(reference / "table_controller.csv")
    assert list(t.n_runs) == [3, 3]
    df = pd.read_csv(reference / "runs.csv")
    st = df[df.controller == "st-smc"].max_abs_e_y_m
    row = t.set_index("controller").loc["st-smc"]
    assert row.max_abs_e_y_m_max == pytest.approx(st.max(), rel=1e-9)
    assert row.max_abs_e_y_m_median == pytest.approx(st.median(), rel=1e-9)
    assert main(["table", str(reference), "--by", "colour"]) == 2
    assert "colour" in capsys.readouterr().err


def test_dry_run_lists_runs_and_runs_nothing(spec, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["batch", "--dry-run", str(spec)]) == 0
    out = capsys.readouterr().out
    study = load_study(spec)
    assert "6 run(s)" in out and all(r.run_id in out for r in study.runs)
    assert list(tmp_path.iterdir()) == []


def test_example_spec_is_valid_and_small():
    study = load_study(EXAMPLE)
    assert study.n_runs == 12
    assert {r.scenario.controller for r in study.runs} == {"st-smc", "afsmc-dob"}
    assert len({r.scenario.traffic for r in study.runs}) >= 3
    assert sum(r.scenario.duration_s for r in study.runs) <= 12 * 90


def test_run_id_is_a_stable_hash_of_the_resolved_parameters(tmp_path):
    a = load_study(_write(tmp_path, """\
        [scenario]
        duration_s = 5
        [sweep]
        mu = [1, 0.5]
        """, "a.toml"))
    b = load_study(_write(tmp_path, """\
        [[runs]]
        mu = 0.5
        duration_s = 5.0
        [[runs]]
        duration_s = 5.0
        mu = 1.0
        [[runs]]
        mu = 1.0
        duration_s = 5.0
        """, "b.toml"))
    assert [r.run_id for r in a.runs] == [b.runs[1].run_id, b.runs[0].run_id]
    assert b.n_runs == 2  # the duplicate is run once
    assert run_id_of(a.runs[0].scenario) == a.runs[0].run_id and len(a.runs[0].run_id) == 12
    assert a.runs[0].run_id != a.runs[1].run_id


@pytest.mark.parametrize("body, words", [
    ("[scenario]\nduration_s = 3.0\ncolour = 'red'\n", ["colour", "unknown key", "allowed:", "controller"]),
    ("[sweep]\ncontroler = ['smc']\n", ["controler", "unknown key", "allowed:"]),
    ("[sweep]\ntraffic = ['many']\n", ["traffic", "must be an integer", "'many'"]),
    ("[scenario]\nduration_s = 'long'\n", ["duration_s", "must be a number"]),
    ("[sweep]\nmu = [0.8, 0.0]\n", ["mu", "> 0", "0.0"]),
    ("[sweep]\nmu = [-0.3]\n", ["mu", "> 0"]),
    ("[scenario]\nduration_s = 0\n", ["duration_s", "> 0"]),
    ("[sweep]\ncontroller = ['st-smc', 'pid']\n", ["pid", "known:", "st-smc"]),
    ("[sweep]\nseed = []\n", ["seed", "non-empty list"]),
    ("[scenarios]\nduration_s = 3.0\n", ["scenarios", "allowed tables"]),
    ("[scenario]\nduration_s = 3.0\n[[runs]]\nnetwork = 'atlantis'\n", ["atlantis"]),
])
def test_bad_spec_is_one_error_line_exit_2_nothing_run(tmp_path, capsys, body, words):
    spec = _write(tmp_path, body)
    out = tmp_path / "out"
    assert main(["batch", str(spec), "--out", str(out), "--workers", "2"]) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and str(spec) in lines[0], cap.err
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert not out.exists() and cap.out == ""


def test_existing_batch_needs_resume(reference, spec, capsys):
    assert main(["batch", str(spec), "--out", str(reference), "--quiet"]) == 2
    assert "--resume" in capsys.readouterr().err


def test_a_route_no_speed_can_steer_is_in_the_rows_and_warned_once(tmp_path, capsys):
    """issue 24: every run of a study on a 5 m radius arc (under the 6.75 m the steering margin reaches)
    says feasible = false with the warning in its row, and the batch prints the warning once."""
    import sys as _sys

    _sys.path.insert(0, str(REPO / "tests"))
    from netgen import circle_arc_net

    net = circle_arc_net(tmp_path / "net", radius_m=5.0, n_edges=2, speed_mps=10.0)
    spec = tmp_path / "tight.toml"
    spec.write_text(textwrap.dedent(f"""\
        [study]
        name = "tight"

        [scenario]
        network = "{net}"
        route = "e0,e1,e2"
        duration_s = 6.0
        traffic = 0

        [sweep]
        controller = ["st-smc", "lqr"]
        """))
    res = run_batch(load_study(spec), tmp_path / "out", workers=1, progress=False)
    assert res.n_ran == 2
    df = pd.read_csv(tmp_path / "out" / "runs.csv")
    assert (~df.feasible).all() and df.warnings.str.contains("not steerable at any speed").all()
    err = capsys.readouterr().err
    assert err.count("not steerable at any speed") == 1 and "warning: run " in err
