"""Issue 16: your own SUMO scenario (demand files, .sumocfg), from/to routing, completion at the route's
end, safety measures and the GUI, against real SUMO on tiny networks built here."""

import json
import math

import pandas as pd
import pytest

from netgen import straight_net
from sumo_bridge.runner import run_to_dir
from sumo_bridge.sim.scenario import Scenario


@pytest.fixture(scope="module")
def short_road(tmp_path_factory):
    return straight_net(tmp_path_factory.mktemp("short"), length_m=400.0, n_edges=2)


def test_driving_to_the_end_of_an_open_route_completes_the_run(short_road, tmp_path):
    sc = Scenario(network=str(short_road), route="e0,e1", duration_s=60.0, traffic=0)
    summ = run_to_dir(sc, tmp_path, plot=False)
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["completed"] is True and saved["end_reason"] == "route_end" and saved["failure_reason"] == ""
    assert saved["failure_time_s"] is None  # NaN: nothing failed
    # it stopped at the route's end (1 m short of the path's end), well before the 60 s duration
    df = pd.read_csv(tmp_path / "timeseries.csv")
    assert df.s_m.iloc[-1] == pytest.approx(summ["route_length_m"] - 1.0, abs=0.5)
    assert summ["t_end_s"] < 30.0 and summ["sumo_coupled"]


def test_leaving_the_road_is_still_a_failure(short_road, tmp_path):
    # 2 m lateral offset on a 3.5 m lane: beyond the half width (1.75 m) at once
    sc = Scenario(network=str(short_road), route="e0,e1", duration_s=10.0, traffic=0, e_y0_m=2.0)
    summ = run_to_dir(sc, tmp_path, plot=False)
    assert summ["completed"] is False and summ["end_reason"] == "left_road"
    assert math.isfinite(summ["failure_time_s"])


def write_truck_scenario(folder, net):
    """A .sumocfg in ``folder`` with its own net (``net``, copied in), a vType file of a truck and a route
    file with a flow of those trucks entering on e0 every 8 s at up to 12 m/s; SUMO writes its summary
    output (vehicles running per step) to summary.xml. Paths inside are relative, as users write them."""
    import shutil

    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(net, folder / "road.net.xml")
    (folder / "types.add.xml").write_text(
        '<additional>\n  <vType id="truck" vClass="truck" length="12" maxSpeed="12" accel="1.0" decel="4.0" '
        'sigma="0"/>\n</additional>\n')
    (folder / "demand").mkdir(exist_ok=True)
    (folder / "demand" / "trucks.rou.xml").write_text(
        '<routes>\n  <route id="r_trucks" edges="e0 e1 e2"/>\n'
        '  <flow id="trucks" type="truck" route="r_trucks" begin="0" end="200" period="8" departSpeed="max"/>\n'
        '</routes>\n')
    (folder / "scenario.sumocfg").write_text(
        '<configuration>\n  <input>\n    <net-file value="road.net.xml"/>\n'
        '    <route-files value="demand/trucks.rou.xml"/>\n    <additional-files value="types.add.xml"/>\n'
        '  </input>\n  <output>\n    <summary-output value="summary.xml"/>\n'
        '    <summary-output.period value="-1"/>\n  </output>\n'
        '  <time>\n    <begin value="0"/>\n    <end value="30"/>\n  </time>\n</configuration>\n')
    return folder / "scenario.sumocfg"


@pytest.fixture(scope="module")
def truck_cfg(tmp_path_factory):
    # lead-in e0 (300 m) where the trucks enter, then e1, e2 (the ego's route: 1200 m)
    net = straight_net(tmp_path_factory.mktemp("trucknet"), length_m=1500.0, n_edges=5)
    return write_truck_scenario(tmp_path_factory.mktemp("trucks"), net)


def _summary_running(path):
    """SUMO's own count of running vehicles per step, from its summary output: {step begin time: count}."""
    import xml.etree.ElementTree as ET

    return {round(float(e.get("time")), 3): int(e.get("running")) for e in ET.parse(path).getroot().iter("step")}


