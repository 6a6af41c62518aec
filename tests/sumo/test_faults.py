"""Fault injection (issue 8): a killed run never leaves a truncated result; SUMO removing the ego, a NaN
in the plant, a collision, a drifting SUMO pose and a SUMO that cannot start are each detected, recorded
with their time, and end (or not) as documented, with the files still written."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pandas as pd
import pytest

import sumo_bridge.sumo.backend as B
from netgen import straight_net
from sumo_bridge import runner
from sumo_bridge.sumo.backend import BG_TYPE, EGO, ROUTE, SumoBackend
from sumo_bridge.runner import run_to_dir
from sumo_bridge.sim.scenario import Scenario
from vehiclemodel.dynamics import P

REPO = Path(__file__).resolve().parents[2]
FILES = ("timeseries.csv", "summary.json", "scenario.json", "sumo.log")


@pytest.fixture(scope="module")
def net(tmp_path_factory):
    return straight_net(tmp_path_factory.mktemp("faults"), length_m=900.0, n_edges=3)


def _sc(net, **kw):
    return Scenario(**{"network": str(net), "route": "e0,e1,e2", "duration_s": 3.0, "traffic": 0, **kw})


def _earlier(net, out: Path) -> dict:
    run_to_dir(_sc(net, duration_s=1.0), out, plot=False)
    return {f: (out / f).read_bytes() for f in FILES}


def _env():
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), str(REPO / "tests"),
                                                        os.environ.get("PYTHONPATH", "")])}


def _use_backend(monkeypatch, cls, **kw):
    monkeypatch.setattr(runner, "make_backend", lambda name, gui=False: cls(**kw))


def _saved(out: Path):
    summ = json.loads((out / "summary.json").read_text())
    df = pd.read_csv(out / "timeseries.csv")
    return summ, df


# ------------------------------------------------------------------------ killed mid-write / mid-run
@pytest.mark.slow
def test_run_killed_mid_write_leaves_earlier_result_intact(net, tmp_path):
    """SIGKILL while timeseries.csv is being written (after its bytes, before the rename)."""
    out = tmp_path / "o"
    before = _earlier(net, out)
    script = textwrap.dedent(f"""
        import os, signal
        import sumo_bridge.sim.results as R
        from sumo_bridge.runner import run_to_dir
        from sumo_bridge.sim.scenario import Scenario
        real_fsync = os.fsync
        def fsync_then_die(fd):
            real_fsync(fd)
            os.kill(os.getpid(), signal.SIGKILL)
        R.os.fsync = fsync_then_die
        run_to_dir(Scenario(network={str(net)!r}, route="e0,e1,e2", duration_s=2.0, traffic=0, e_y0_m=0.3),
                   {str(out)!r}, plot=False)
    """)
    r = subprocess.run([sys.executable, "-c", script], env=_env(), cwd=REPO, capture_output=True, timeout=120)
    assert r.returncode == -signal.SIGKILL, r.stderr
    for f in FILES:
        assert (out / f).read_bytes() == before[f], f
    leftovers = [p.name for p in out.iterdir() if p.name not in FILES]
    # what a killed process cannot clean up: its temporary time series, and the log its SUMO was writing
    # beside sumo.log (outputs.settle_log renames it only when the run closes SUMO)
    assert all((n.startswith(".timeseries.csv.") and n.endswith(".tmp")) or n == "sumo.log.partial"
               for n in leftovers), leftovers


@pytest.mark.slow
def test_cli_run_killed_mid_run_leaves_earlier_result_intact(net, tmp_path):
    out = tmp_path / "o"
    before = _earlier(net, out)
    p = subprocess.Popen([sys.executable, "-m", "sumo_bridge.cli", "run", "--network", str(net), "--route",
                          "e0,e1,e2", "--duration", "40", "--dt-control", "1e-6", "--config", "paper", "--traffic", "3", "--no-plot", "--quiet",
                          "--overwrite", "--out",
                          str(out)], env=_env(), cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        time.sleep(5.0)  # imports, numba compile and SUMO start are done; the loop (40 M control steps) runs
        assert p.poll() is None, p.communicate()
        p.send_signal(signal.SIGKILL)
        p.wait(30)
    finally:
        if p.poll() is None:
            p.kill()
    for f in FILES:
        assert (out / f).read_bytes() == before[f], f
    df = pd.read_csv(out / "timeseries.csv")  # complete and parseable
    assert len(df) == 101 and df.t_s.iloc[-1] == pytest.approx(1.0)


# ------------------------------------------------------------------------------------ SUMO-side faults
class RemovesEgo(SumoBackend):
    """At t = 1 s the ego disappears inside the SUMO step (after its pose was written), as when SUMO
    removes it (route end, teleport to nowhere)."""

    def step(self, t_s, pose, vx_mps, s_m):
        orig = B.push_ego
        if t_s >= 1.0:
            def push_then_remove(api, vid, *a):
                orig(api, vid, *a)
                api.vehicle.remove(vid)
            B.push_ego = push_then_remove
        try:
            return super().step(t_s, pose, vx_mps, s_m)
        finally:
            B.push_ego = orig


class RemovesEgoBetweenSteps(SumoBackend):
    def step(self, t_s, pose, vx_mps, s_m):
        if t_s >= 1.0 and EGO in self.api.vehicle.getIDList():
            self.api.vehicle.remove(EGO)
        return super().step(t_s, pose, vx_mps, s_m)


def test_ego_gone_before_the_pose_write_is_a_recorded_fault(net, tmp_path, monkeypatch):
    """moveToXY on a vehicle SUMO no longer knows raises inside the backend: the run still ends as a
    result (completed = false, reason, time) with its files."""
    _use_backend(monkeypatch, RemovesEgoBetweenSteps)
    run_to_dir(_sc(net), tmp_path, plot=False)
    saved, df = _saved(tmp_path)
    assert saved["completed"] is False and saved["end_reason"] == "sumo_fault"
    assert saved["failure_reason"].startswith("ego could not be moved: ") and "'ego'" in saved["failure_reason"]
    assert saved["failure_time_s"] == pytest.approx(1.0, abs=0.011)
    assert df.t_s.iloc[-1] == pytest.approx(saved["failure_time_s"])


@pytest.mark.slow
@pytest.mark.parametrize("api_name,subscriptions", [("libsumo", False), ("traci", True), ("traci", False)])
def test_ego_removed_by_sumo_ends_the_run_with_reason_and_time(net, tmp_path, monkeypatch, api_name, subscriptions):
    """Both ways of reading the step (direct calls, subscriptions) see the ego gone."""
    _use_backend(monkeypatch, RemovesEgo, api_name=api_name, subscriptions=subscriptions)
    summ = run_to_dir(_sc(net, on_sumo_fault="continue"), tmp_path, plot=False)
    saved, df = _saved(tmp_path)
    assert saved["completed"] is False and summ["completed"] is False and saved["end_reason"] == "sumo_fault"
    assert saved["failure_reason"] == "ego removed by SUMO"
    assert saved["failure_time_s"] == pytest.approx(1.0, abs=0.011)
    assert "ego removed by SUMO at t = 1.0" in saved["sumo_faults"]
    assert df.t_s.iloc[-1] == pytest.approx(saved["failure_time_s"])
    assert math.isnan(df.sumo_x_m.iloc[-1]) and df.sumo_x_m.iloc[-2] == df.sumo_x_m.iloc[-2]


class RaisesInStep(SumoBackend):
    def step(self, t_s, pose, vx_mps, s_m):
        if t_s >= 0.5:
            raise RuntimeError("simulated libsumo failure\nsecond line")
        return super().step(t_s, pose, vx_mps, s_m)


def test_sumo_exception_mid_run_is_a_recorded_fault_not_a_crash(net, tmp_path, monkeypatch):
    _use_backend(monkeypatch, RaisesInStep)
    run_to_dir(_sc(net), tmp_path, plot=False)
    saved, df = _saved(tmp_path)
    assert saved["completed"] is False
    assert saved["failure_reason"] == "SUMO error: simulated libsumo failure second line"
    assert saved["failure_time_s"] == pytest.approx(0.5, abs=0.011)
    assert len(df) > 40


class PoisonsPlant(SumoBackend):
    """At t = 1 s the plant's mass becomes NaN (a numerical failure inside the compiled kernel)."""

    def step(self, t_s, pose, vx_mps, s_m):
        if t_s >= 1.0:
            self.setup.plant[P.MASS_KG] = math.nan
        return super().step(t_s, pose, vx_mps, s_m)


