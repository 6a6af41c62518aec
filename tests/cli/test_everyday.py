"""Everyday use (issue 18), against real SUMO on tiny networks: outputs under the current folder and never
over an earlier result, interrupted runs keep their rows, files honour the umask, compare, the batch's
bookkeeping (flat resolved fields, readable names, resume of another spec refused, identical runs
reported), and the discoverability commands (controllers, examples, --version, run --help, networks)."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import shlex
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pandas as pd
import pytest

from controllers import registry

from netgen import straight_net
from sumo_bridge.cli import build_parser, main
from sumo_bridge.cli.run import RUN_EXAMPLES
from sumo_bridge.cli.scenario_options import scenario_from_args
from sumo_bridge.package_data import scenarios_dir
from sumo_bridge.runner import check_network, run_to_dir
from sumo_bridge.sim.flat import TABLES, flat_scenario
from sumo_bridge.sim.kernel import Status
from sumo_bridge.sim.results import END_REASONS, RUNS_METRICS, SUMMARY_METRICS, write_json
from sumo_bridge.sim.scenario import SCENARIO_FIELDS, Scenario, load_scenario_toml
from sumo_bridge.sim.setup import controller_gains
from sumo_bridge.studies.spec import load_study

REPO = Path(__file__).resolve().parents[2]
ROUTE = "e0,e1,e2"


def _env():
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
            "PYTHONUNBUFFERED": "1"}


def _cli(*args, cwd, timeout=180):
    return subprocess.run([sys.executable, "-m", "sumo_bridge.cli", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, cwd=cwd, env=_env())


def _snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): (p.read_bytes(), p.stat().st_mtime_ns)
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def net(tmp_path_factory):
    return straight_net(tmp_path_factory.mktemp("everyday"), length_m=900.0, n_edges=3)


# ------------------------------------------------------------------------------------- output location
@pytest.mark.slow
def test_run_writes_under_the_current_folder_and_refuses_to_overwrite(net, tmp_path):
    args = ["run", "--network", net, "--route", ROUTE, "--duration", "1", "--traffic", "0", "--quiet"]
    r = _cli(*args, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "lateral-study-out" / "run"
    assert {"timeseries.csv", "summary.json", "scenario.json", "lateral_error.png"} <= set(os.listdir(out))
    before = _snapshot(out)
    r = _cli(*args, "--controller", "stanley", cwd=tmp_path)  # a second run into the same default folder
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert lines[0].startswith(f"error: output folder {out} is not empty") and "--overwrite" in lines[0]
    assert _snapshot(out) == before
    r = _cli(*args, "--controller", "stanley", "--overwrite", "--no-plot", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert json.loads((out / "summary.json").read_text())["controller"] == "stanley"
    assert not (out / "lateral_error.png").exists()  # the replaced run's figure is not left behind


# -------------------------------------------------------------------------------------- nothing lost
@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupted_run_keeps_its_rows(net, tmp_path, sig):
    """Ctrl-C (SIGINT) or SIGTERM in the middle of the loop: the time series so far and a summary with
    completed = false, end_reason = interrupted; exit code 130."""
    p = subprocess.Popen([sys.executable, "-m", "sumo_bridge.cli", "run", "--network", str(net), "--route", ROUTE,
                          "--duration", "40", "--config", "paper", "--dt-control", "1e-6", "--traffic", "2",
                          "--quiet"], cwd=tmp_path, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and p.poll() is None:  # SUMO started: libsumo is loaded
            if "libsumo" in Path(f"/proc/{p.pid}/maps").read_text():
                break
            time.sleep(0.1)
        time.sleep(3.0)  # into the loop (40 M control steps: tens of seconds of work left)
        assert p.poll() is None, p.communicate()
        p.send_signal(sig)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, (out, err)
    assert "interrupted at t = " in out and err.strip().splitlines()[-1] == "error: interrupted"
    run = tmp_path / "lateral-study-out" / "run"
    summ = json.loads((run / "summary.json").read_text())
    assert summ["completed"] is False and summ["end_reason"] == "interrupted"
    assert summ["failure_reason"].startswith("interrupted")
    df = pd.read_csv(run / "timeseries.csv")
    t_end = summ["t_end_s"]
    assert 0.0 < t_end < 40.0 and summ["failure_time_s"] == t_end
    assert len(df) == round(t_end / 0.01) + 1 and df.t_s.iloc[-1] == pytest.approx(t_end)
    assert df.e_y_m.notna().all() and summ["n_control_steps"] == pytest.approx(t_end / 1e-6, rel=1e-3)
    assert json.loads((run / "scenario.json").read_text())["duration_s"] == 40.0


def test_every_kernel_status_has_an_end_reason():
    assert "end_reason" in SUMMARY_METRICS and "end_reason" in RUNS_METRICS
    for st in Status:
        if st not in (Status.OK, Status.END_OF_PATH):  # the end of an open route is "route_end", completed
            assert st.name.lower() in END_REASONS, st
    assert {"duration", "route_end", "interrupted", "sumo_fault", "collision"} <= set(END_REASONS)
    assert "end_of_path" not in END_REASONS


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o027, 0o640), (0o077, 0o600)])
def test_output_files_honour_the_umask(tmp_path, umask, mode):
    old = os.umask(umask)
    try:
        write_json(tmp_path / "x.json", {"a": 1})
    finally:
        os.umask(old)
    assert (tmp_path / "x.json").stat().st_mode & 0o777 == mode


@pytest.mark.slow
def test_run_files_are_group_and_world_readable_under_umask_022(net, tmp_path):
    old = os.umask(0o022)
    try:
        run_to_dir(Scenario(network=str(net), route=ROUTE, duration_s=0.5, traffic=0), tmp_path, plot=False)
    finally:
        os.umask(old)
    for f in ("timeseries.csv", "summary.json", "scenario.json"):
        assert (tmp_path / f).stat().st_mode & 0o777 == 0o644, f


# ------------------------------------------------------------------------------------------- compare
@pytest.fixture(scope="module")
def three_runs(net, tmp_path_factory):
    d = tmp_path_factory.mktemp("three")
    runs = {}
    for ctrl, gains in (("st-smc", ()), ("stanley", ()), ("smc-sat", (("phi_mps", 0.1),))):
        sc = Scenario(network=str(net), route=ROUTE, duration_s=2.0, traffic=0, e_y0_m=0.3, controller=ctrl,
                      gains=gains)
        run_to_dir(sc, d / ctrl, plot=False)
        runs[ctrl] = d / ctrl
    return runs


@pytest.mark.slow
def test_compare_three_runs_table_matches_their_summaries_and_draws_overlays(three_runs, tmp_path, capsys):
    out = tmp_path / "cmp"
    dirs = [str(p) for p in three_runs.values()]
    assert main(["compare", *dirs, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("| label | controller |") and "3 run(s); wrote" in printed
    df = pd.read_csv(out / "compare.csv", keep_default_na=False, na_values=["nan"])
    assert list(df.source) == dirs and list(df.controller) == list(three_runs)
    assert list(df.label) == [f"controller={c}" for c in three_runs]
    for (_, row), d in zip(df.iterrows(), three_runs.values()):
        summ = json.loads((d / "summary.json").read_text())
        for m in RUNS_METRICS:
            want, got = summ[m], row[m]
            if isinstance(want, bool):
                assert str(got).lower() == str(want).lower(), m
            elif isinstance(want, (int, float)):
                assert float(got) == pytest.approx(want, rel=1e-9, abs=1e-300), m
            elif want is None:
                assert got == "" or (isinstance(got, float) and math.isnan(got)), m
            else:
                assert str(got) == want, m
    assert df["gains.phi_mps"].iloc[2] == 0.1 and math.isnan(df["gains.phi_mps"].iloc[0])
    for q in ("e_y_m", "y_l_m", "delta_rad", "vx_mps"):
        assert (out / "figures" / f"{q}_vs_t.png").stat().st_size > 5_000, q
    assert main(["compare", *dirs, "--out", str(out), "--x", "s", "--by", "controller", "--no-plot"]) == 2
    assert "not empty" in capsys.readouterr().err  # an earlier comparison is not overwritten silently
    assert main(["compare", *dirs, "--out", str(out), "--x", "s", "--overwrite"]) == 0
    assert (out / "figures" / "e_y_m_vs_s.png").exists() and not (out / "figures" / "e_y_m_vs_t.png").exists()
    assert main(["compare", dirs[0], "--by", "colour", "--out", str(tmp_path / "c2")]) == 2
    assert "colour" in capsys.readouterr().err


# --------------------------------------------------------------------------------------------- batch
SPEC = """\
[scenario]
network = "{net}"
route = "e0,e1,e2"
duration_s = 1.0
traffic = 0
e_y0_m = 0.2

