"""SUMO's own outputs per run (issue 27): the outputs a user's .sumocfg names are written into the run's
folder under the user's names, with periods a user reads; the ego is in tripinfo whatever ended its run;
every overridden option is a note; SUMO's warnings go to sumo.log."""

from __future__ import annotations

import json
import re
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from netgen import straight_net
from sumo_bridge.sumo.outputs import OUTPUT_FILE_OPTIONS, PERIOD_DEFAULTS, count_warnings, plan_outputs

OUTPUTS_XML = ('<tripinfo-output value="out/trips.xml"/>\n    <summary-output value="summary.xml"/>\n'
               '    <fcd-output value="{abs_fcd}"/>\n')


def write_scenario(folder: Path, net: Path, outputs: str, extra: str = "", additional: str = "") -> Path:
    """A .sumocfg with its own copy of ``net``, a flow of cars on e0..e2 and the given output options."""
    import shutil

    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(net, folder / "road.net.xml")
    (folder / "cars.rou.xml").write_text(
        '<routes>\n  <route id="r" edges="e0 e1 e2"/>\n'
        '  <flow id="cars" route="r" begin="0" end="300" period="4" departSpeed="max"/>\n</routes>\n')
    add = f'<additional-files value="{additional}"/>' if additional else ""
    (folder / "s.sumocfg").write_text(
        '<configuration>\n  <input><net-file value="road.net.xml"/><route-files value="cars.rou.xml"/>'
        f'{add}</input>\n  <output>\n    {outputs}  </output>\n{extra}</configuration>\n')
    return folder / "s.sumocfg"


@pytest.fixture(scope="module")
def net(tmp_path_factory):
    return straight_net(tmp_path_factory.mktemp("outnet"), length_m=1500.0, n_edges=5)


def test_the_output_options_are_every_file_output_of_the_installed_sumo(tmp_path):
    """The list of options that name a file SUMO writes is SUMO's own (its --save-template, the FILE options
    of the output and report sections and the devices' output files)."""
    import sumolib

    tpl = tmp_path / "t.xml"
    subprocess.run([sumolib.checkBinary("sumo"), "--save-template", str(tpl)], check=True, capture_output=True)
    text = tpl.read_text()
    found = {}
    section = ""
    for line in text.splitlines():
        m = re.match(r"\s{4}<([\w.-]+)>\s*$", line)
        if m:
            section = m.group(1)
            continue
        m = re.match(r'\s*<([\w.-]+) value="[^"]*"(?: synonymes="([^"]*)")?.*type="(\w+)"', line)
        if not m:
            continue
        name, syn, kind = m.groups()
        is_output = (kind == "FILE" and section in ("output", "report", "routing", "taxi_device")
                     and "input-file" not in name and name not in ("save-state.prefix", "astar.all-distances",
                                                                   "astar.landmark-distances"))
        if is_output or (name.startswith("device.") and name.endswith(".file")):
            found[name] = tuple(syn.split()) if syn else ()
    found.pop("error-log")  # the run's sumo.log
    assert found == OUTPUT_FILE_OPTIONS


def test_plan_moves_outputs_into_the_run_folder_with_the_users_names(tmp_path):
    cfg = tmp_path / "cfg" / "s.sumocfg"
    cfg.parent.mkdir()
    cfg.write_text('<configuration><output><tripinfo value="out/t.xml"/><summary-output value="/abs/s.xml"/>'
                   '<fcd-output value="../up/f.xml"/><device.fcd.period value="0.5"/>'
                   '<queue-output value="NUL"/></output></configuration>')
    run = tmp_path / "run"
    plan = plan_outputs(cfg, run)
    got = dict(plan.files)
    assert got == {"tripinfo-output": run / "out" / "t.xml", "summary-output": run / "s.xml",
                   "fcd-output": run / "f.xml"}  # a synonym read, absolute and climbing paths by name, NUL off
    args = list(plan.args)
    assert args[args.index("--summary-output.period") + 1] == PERIOD_DEFAULTS["summary-output"][1]
    assert "--device.fcd.period" not in args  # the configuration's own period stays
    # SUMO writes its log beside sumo.log until the run has started (outputs.settle_log), so a start that
    # fails leaves an earlier run's sumo.log as it was
    assert args[args.index("--error-log") + 1] == str(run / "sumo.log.partial") and plan.log == run / "sumo.log"
    assert plan.tripinfo == run / "out" / "t.xml" and len(plan.notes) == 3