def test_nan_in_the_plant_is_detected_within_one_control_step(net, tmp_path, monkeypatch):
    _use_backend(monkeypatch, PoisonsPlant)
    sc = _sc(net)
    run_to_dir(sc, tmp_path, plot=False)
    saved, df = _saved(tmp_path)
    assert saved["completed"] is False and saved["end_reason"] == "nonfinite_state"
    assert saved["failure_reason"] == "state not finite (numerical divergence)"
    t_poison = 1.0
    assert t_poison < saved["failure_time_s"] <= t_poison + sc.sumo_step_s + sc.resolved_dt_control_s + 1e-9
    assert df.t_s.iloc[-1] == pytest.approx(saved["failure_time_s"])
    assert df.iloc[:-1].e_y_m.notna().all()


@pytest.mark.slow
def test_absurd_gain_gives_nonfinite_command_as_a_result_via_cli(net, tmp_path):
    r = subprocess.run([sys.executable, "-m", "sumo_bridge.cli", "run", "--network", str(net), "--route",
                        "e0,e1,e2", "--duration", "2", "--traffic", "0", "--e-y0", "0.5", "--controller", "asmc-dob",
                        "--gain", "q=1e308",
                        "--no-plot", "--quiet", "--out", str(tmp_path)], env=_env(), cwd=REPO,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    assert "FAILED at t = 0.00 s" in r.stdout
    saved, df = _saved(tmp_path)
    assert saved["completed"] is False and saved["end_reason"] == "nonfinite_command"
    assert saved["failure_reason"] == "controller output not finite"
    assert saved["failure_time_s"] == pytest.approx(0.0, abs=0.011)
    assert len(df) >= 1


class Blocker(SumoBackend):
    """A stopped car 60 m ahead of the ego on its lane; the ego ignores SUMO's car-following cap."""

    def _add_traffic(self, setup, edges):
        self.api.vehicle.add("blocker", ROUTE, typeID=BG_TYPE, depart="now", departPos="70",
                             departSpeed="0", departLane="0")
        self.api.vehicle.setSpeed("blocker", 0.0)
        self.api.vehicle.setSpeedMode("blocker", 0)

    def step(self, t_s, pose, vx_mps, s_m):
        return dataclasses.replace(super().step(t_s, pose, vx_mps, s_m), v_cap_mps=math.inf)


@pytest.mark.parametrize("mode", ["stop", "continue"])
def test_collision_with_traffic_recorded_and_run_stops_or_continues(net, tmp_path, monkeypatch, mode):
    _use_backend(monkeypatch, Blocker)
    sc = _sc(net, duration_s=5.0, on_sumo_fault=mode)
    run_to_dir(sc, tmp_path, plot=False)
    saved, df = _saved(tmp_path)
    assert saved["collisions"] >= 1
    assert "collision with traffic at t = " in saved["sumo_faults"]
    t_col = float(saved["sumo_faults"].split("collision with traffic at t = ")[1].split(" ")[0])
    assert 1.0 < t_col < 5.0  # 60 m at about 20 m/s
    if mode == "stop":
        assert saved["completed"] is False and saved["failure_reason"] == "collision with traffic"
        assert saved["end_reason"] == "collision"
        assert saved["failure_time_s"] == pytest.approx(t_col, abs=0.006)
        assert df.t_s.iloc[-1] == pytest.approx(t_col, abs=0.006)
    else:
        assert saved["completed"] is True and saved["failure_reason"] == "" and saved["end_reason"] == "duration"
        assert df.t_s.iloc[-1] == pytest.approx(5.0)


class DriftingPose(SumoBackend):
    """From t = 1 s the pose written into SUMO is 5 cm off the model's (as a broken moveToXY would be)."""

    def step(self, t_s, pose, vx_mps, s_m):
        orig = B.push_ego
        if t_s >= 1.0:
            B.push_ego = lambda api, vid, x, y, psi, *a: orig(api, vid, x + 0.05, y, psi, *a)
        try:
            return super().step(t_s, pose, vx_mps, s_m)
        finally:
            B.push_ego = orig


def test_sumo_pose_drift_over_1cm_detected_and_recorded(net, tmp_path, monkeypatch):
    _use_backend(monkeypatch, DriftingPose)
    run_to_dir(_sc(net, duration_s=2.0), tmp_path, plot=False)
    saved, df = _saved(tmp_path)
    assert saved["completed"] is True  # drift is recorded, it does not end the run
    assert saved["max_sumo_drift_m"] == pytest.approx(0.05, abs=0.005)
    assert saved["n_drift_over_1cm"] == pytest.approx(100, abs=2)
    assert "SUMO pose drifted 0.05 m from the model's at t = 1.0" in saved["sumo_faults"]
    d = df.sumo_drift_m
    assert (d[df.t_s < 0.995].dropna() < 0.01).all() and (d[df.t_s > 1.005] > 0.04).all()


def _start_on(net, bad: Path):
    script = textwrap.dedent(f"""
        import dataclasses, sys
        from pathlib import Path
        from sumo_bridge.errors import UserError
        from sumo_bridge.runner import prepare
        from sumo_bridge.sim.loop import run_episode
        from sumo_bridge.sumo.backend import SumoBackend
        from sumo_bridge.sim.scenario import Scenario
        setup = prepare(Scenario(network={str(net)!r}, route="e0,e1,e2", duration_s=1.0, traffic=0))
        setup = dataclasses.replace(setup, road=dataclasses.replace(setup.road, net_file=Path({str(bad)!r})))
        try:
            run_episode(setup, SumoBackend())
        except UserError as exc:
            print("USERERROR", exc)
            sys.exit(2)
    """)
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-c", script], env=_env(), cwd=REPO, capture_output=True, text=True,
                       timeout=60)
    return r, time.monotonic() - t0