[sweep]
seed = [0, 1]

[[runs]]
vehicle.mass_kg = 1600.0
"gains.c_1ps" = 4.0
"""


@pytest.fixture(scope="module")
def batch(net, tmp_path_factory):
    """A 3-run batch through the CLI, from its own folder (default output folder): (dir, spec, stderr)."""
    d = tmp_path_factory.mktemp("batch")
    spec = d / "tiny.toml"
    spec.write_text(SPEC.format(net=net))
    r = _cli("batch", spec, "--workers", "2", "--quiet", cwd=d)
    assert r.returncode == 0, r.stderr
    return d / "lateral-study-out" / "batch" / "tiny", spec, r.stderr


@pytest.mark.slow
def test_runs_csv_carries_every_resolved_field_with_flat_names(batch):
    out, spec, _ = batch
    study = load_study(spec)
    df = pd.read_csv(out / "runs.csv", keep_default_na=False, na_values=["nan"])
    assert list(df.columns[:3]) == ["run_id", "name", "status"]
    assert list(df.name) == ["st-smc_seed=0", "st-smc_seed=1", "st-smc_mass_kg=1600_c_1ps=4_seed=0"]
    for (_, row), run in zip(df.iterrows(), study.runs):
        flat = flat_scenario(run.scenario)
        assert set(flat) <= set(df.columns)
        for k, v in flat.items():
            got = row[k]
            if v is None:
                assert got == "", k
            elif isinstance(v, bool):
                assert str(got).lower() == str(v).lower(), k
            elif isinstance(v, (int, float)):
                assert float(got) == pytest.approx(v, rel=1e-9), k
            else:
                assert str(got) == v, k
    assert list(df["vehicle.mass_kg"]) == [1421.0, 1421.0, 1600.0]
    c0 = registry.get("st-smc").gains["realistic"].c_1ps  # the default, then the sweep's override
    assert list(df["gains.c_1ps"]) == [c0, c0, 4.0] and (df["vehicle.lf_m"] == 1.2).all()
    man = json.loads((out / "manifest.json").read_text())
    assert [r["name"] for r in man["runs"]] == list(df.name) and len(man["spec_hash"]) == 64


def test_identical_runs_are_reported_at_dry_run_and_at_start_and_are_identical(batch, capsys):
    out, spec, err = batch
    assert "note: 2 of 3 runs cannot differ" in err
    assert "#1, #2 (st-smc_seed=0, st-smc_seed=1) differ only in seed, without effect with traffic = 0" in err
    assert main(["batch", "--dry-run", str(spec)]) == 0
    dry = capsys.readouterr().out
    assert "note:   #1, #2 (st-smc_seed=0, st-smc_seed=1) differ only in seed" in dry
    assert "st-smc_mass_kg=1600_c_1ps=4_seed=0" in dry
    ids = [r.run_id for r in load_study(spec).runs]
    a, b, c = ((out / "runs" / f"{i}.csv").read_bytes() for i in ids)
    assert a == b and a != c  # what the note promised: the same results


def test_resume_with_another_spec_fails_and_changes_nothing(batch, tmp_path):
    out, spec, _ = batch
    other = tmp_path / "tiny.toml"
    other.write_text(spec.read_text().replace("duration_s = 1.0", "duration_s = 1.5"))
    before = _snapshot(out)
    r = _cli("batch", other, "--out", out, "--resume", "--quiet", cwd=tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    assert "another spec" in lines[0] and "--overwrite" in lines[0]
    assert _snapshot(out) == before
    # the same spec, re-spelled (comments, key order), is the same spec
    same = tmp_path / "same.toml"
    same.write_text("# a comment\n" + spec.read_text().replace('route = "e0,e1,e2"\nduration_s = 1.0',
                                                                'duration_s = 1\nroute = "e0,e1,e2"'))
    r = _cli("batch", same, "--out", out, "--resume", "--quiet", cwd=tmp_path)
    assert r.returncode == 0 and "3 skipped as complete, 0 run now" in r.stdout, r.stderr


def test_compare_finds_batch_runs_by_name_and_id(batch, three_runs, tmp_path):
    out, spec, _ = batch
    study = load_study(spec)
    cmp = tmp_path / "cmp"
    assert main(["compare", f"{out}/runs/st-smc_mass_kg=1600_c_1ps=4_seed=0", f"{out}/runs/{study.runs[0].run_id}.csv",
                 str(three_runs["stanley"]), "--out", str(cmp), "--no-plot"]) == 0
    df = pd.read_csv(cmp / "compare.csv")
    assert list(df.source) == [f"{out}/runs/st-smc_mass_kg=1600_c_1ps=4_seed=0", f"{out}/runs/st-smc_seed=0",
                               str(three_runs["stanley"])]
    rec = json.loads((out / "runs" / f"{study.runs[2].run_id}.json").read_text())
    assert df.max_abs_e_y_m.iloc[0] == pytest.approx(rec["summary"]["max_abs_e_y_m"], rel=1e-9)
    assert main(["compare", str(out), "--out", str(tmp_path / "all"), "--no-plot"]) == 0  # the whole batch
    assert len(pd.read_csv(tmp_path / "all" / "compare.csv")) == 3
    assert main(["compare", f"{out}/runs/no-such-run", "--out", str(tmp_path / "x")]) == 2


def test_flat_names_are_sweepable_and_checked(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(textwrap.dedent("""\
        [scenario]
        duration_s = 1.0
        traffic = 0
        [scenario.vehicle]
        lf_m = 1.25
        [sweep]
        vehicle.mass_kg = [1400.0, 1600.0]
        "gains.c_1ps" = [4.0]
        """))
    study = load_study(spec)
    assert study.param_keys == ("vehicle.mass_kg", "gains.c_1ps")
    assert [r.scenario.vehicle_dict() for r in study.runs] == [{"lf_m": 1.25, "mass_kg": 1400.0},
                                                               {"lf_m": 1.25, "mass_kg": 1600.0}]
    assert all(r.scenario.gains_dict() == {"c_1ps": 4.0} for r in study.runs)
    for body, words in (("[sweep]\nvehicle.wheels = [3.0]\n", ["vehicle parameter", "wheels"]),
                        ("[sweep]\n\"gains.zeta\" = [1.0]\n", ["unknown gain", "zeta"]),
                        ("[sweep]\n\"gains.c_1ps\" = [\"fast\"]\n", ["gains.c_1ps", "must be a number"])):
        spec.write_text("[scenario]\nduration_s = 1.0\n" + body)
        with pytest.raises(Exception) as exc:
            load_study(spec)
        for w in words:
            assert w in str(exc.value), (w, str(exc.value))


# ----------------------------------------------------------------------------------- discoverability
def test_controllers_lists_every_law_with_its_gains(capsys):
    from controllers.gaindoc import gain_docs
    from controllers.registry import CONTROLLERS

    assert main(["controllers"]) == 0
    text = capsys.readouterr().out
    listed = [block.split(":", 1)[0] for block in text.strip().split("\n\n") if "\n  gain " in block]
    assert listed == list(CONTROLLERS)  # every registered law, in registry order, and nothing else
    for name, spec in CONTROLLERS.items():
        block = text.split(f"{name}: ", 1)[1].split("\n\n", 1)[0]
        docs = gain_docs(spec)
        assert docs, name
        for d in docs:
            assert d.unit and d.meaning, (name, d)  # every gain documented in its dataclass
            line = next(ln for ln in block.splitlines() if ln.split()[:1] == [d.name])
            assert d.unit in line and d.meaning in line
            for cfg in ("paper", "realistic"):
                assert d.defaults[cfg] == getattr(spec.default_gains(cfg), d.name)
                assert f"{d.defaults[cfg]:g}" in line.split()
    assert main(["controllers", "asmc-dob"]) == 0
    one = capsys.readouterr().out
    assert one.startswith("asmc-dob: ") and "k1_mps2" in one and "stanley" not in one


@pytest.mark.slow
def test_run_help_examples_work_with_their_controllers():
    """Every example of `run --help` parses, and its gains belong to its controller (the old example
    `--gain k1=15` failed with the default st-smc)."""
    parser = build_parser()
    lines = [ln.strip() for ln in RUN_EXAMPLES.splitlines() if ln.startswith("  lateral-study ")]
    examples = [shlex.split(re.split(r"\s{2,}", ln)[0])[1:] for ln in lines]  # the command, not its note
    assert len(examples) >= 5 and any("--gain" in e for e in examples)
    for argv in examples:
        a = parser.parse_args(argv)
        sc = scenario_from_args(a)
        controller_gains(sc)  # raises on a gain the example's controller does not have
        check_network(sc)
    assert "k1=15" not in parser.format_help() and "lateral-study controllers" in RUN_EXAMPLES


def test_example_scenario_has_every_section_and_field_and_is_the_default():
    from vehiclemodel.params import VehicleParams

    path = scenarios_dir() / "example.toml"
    text = path.read_text()
    for name in SCENARIO_FIELDS:
        if name in TABLES:
            continue
        assert re.search(rf"^#?\s*{name} = ", text, re.M), f"{name} is missing from {path}"
    for table in ("[scenario]", *(f"[scenario.{t}]" if t == "gains" else f"[{t}]" for t in TABLES)):
        assert table in text, table
    for f in dataclasses.fields(VehicleParams):
        assert re.search(rf"^{f.name} = ", text, re.M), f.name
    sc = load_scenario_toml(path)
    assert flat_scenario(sc) == flat_scenario(Scenario())  # as shipped it is the default job


def test_examples_command_prints_the_shipped_files(capsys):
    assert main(["examples"]) == 0
    listing = capsys.readouterr().out
    assert "example" in listing and "traffic_density" in listing
    assert main(["examples", "example"]) == 0
    assert capsys.readouterr().out == (scenarios_dir() / "example.toml").read_text()


@pytest.mark.slow
def test_networks_show_plots_without_switching_the_backend(net, tmp_path):
    """The route figure is drawn through matplotlib's object API: the process's backend (here svg, chosen
    before) stays, and pyplot is never imported."""
    code = ("import sys, matplotlib; matplotlib.use('svg'); from sumo_bridge.cli import main; "
            f"rc = main(['networks', 'show', {str(net)!r}, '--route', {ROUTE!r}, '--out', {str(tmp_path / 'r.png')!r}]); "
            "print(rc, matplotlib.get_backend(), 'matplotlib.pyplot' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env(), timeout=300,
                       cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[-1] == "0 svg False"
    assert (tmp_path / "r.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_networks_actions_have_their_own_help(capsys):
    helps = {}
    for action in ("list", "show", "build"):
        with pytest.raises(SystemExit):
            main(["networks", action, "--help"])
        helps[action] = capsys.readouterr().out
    assert "--route" in helps["show"] and "--route" not in helps["build"] and "--route" not in helps["list"]
    assert "paper_track" in helps["build"] and len(set(helps.values())) == 3
    # without an action: the catalogue, as `networks list` (issue 27: it used to exit 2)
    assert main(["networks", "list"]) == 0
    listed = capsys.readouterr().out
    assert main(["networks"]) == 0
    bare = capsys.readouterr().out
    assert bare.startswith(listed) and "paper_track" in listed and "networks show NAME" in bare


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert re.match(r"lateral-study \d+\.\d+", capsys.readouterr().out)


def test_import_sumo_bridge_stays_cheap():
    """`import sumo_bridge` loads no numerics (the API names load on first use)."""
    code = ("import sys, sumo_bridge; heavy = [m for m in ('numpy', 'numba', 'pandas', 'sumolib', 'libsumo') "
            "if m in sys.modules]; print(heavy); from sumo_bridge import Scenario, run, run_batch, load_study; "
            "print(Scenario.__module__, run.__module__, 'numpy' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env(), timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines() == ["[]", "sumo_bridge.sim.scenario sumo_bridge.api True"]


def test_overwrite_removes_only_the_earlier_batch(tmp_path):
    from sumo_bridge.studies.batch import clear_batch

    for rel in ("runs/a.csv", "runs/a.json", "runs.csv", "timing.csv", "manifest.json", "table_controller.csv",
                "table_controller.md", "figures/max_abs_e_y_m_controller.png", "notes.txt"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("x")
    clear_batch(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


@pytest.mark.slow
def test_run_warns_of_a_route_no_speed_can_steer_and_says_feasible_false(tmp_path):
    """issue 24: a 5 m radius arc (under the 6.75 m that 0.8 x 0.5 rad of steering reaches) is reported by
    `run` as a warning and as feasible: false in the summary (it said feasible: true, with no warning)."""
    from netgen import circle_arc_net

    net = circle_arc_net(tmp_path / "net", radius_m=5.0, n_edges=2, speed_mps=10.0)
    r = _cli("run", "--network", str(net), "--route", "e0,e1,e2", "--duration", "6", "--traffic", "0",
             "--no-plot", "--out", str(tmp_path / "out"), cwd=tmp_path)
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("warning: not steerable at any speed")]
    assert len(lines) == 1 and "radius down to 5.0 m, under the 6.75 m" in lines[0], r.stderr
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["feasible"] is False


def test_route_ids_may_start_with_two_dashes():
    """issue 24: OpenStreetMap ids of a reversed way start with '--' (SUMO prefixes '-' to a way id that is
    negative already); `--route --26842749,-8008671` is the route, not an unknown option, while an option
    after --route still reads as one."""
    from sumo_bridge.cli import attach_dash_values, option_strings

    p = build_parser()
    opts = option_strings(p)
    argv = attach_dash_values(["run", "--route", "--26842749,-8008671", "--duration", "5"], opts)
    a = p.parse_args(argv)
    assert a.route == "--26842749,-8008671" and scenario_from_args(a).duration_s == 5.0
    assert attach_dash_values(["run", "--route", "-1,2"], opts) == ["run", "--route=-1,2"]
    assert attach_dash_values(["run", "--route", "--duration", "5"], opts) == ["run", "--route", "--duration", "5"]
    from sumo_bridge.errors import UserError

    with pytest.raises(UserError, match="--route: expected one argument"):
        p.parse_args(attach_dash_values(["run", "--route", "--duration", "5"], opts))