def test_sumocfg_ego_drives_among_the_flow_of_trucks(truck_cfg, tmp_path):
    from sumo_bridge.runner import prepare
    from sumo_bridge.sim.loop import run_episode
    from sumo_bridge.sim.results import Col
    from sumo_bridge.sim.scenario import scenario_from_mapping
    from sumo_bridge.sumo.backend import SumoBackend

    sc = scenario_from_mapping({"sumocfg": str(truck_cfg), "route": "e1,e2,e3,e4", "ego_depart_s": 40.0,
                                "duration_s": 25.0})
    assert sc.traffic == 0  # the demand is the traffic: no synthetic vehicles unless asked
    from sumo_bridge.sumo.outputs import plan_outputs

    be = SumoBackend("libsumo")
    be.outputs = plan_outputs(truck_cfg, tmp_path)  # the run's folder (the runner's run_backend does this)
    rows, summ = run_episode(prepare(sc), be)
    assert summ.completed and summ.sumo_coupled and summ.collisions == 0
    # the ego entered at 40 s (the configuration's end, 30 s, did not cut the run short) ...
    assert be.t0 == pytest.approx(40.0 + sc.sumo_step_s)
    # ... behind the trucks of the flow (12 m/s, the ego's profile 20 m/s): it followed them
    assert be.leader_ids and all(lid.startswith("trucks.") for lid in be.leader_ids), be.leader_ids
    assert (rows[1:, Col.V_CAP_MPS] < 19.0).any()
    assert math.isfinite(summ.min_ttc_s) and summ.min_leader_gap_m > 0.0
    # the vehicle count is SUMO's own (its summary output, written for the step that begins dt earlier)
    running = _summary_running(tmp_path / "summary.xml")
    t_abs = rows[1:, Col.SUMO_TIME_S] + be.t0
    counts = rows[1:, Col.N_VEHICLES]
    got = [running[round(t - sc.sumo_step_s, 3)] for t in t_abs]
    assert list(counts) == got and max(got) >= 6