@pytest.mark.slow
def test_sumo_failing_to_start_is_a_clear_error_not_a_hang(net, tmp_path):
    """A network that passed the checks but is truncated by the time SUMO reads it."""
    bad = tmp_path / "truncated.net.xml"
    data = Path(net).read_bytes()
    bad.write_bytes(data[: len(data) // 3])
    r, wall = _start_on(net, bad)
    assert wall < 60
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert "Traceback" not in r.stderr
    assert f"USERERROR SUMO failed to start on {bad}" in r.stdout


def test_libsumo_on_a_garbled_network_dies_quickly_rather_than_hangs(net, tmp_path):
    """Known libsumo behaviour (SUMO 1.28): a file cut inside its first tag makes libsumo.start crash the
    process (SIGSEGV) instead of raising. The CLI never gets there (sumolib rejects the file first, see
    test_bad_input); this pins down that it is at least no hang."""
    bad = tmp_path / "garbled.net.xml"
    bad.write_text("<net><edge id='x'")
    r, wall = _start_on(net, bad)
    assert wall < 60 and r.returncode != 0
    assert r.returncode in (2, -signal.SIGSEGV), (r.returncode, r.stdout, r.stderr)


# ---------------------------------------------------------------------------------------- determinism
@pytest.mark.slow
def test_paper_track_with_traffic_is_byte_identical_across_runs(tmp_path):
    # seed 1: a car within SUMO's leader search from the start (on the paper track's short curved edges that
    # search reaches only a few edges ahead: README, Traffic), so the traffic is there and seen
    sc = Scenario(network="paper_track", duration_s=10.0, traffic=40, seed=1)
    run_to_dir(sc, tmp_path / "a", plot=False)
    run_to_dir(sc, tmp_path / "b", plot=False)
    a = (tmp_path / "a" / "timeseries.csv").read_bytes()
    assert a == (tmp_path / "b" / "timeseries.csv").read_bytes()
    assert (tmp_path / "a" / "scenario.json").read_bytes() == (tmp_path / "b" / "scenario.json").read_bytes()
    df = pd.read_csv(tmp_path / "a" / "timeseries.csv")
    assert len(df) == 1001 and df.gap_front_m.notna().any()  # traffic was there and seen
