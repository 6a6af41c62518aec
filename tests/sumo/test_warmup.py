"""The warm-up before the ego departs (issue 25): at the configuration's own step, handed over to the run as
SUMO's saved state (the same vehicles, the same signal phases), cached by content (a second run loads it
and drives the same run, byte for byte), and stopped by Ctrl-C within 2 s with its files. Real SUMO."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from netgen import cross_net
from sumo_bridge import runner
from sumo_bridge.sim.loop import run_episode
from sumo_bridge.sim.results import write_timeseries
from sumo_bridge.sim.scenario import Scenario
from sumo_bridge.sumo.session import sumo_command
from sumo_bridge.sumo.warmup import Warmup, _with_step, config_step_s

PHASES = [(20, "rrGG"), (3, "rryy"), (20, "GGrr"), (3, "yyrr")]


@pytest.fixture(scope="module")
def scenario_dir(tmp_path_factory):
    """A signalised crossing with flows on both roads and a .sumocfg at a 0.5 s step."""
    d = tmp_path_factory.mktemp("warm")
    net = cross_net(d, phases=PHASES)
    (d / "flows.rou.xml").write_text(
        '<routes><flow id="we" begin="0" end="5000" vehsPerHour="900" departSpeed="max"><route edges="WJ JE"/>'
        '</flow><flow id="ns" begin="0" end="5000" vehsPerHour="600" departSpeed="max"><route edges="NJ JS"/>'
        "</flow></routes>")
    (d / "cross.sumocfg").write_text(
        f'<configuration><input><net-file value="{net.name}"/><route-files value="flows.rou.xml"/></input>'
        '<time><begin value="0"/><step-length value="0.5"/></time>'
        '<output><tripinfo-output value="trips.xml"/></output></configuration>')
    return d


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("LATERAL_STUDY_CACHE_DIR", str(tmp_path / "cache"))  # (looked up per value)
    return tmp_path / "cache"


def test_the_configuration_step_is_its_step_length(scenario_dir):
    assert config_step_s(scenario_dir / "cross.sumocfg") == 0.5
    assert config_step_s(None) == 1.0


@pytest.mark.slow
def test_the_saved_state_hands_over_the_same_vehicles_and_signals(scenario_dir, cache):
    """The warm-up at 0.5 s to 100 s (the grid point before the 100.3 s departure), loaded into a 0.01 s
    SUMO: the vehicles, their lanes and speeds and the signal's phase are those of SUMO itself at 100 s; the
    rest, to 100.3 s, runs at 0.01 s; the configuration's outputs of the warm-up are not written."""
    import libsumo

    cfg = scenario_dir / "cross.sumocfg"
    cmd = sumo_command(scenario_dir / "cross.net.xml", 0.01, 0, extra=["-c", str(cfg), "--end", "400"])
    w = Warmup(cmd, 0.0, 100.3, 0.01, config_step_s(cfg), cfg)
    assert w.uses_state and w.handover_s == 100.0
    opts = w.load_options()
    assert opts[0] == "--load-state" and Path(opts[1]).is_file() and opts[2:] == ["--begin", "100.0"]
    assert not (scenario_dir / "trips.xml").exists()  # the warm-up's tripinfo went elsewhere

    def view(api):
        ids = sorted(api.vehicle.getIDList())
        return (ids, [api.vehicle.getLaneID(v) for v in ids],
                np.array([(api.vehicle.getLanePosition(v), api.vehicle.getSpeed(v)) for v in ids]),
                api.trafficlight.getRedYellowGreenState("J"), api.trafficlight.getNextSwitch("J"))

    libsumo.start(_with_step(cmd, 0.5) + ["--tripinfo-output", str(cache / "direct-trips.xml")])
    try:
        libsumo.simulationStep(100.0)
        direct = view(libsumo)
    finally:
        libsumo.close()
    libsumo.start(cmd + opts)
    try:
        assert libsumo.simulation.getTime() == pytest.approx(100.0) and libsumo.simulation.getDeltaT() == 0.01
        got = view(libsumo)
        assert got[0] == direct[0] and got[1] == direct[1] and len(direct[0]) > 10
        np.testing.assert_allclose(got[2], direct[2], atol=1e-7)  # the state's 8 digits
        assert got[3:] == direct[3:]
        w.finish(libsumo)
        assert libsumo.simulation.getTime() == pytest.approx(100.3)
    finally:
        libsumo.close()


@pytest.mark.slow
def test_a_second_run_takes_the_cached_state_and_drives_the_same_run(scenario_dir, cache, tmp_path):
    sc = Scenario(sumocfg=str(scenario_dir / "cross.sumocfg"), route="WJ,JE", ego_depart_s=120.0, duration_s=15.0)
    seen = []
    out = []
    for k in range(2):
        be = runner.attach_warmup(runner.make_backend("libsumo"), None, lambda *a: seen.append(a))
        rows, s = run_episode(runner.prepare(sc), be)
        assert s.completed
        out.append(tmp_path / f"ts{k}.csv")
        write_timeseries(out[-1], rows)
        assert be.warmup.report["mode"] == ("state" if k == 0 else "cached")
    assert [a[4] for a in seen if a[4] in ("done", "cached")] == ["done", "cached"]
    assert out[0].read_bytes() == out[1].read_bytes()
    assert len(list(cache.glob("warmup/*.xml.gz"))) == 1


@pytest.mark.slow
def test_ctrl_c_during_a_long_warm_up_stops_within_2_s_with_a_summary(scenario_dir, tmp_path):
    """A warm-up at the run's 0.01 s step to 20000 s (an hour and more of SUMO): Ctrl-C once it runs ends the
    process within 2 s, exit code 130, with the summary (interrupted, in the warm-up) and the time series."""
    import json

    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "sumo_bridge.cli", "run", "--sumocfg", str(scenario_dir / "cross.sumocfg"),
           "--route", "WJ,JE", "--ego-depart", "20000", "--warmup-step", "0.01", "--duration", "5",
           "--out", str(out), "--no-plot"]
    p = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                         env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        line = ""
        deadline = time.monotonic() + 600.0  # a cold kernel cache compiles first
        while "warm-up:" not in line and time.monotonic() < deadline:
            line = p.stderr.readline()
            if not line and p.poll() is not None:
                break
        assert "warm-up:" in line, line
        time.sleep(1.0)
        t0 = time.monotonic()
        p.send_signal(signal.SIGINT)
        rc = p.wait(timeout=30)
        waited = time.monotonic() - t0
    finally:
        if p.poll() is None:
            p.kill()
    assert rc == 130 and waited < 2.0, (rc, waited)
    summ = json.loads((out / "summary.json").read_text())
    assert summ["completed"] is False and summ["end_reason"] == "interrupted"
    assert "warm-up" in summ["failure_reason"]
    ts = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1, ndmin=2)
    assert ts.shape[0] == 1