@pytest.mark.slow
def test_a_sumocfg_runs_outputs_go_to_its_folder_with_the_ego_in_tripinfo(net, tmp_path):
    from sumo_bridge.runner import run_to_dir
    from sumo_bridge.sim.scenario import scenario_from_mapping

    fcd_abs = tmp_path / "elsewhere" / "fcd.xml"
    extra = ('  <time><step-length value="1"/><end value="30"/></time>\n'
             '  <random_number><seed value="42"/></random_number>\n'
             '  <report><no-warnings value="false"/></report>\n')
    cfg = write_scenario(tmp_path / "cfg", net, OUTPUTS_XML.format(abs_fcd=fcd_abs), extra)
    sc = scenario_from_mapping({"sumocfg": str(cfg), "route": "e1,e2", "ego_depart_s": 40.0, "duration_s": 6.0})
    notes = []
    summ = run_to_dir(sc, tmp_path / "run", plot=False, note=notes.append)
    run = tmp_path / "run"
    assert summ["completed"]
    for f in ("out/trips.xml", "summary.xml", "fcd.xml", "sumo.log"):
        assert (run / f).is_file(), f
    assert not (cfg.parent / "summary.xml").exists() and not (cfg.parent / "out").exists() and not fcd_abs.exists()
    # the ego's arrival at the run's end, with the reason beside it
    trips = (run / "out" / "trips.xml").read_text()
    ego = ET.fromstring(trips).find("tripinfo[@id='ego']")
    assert ego is not None and float(ego.get("arrival")) == pytest.approx(40.0 + 0.01 + 6.0, abs=0.02)
    assert "lateral-study: the ego's run ended at t = 6.00 s" in trips and ": duration;" in trips
    # periods: the summary once a second, fcd ten times a second (SUMO's default: every 0.01 s step)
    steps = ET.parse(run / "summary.xml").getroot().findall("step")
    # SUMO times 40..46 s at 1 s: the run's SUMO starts from the warm-up's saved state at the ego's depart
    # (sumo/warmup.py), and the warm-up's own outputs are not kept
    assert 7 <= len(steps) <= 8 and float(steps[0].get("time")) == pytest.approx(40.0)
    fcd_times = [float(t.get("time")) for t in ET.parse(run / "fcd.xml").getroot().iter("timestep")]
    assert fcd_times[1] - fcd_times[0] == pytest.approx(0.1)
    # every overridden option is one note, and the moved outputs
    text = "\n".join(notes)
    for needle in ("step-length 1 in s.sumocfg is overridden: the run uses 0.01", "seed 42", "end 30",
                   "no-warnings false", "tripinfo-output: written to", "summary-output: written to",
                   "fcd-output: written to"):
        assert needle in text, needle
    assert summ["sumo_notes"] == notes
    from sumo_bridge.sumo.outputs import scenario_notes

    assert scenario_notes(sc, run.resolve()) == notes  # what `run` and `batch` print before starting
    assert summ["sumo_warnings"] == count_warnings(run / "sumo.log")
    scen = json.loads((run / "scenario.json").read_text())
    assert scen["network"] == str(cfg.parent / "road.net.xml") == scen["network_file"]
    assert scen["route_edges"] == summ["route_edges"] == ["e1", "e2"]


@pytest.mark.slow
def test_the_ego_is_in_tripinfo_when_its_run_fails(net, tmp_path):
    from sumo_bridge.runner import run_to_dir
    from sumo_bridge.sim.scenario import scenario_from_mapping

    cfg = write_scenario(tmp_path / "cfg", net, '<tripinfo-output value="trips.xml"/>\n')
    sc = scenario_from_mapping({"sumocfg": str(cfg), "route": "e1,e2", "ego_depart_s": 10.0, "duration_s": 6.0,
                                "e_y0_m": 1.9})
    summ = run_to_dir(sc, tmp_path / "run", plot=False)
    assert summ["end_reason"] == "left_road"
    trips = (tmp_path / "run" / "trips.xml").read_text()
    ego = ET.fromstring(trips).find("tripinfo[@id='ego']")
    assert ego is not None and ego.get("vaporized") == "traci"
    assert "left_road (left the road" in trips


def test_outputs_of_additional_files_are_named_in_a_note(net, tmp_path):
    from sumo_bridge.sumo.outputs import additional_output_notes

    add = tmp_path / "det.add.xml"
    add.write_text('<additional><edgeData id="ed" file="edges.xml" freq="60"/>'
                   '<inductionLoop id="l" lane="e1_0" pos="10" period="60" file="NUL"/></additional>')
    (line,) = additional_output_notes([add])
    assert "<edgeData id='ed'> in det.add.xml writes edges.xml" in line and "every run overwrites it" in line


def test_count_warnings(tmp_path):
    log = tmp_path / "sumo.log"
    log.write_text("Warning: a\nWarning: b\nError: c\n")
    assert count_warnings(log) == 2 and count_warnings(tmp_path / "none.log") == 0


def test_a_demand_vehicle_with_the_egos_id_is_one_clear_error(net, tmp_path):
    from sumo_bridge.errors import UserError
    from sumo_bridge.sim.scenario import scenario_from_mapping
    from sumo_bridge.sumo.demand import scenario_files

    cfg = write_scenario(tmp_path / "cfg", net, "")
    (cfg.parent / "cars.rou.xml").write_text('<routes><route id="r" edges="e0 e1 e2"/>'
                                             '<vehicle id="ego" route="r" depart="25"/></routes>')
    sc = scenario_from_mapping({"sumocfg": str(cfg), "route": "e1,e2"})
    with pytest.raises(UserError, match=r"cars.rou.xml defines a vehicle with id 'ego', the id the run gives"):
        scenario_files(sc)


def test_a_sumo_without_a_run_folder_writes_nothing_into_the_configurations_folder(net, tmp_path):
    """A SumoBackend used on its own (no run folder): the configuration's outputs are switched off (NUL),
    so nothing lands beside the configuration (for a catalogue scenario: inside the package)."""
    from sumo_bridge.runner import prepare
    from sumo_bridge.sim.loop import run_episode
    from sumo_bridge.sim.scenario import scenario_from_mapping
    from sumo_bridge.sumo.backend import SumoBackend

    cfg = write_scenario(tmp_path / "cfg", net, '<tripinfo-output value="trips.xml"/>\n    <summary-output '
                         'value="summary.xml"/>\n')
    before = sorted(p.name for p in cfg.parent.iterdir())
    sc = scenario_from_mapping({"sumocfg": str(cfg), "route": "e1,e2", "ego_depart_s": 5.0, "duration_s": 1.0})
    rows, summ = run_episode(prepare(sc), SumoBackend("libsumo"))
    assert summ.completed
    assert sorted(p.name for p in cfg.parent.iterdir()) == before