@pytest.mark.slow
def test_sumocfg_run_from_the_command_line_libsumo_and_traci_identical(truck_cfg, tmp_path):
    import subprocess
    import sys

    args = [sys.executable, "-m", "sumo_bridge.cli", "run", "--sumocfg", str(truck_cfg), "--route", "e1,e2,e3,e4",
            "--ego-depart", "40", "--duration", "10", "--no-plot", "--quiet"]
    for backend in ("libsumo", "traci"):
        r = subprocess.run(args + ["--backend", backend, "--out", str(tmp_path / backend)], capture_output=True,
                           text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        assert "completed" in r.stdout
    a = (tmp_path / "libsumo" / "timeseries.csv").read_bytes()
    assert a == (tmp_path / "traci" / "timeseries.csv").read_bytes()
    df = pd.read_csv(tmp_path / "libsumo" / "timeseries.csv")
    assert df.n_vehicles.iloc[1:].min() >= 2 and df.leader_gap_m.notna().any()
    saved = json.loads((tmp_path / "libsumo" / "scenario.json").read_text())
    assert saved["traffic"] == 0 and saved["sumocfg"] == str(truck_cfg) and saved["ego_depart_s"] == 40.0


def test_synthetic_traffic_on_top_of_the_demand_when_asked(truck_cfg, tmp_path):
    sc_mapping = {"sumocfg": str(truck_cfg), "route": "e1,e2,e3,e4", "ego_depart_s": 40.0, "duration_s": 2.0}
    from sumo_bridge.sim.scenario import scenario_from_mapping

    base = run_to_dir(scenario_from_mapping(sc_mapping), tmp_path / "a", plot=False)
    more = run_to_dir(scenario_from_mapping({**sc_mapping, "traffic": 4}), tmp_path / "b", plot=False)
    n0 = pd.read_csv(tmp_path / "a" / "timeseries.csv").n_vehicles.iloc[1]
    n1 = pd.read_csv(tmp_path / "b" / "timeseries.csv").n_vehicles.iloc[1]
    assert base["completed"] and more["completed"] and n1 == n0 + 4


@pytest.mark.parametrize("name, option", [("scenario.sumocfg", "--sumocfg"), ("demand/trucks.rou.xml", "--routes"),
                                          ("types.add.xml", "--additional")])
def test_a_scenario_or_demand_file_given_as_network_names_the_right_option(truck_cfg, name, option, tmp_path):
    import subprocess
    import sys

    # the input error must come first, whatever the output folder holds: run where a finished run already sits
    # (the README's own `lateral-study run` leaves one in ./lateral-study-out/run)
    (tmp_path / "lateral-study-out" / "run").mkdir(parents=True)
    (tmp_path / "lateral-study-out" / "run" / "summary.json").write_text("{}")
    r = subprocess.run([sys.executable, "-m", "sumo_bridge.cli", "run", "--network", str(truck_cfg.parent / name),
                        "--no-plot", "--quiet"], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert r.returncode == 2 and r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and option in lines[0], r.stderr
    assert "no edges" not in lines[0]


def test_min_ttc_behind_a_braking_leader_matches_sumos_ssm_device(tmp_path):
    """A leader stops for 5 s ahead of the ego; the SSM device (enabled in the .sumocfg, which SUMO reads
    too) logs the ego's minimum TTC, which must be the run's min_ttc_s (SSM rounds to 0.01 s)."""
    import shutil
    import xml.etree.ElementTree as ET

    net = straight_net(tmp_path / "net", length_m=1500.0, n_edges=5)
    shutil.copy(net, tmp_path / "road.net.xml")
    (tmp_path / "lead.rou.xml").write_text(
        '<routes>\n  <vehicle id="lead" depart="0" departPos="120" departSpeed="max">\n'
        '    <route edges="e1 e2 e3 e4"/>\n    <stop lane="e2_0" endPos="250" duration="5"/>\n  </vehicle>\n</routes>\n')
    (tmp_path / "s.sumocfg").write_text(
        '<configuration>\n  <input><net-file value="road.net.xml"/><route-files value="lead.rou.xml"/></input>\n'
        '  <device.ssm.explicit value="ego"/>\n  <device.ssm.measures value="TTC"/>\n'
        '  <device.ssm.thresholds value="30"/>\n  <device.ssm.file value="ssm.xml"/>\n</configuration>\n')
    sc = Scenario(sumocfg=str(tmp_path / "s.sumocfg"), route="e1,e2,e3,e4", duration_s=30.0, traffic=0)
    summ = run_to_dir(sc, tmp_path / "out", plot=False)
    assert summ["completed"] and summ["collisions"] == 0
    df = pd.read_csv(tmp_path / "out" / "timeseries.csv")
    assert summ["min_ttc_s"] == pytest.approx(df.ttc_s.min()) and summ["min_ttc_s"] < 3.0
    assert summ["min_leader_gap_m"] == pytest.approx(df.leader_gap_m.min())
    assert df.vx_mps.min() < 10.0  # the ego braked behind it (from 20 m/s)
    assert not (tmp_path / "ssm.xml").exists()  # the configuration's output goes into the run's folder
    ssm = [m for c in ET.parse(tmp_path / "out" / "ssm.xml").getroot().iter("conflict") if c.get("foe") == "lead"
           for m in c.iter("minTTC")]
    assert ssm, "SSM logged no conflict with the leader"
    ssm_min = min(float(m.get("value")) for m in ssm)
    assert abs(ssm_min - summ["min_ttc_s"]) <= 0.006


@pytest.mark.slow
def test_from_to_route_is_sumos_route_on_a_real_network():
    """--route FROM..TO on the A10 interchange (OpenStreetMap): the route is the one libsumo's router
    (simulation.findRoute, a passenger car) finds, for the catalogue's exit and for pairs of fringe edges."""
    import libsumo

    from sumo_bridge.sumo.network import read_net, resolve_network
    from sumo_bridge.sumo.road import resolve_route

    entry = resolve_network("a10kw")
    net = read_net(entry.net_file)
    exit_route = entry.routes["exit"].edges
    sources = sorted(e.getID() for e in net.getEdges() if not e.getIncoming() and e.allows("passenger"))
    sinks = sorted(e.getID() for e in net.getEdges() if not e.getOutgoing() and e.allows("passenger"))
    libsumo.start(["sumo", "-n", str(entry.net_file), "--no-step-log", "true", "--no-warnings", "true"])
    try:
        def sumo_route(a, b):
            return tuple(libsumo.simulation.findRoute(a, b, vType="DEFAULT_VEHTYPE").edges)

        pairs = [(exit_route[0], exit_route[-1])]
        for a in sources:
            b = next((b for b in sinks if b != a and len(sumo_route(a, b)) >= 6), None)
            if b is not None:
                pairs.append((a, b))
            if len(pairs) == 4:
                break
        assert len(pairs) == 4
        for a, b in pairs:
            want = sumo_route(a, b)
            got = resolve_route(entry, f"{a}..{b}", net)
            assert got.edges == want, (a, b)
            assert "duarouter" in got.note
        # a via edge: the route passes through it, and is libsumo's route to it then on from it
        a, b = pairs[1]
        via = sumo_route(a, b)[len(sumo_route(a, b)) // 2]
        got = resolve_route(entry, f"{a}..{via}..{b}", net).edges
        assert got == sumo_route(a, via) + sumo_route(via, b)[1:]
    finally:
        libsumo.close()
    assert resolve_route(entry, f"{exit_route[0]}..{exit_route[-1]}", net).edges == exit_route


@pytest.mark.parametrize("route, needle", [("nope..38234312", "no edge 'nope'"), ("38234312..264308375", "no route"),
                                           ("a..", "expected FROM..TO")])
def test_from_to_route_errors_are_one_line(route, needle):
    from sumo_bridge.errors import UserError
    from sumo_bridge.sumo.network import resolve_network
    from sumo_bridge.sumo.road import resolve_route

    with pytest.raises(UserError, match=needle):
        resolve_route(resolve_network("a10kw"), route)


@pytest.mark.slow
def test_shipped_example_scenario_runs_the_ego_in_its_demand():
    """networks/a10kw_exit: the README's "bring your own scenario" example, by catalogue name."""
    from sumo_bridge.runner import prepare
    from sumo_bridge.sim.loop import run_episode
    from sumo_bridge.sim.results import Col
    from sumo_bridge.sim.scenario import scenario_from_mapping
    from sumo_bridge.sumo.backend import SumoBackend

    sc = scenario_from_mapping({"sumocfg": "a10kw_exit", "ego_depart_s": 120.0, "duration_s": 8.0})
    setup = prepare(sc)
    assert setup.road.route_files and setup.road.additional_files and setup.route_edges[0] == "264306385"
    be = SumoBackend("libsumo")
    rows, summ = run_episode(setup, be)
    assert summ.completed and summ.sumo_coupled and summ.collisions == 0
    assert rows[1:, Col.N_VEHICLES].min() >= 30  # the demand has filled the road by 120 s
    assert be.leader_ids and all(lid.startswith(("car", "truck")) for lid in be.leader_ids)
    assert summ.min_leader_gap_m > 0.0


def test_gui_without_a_display_fails_at_once_with_one_line(tmp_path):
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = subprocess.run([sys.executable, "-m", "sumo_bridge.cli", "run", "--gui", "--out", str(tmp_path / "g")],
                       capture_output=True, text=True, timeout=60, env=env)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "needs a display" in lines[0], r.stderr
    # at once: before the run is set up (no output folder, nothing printed: no compile note, no SUMO); not
    # a wall-clock bound, which a loaded machine breaks (3.4 s at load 2.4 against a 2 s bound)
    assert r.stdout == "" and not (tmp_path / "g").exists()


def test_an_ego_departure_before_the_configurations_begin_is_one_error_line(truck_cfg, tmp_path):
    import subprocess
    import sys

    late = truck_cfg.parent / "late.sumocfg"
    late.write_text(truck_cfg.read_text().replace('<begin value="0"/>', '<begin value="20"/>'))
    r = subprocess.run([sys.executable, "-m", "sumo_bridge.cli", "run", "--sumocfg", str(late), "--route", "e1,e2",
                        "--ego-depart", "10", "--no-plot", "--quiet", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "before the simulation's begin" in lines[0] and "20 s" in lines[0], r.stderr
