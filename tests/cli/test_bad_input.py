"""Bad input through the command line (issue 8): every case exits with code 2, prints exactly one
``error:`` line and no traceback, and leaves an earlier result in the output folder untouched.

The earlier result is one real 1 s run on a tiny straight network; each bad command points ``--out`` at
the same folder, and the folder's files (names, bytes, mtimes) are compared before and after.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from netgen import straight_net

REPO = Path(__file__).resolve().parents[2]


def _cli(*args, timeout=120):
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.run([sys.executable, "-m", "sumo_bridge.cli", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, cwd=REPO, env=env)


def _snapshot(folder: Path) -> dict:
    return {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in sorted(folder.iterdir())}


@pytest.fixture(scope="module")
def fx(tmp_path_factory):
    """Input files (good and bad) and a folder holding an earlier, complete result."""
    d = tmp_path_factory.mktemp("bad_input")
    net = straight_net(d / "net", length_m=600.0, n_edges=3)
    good = net.read_bytes()
    files = {
        "net": net,
        "empty.net.xml": b"",
        "trunc.net.xml": good[: len(good) // 3],
        "malformed.net.xml": b"<net><edge id='a'",
        "garbage.net.xml": b"this is not xml\n",
        "routes.net.xml": b'<routes><vehicle id="v" depart="0"/></routes>\n',
        "notgzip.net.xml.gz": b"not gzip data\n",
        "empty.osm": b"",
        "trunc.osm": b"<osm version='0.6'><node id='1' lat='52.0' lon='13.0'/><way id='2'",
        "garbage.osm": b"not xml at all\n",
        "empty.toml": b"",
        "trunc.toml": b'[scenario]\nnetwork = "paper',
        "binary.toml": b"\xff\xfe\x00\x01",
        "unknown_key.toml": b"[scenario]\nfrobnicate = 1\n",
        "unknown_table.toml": b"[scenario]\nduration_s = 1.0\n[scenaro]\nmu = 0.5\n",
        "scenario_not_table.toml": b"scenario = 5\n",
        "nan_mu.toml": b"[scenario]\nmu = nan\n",
        "inf_duration.toml": b"[scenario]\nduration_s = inf\n",
        "string_duration.toml": b'[scenario]\nduration_s = "ten"\n',
        "float_traffic.toml": b"[scenario]\ntraffic = 2.5\n",
        "refill_not_bool.toml": b"[scenario]\ntraffic_refill = 1\n",
        "gains_not_table.toml": b"[scenario]\ngains = 5\n",
        "gain_string.toml": b'[scenario]\n[scenario.gains]\nc_1ps = "fast"\n',
        "gain_nan.toml": b"[scenario]\n[scenario.gains]\nc_1ps = nan\n",
        "mass_zero.toml": b"[scenario]\nduration_s = 1.0\n[vehicle]\nmass_kg = 0.0\n",
        "inertia_neg.toml": b"[scenario]\nduration_s = 1.0\n[vehicle]\nyaw_inertia_kgm2 = -2570.0\n",
        "vehicle_unknown.toml": b"[scenario]\n[vehicle]\nwheels = 3\n",
        "on_fault.toml": b'[scenario]\non_sumo_fault = "maybe"\n',
        "network_missing.toml": b'[scenario]\nnetwork = "/nonexistent/dir/x.net.xml"\n',
        "afile": b"a regular file\n",
        "spec_malformed.toml": b"[sweep\n",
        "spec_nan.toml": b"[scenario]\nmu = nan\n[sweep]\ntraffic = [0, 1]\n",
        "spec_neg_traffic.toml": b"[scenario]\nduration_s = 1.0\n[sweep]\ntraffic = [0, -1]\n",
        "spec_empty.toml": b"",
        "spec_ok.toml": b"[scenario]\nduration_s = 1.0\n[sweep]\ntraffic = [0]\n",
    }
    paths = {"dir": d}
    for name, data in files.items():
        if isinstance(data, Path):
            paths[name] = data
            continue
        paths[name] = d / name
        paths[name].write_bytes(data)
    out = d / "earlier"
    r = _cli("run", "--network", net, "--route", "e0,e1,e2", "--duration", "1", "--traffic", "0",
             "--no-plot", "--quiet", "--out", out)
    assert r.returncode == 0, r.stderr
    assert {"timeseries.csv", "summary.json", "scenario.json"} <= set(os.listdir(out))
    paths["out"] = out
    return paths


NET = "{net}"
S = ["--network", NET, "--route", "e0,e1,e2"]  # a good network and route, so only the bad part fails

# (case id, command arguments with {placeholders} from the fixture, a word the error line must contain)
CASES = [
    # --- files: missing, empty, truncated, malformed (network, OSM, scenario TOML)
    ("net-missing", ["run", "--network", "{dir}/nope.net.xml"], "does not exist"),
    ("net-empty", ["run", "--network", "{empty.net.xml}"], "is empty"),
    ("net-truncated", ["run", "--network", "{trunc.net.xml}"], "malformed"),
    ("net-malformed", ["run", "--network", "{malformed.net.xml}"], "malformed"),
    ("net-not-a-network", ["run", "--network", "{routes.net.xml}"], "is a route (demand) file, not a network: pass it as --routes"),
    ("net-bad-gzip", ["run", "--network", "{notgzip.net.xml.gz}"], "malformed"),
    ("osm-empty", ["run", "--network", "{empty.osm}"], "is empty"),
    ("osm-truncated", ["run", "--network", "{trunc.osm}"], "OSM file"),
    ("osm-malformed", ["run", "--network", "{garbage.osm}"], "OSM file"),
    ("toml-missing", ["run", "--scenario", "{dir}/nope.toml"], "does not exist"),
    ("toml-empty", ["run", "--scenario", "{empty.toml}"], "is empty"),
    ("toml-truncated", ["run", "--scenario", "{trunc.toml}"], "not valid TOML"),
    ("toml-binary", ["run", "--scenario", "{binary.toml}"], "cannot be read"),
    ("toml-is-folder", ["run", "--scenario", "{dir}"], "is a folder"),
    ("toml-not-table", ["run", "--scenario", "{scenario_not_table.toml}"], "must be a table"),
    ("toml-network-missing", ["run", "--scenario", "{network_missing.toml}"], "does not exist"),
    # --- unknown names
    ("unknown-network", ["run", "--network", "no_such_network"], "unknown network"),
    ("unknown-route", ["run", "--network", "paper_track", "--route", "no_such_route"], "no_such_route"),
    ("unknown-edge", ["run", "--network", NET, "--route", "e0,e9"], "'e9' does not exist"),
    ("route-disconnected", ["run", "--network", NET, "--route", "e0,e2"], "does not connect"),
    ("route-empty", ["run", "--network", NET, "--route", ","], "empty route"),
    ("unknown-controller", ["run", *S, "--controller", "pid9000"], "unknown controller"),
    ("unknown-config", ["run", *S, "--config", "fast"], "unknown configuration"),
    ("unknown-gain", ["run", *S, "--gain", "zzz=1"], "unknown gain"),
    ("gain-not-number", ["run", *S, "--gain", "c_1ps=abc"], "not a number"),
    ("unknown-option", ["run", *S, "--frobnicate"], "unrecognized arguments"),
    ("unknown-command", ["frobnicate"], "invalid choice"),
    ("toml-unknown-key", ["run", "--scenario", "{unknown_key.toml}"], "unknown key"),
    ("toml-unknown-table", ["run", "--scenario", "{unknown_table.toml}"], "unknown top-level table"),
    ("toml-unknown-vehicle", ["run", "--scenario", "{vehicle_unknown.toml}"], "unknown vehicle parameter"),
    # --- wrong types
    ("mu-not-number", ["run", *S, "--mu", "abc"], "invalid float value"),
    ("traffic-float", ["run", *S, "--traffic", "1.5"], "invalid int value"),
    ("toml-string-duration", ["run", "--scenario", "{string_duration.toml}"], "must be a number"),
    ("toml-refill-not-bool", ["run", "--scenario", "{refill_not_bool.toml}"], "true or false"),
    ("toml-gains-not-table", ["run", "--scenario", "{gains_not_table.toml}"], "gains must be a table"),
    ("toml-gain-string", ["run", "--scenario", "{gain_string.toml}"], "must be a number"),
    # --- non-physical values, NaN anywhere
    ("mu-zero", ["run", *S, "--mu", "0"], "mu must be > 0"),
    ("mu-negative", ["run", *S, "--mu=-0.5"], "mu must be > 0"),
    ("mu-above-2", ["run", *S, "--mu", "2.5"], "mu must be <= 2"),
    ("mu-nan", ["run", *S, "--mu", "nan"], "mu must be finite"),
    ("toml-mu-nan", ["run", "--scenario", "{nan_mu.toml}"], "mu must be finite"),
    ("duration-zero", ["run", *S, "--duration", "0"], "duration_s must be > 0"),
    ("duration-nan", ["run", *S, "--duration", "nan"], "duration_s must be finite"),
    ("duration-below-step", ["run", *S, "--duration", "0.001"], "shorter than one SUMO step"),
    ("duration-huge", ["run", *S, "--duration", "1e12"], "SUMO steps"),
    ("sumo-step-zero", ["run", *S, "--sumo-step", "0"], "sumo_step_s must be > 0"),
    ("sumo-step-nan", ["run", *S, "--sumo-step", "nan"], "sumo_step_s must be finite"),
    ("sumo-step-sub-ms", ["run", *S, "--sumo-step", "0.0015", "--dt-control", "0.0005"], "time resolution"),
    ("dt-control-zero", ["run", *S, "--dt-control", "0"], "dt_control_s must be >="),
    ("dt-control-negative-unquoted", ["run", *S, "--dt-control", "-1e-3"], "negative number"),
    ("dt-control-nan", ["run", *S, "--dt-control", "nan"], "dt_control_s must be finite"),
    ("dt-control-not-dividing", ["run", *S, "--dt-control", "0.003"], "must divide the SUMO step"),
    ("traffic-negative", ["run", *S, "--traffic=-1"], "traffic must be an integer >= 0"),
    ("traffic-does-not-fit", ["run", *S, "--traffic", "5000"], "does not fit on the route"),
    ("traffic-speed-factor-zero", ["run", *S, "--traffic-speed-factor", "0"], "traffic_speed_factor must be > 0"),
    ("traffic-speed-factor-huge", ["run", *S, "--traffic-speed-factor", "3"], "traffic_speed_factor must be <= 2"),
    ("lateral-resolution-negative", ["run", *S, "--sumo-lateral-resolution=-1"],
     "sumo_lateral_resolution_m must be >= 0"),
    ("lateral-resolution-nan", ["run", *S, "--sumo-lateral-resolution", "nan"],
     "sumo_lateral_resolution_m must be finite"),
    ("seed-too-big", ["run", *S, "--seed", "99999999999"], "seed must be an integer"),
    ("e-y0-nan", ["run", *S, "--e-y0", "nan"], "e_y0_m must be finite"),
    ("uncertainty-nan", ["run", *S, "--uncertainty", "nan"], "uncertainty must be finite"),
    ("gain-nan", ["run", *S, "--gain", "c_1ps=nan"], "must be finite"),
    ("toml-gain-nan", ["run", "--scenario", "{gain_nan.toml}"], "must be finite"),
    ("toml-mass-zero", ["run", "--scenario", "{mass_zero.toml}"], "mass_kg must be > 0"),
    ("toml-inertia-negative", ["run", "--scenario", "{inertia_neg.toml}"], "yaw_inertia_kgm2 must be > 0"),
    ("gui-with-libsumo", ["run", *S, "--gui", "--backend", "libsumo"], "--gui runs through TraCI"),
    ("gui-delay-without-gui", ["run", *S, "--gui-delay", "5"], "needs --gui"),
    # --- an output folder that cannot be written (root ignores permission bits: use a regular file)
    ("out-is-file", ["run", *S, "--duration", "1", "--out", "{afile}"], "not a folder"),
    ("out-under-file", ["run", *S, "--duration", "1", "--out", "{afile}/sub"], "cannot create output folder"),
    # --- batch (study specs)
    ("batch-spec-missing", ["batch", "{dir}/nope.toml"], "does not exist"),
    ("batch-spec-malformed", ["batch", "{spec_malformed.toml}"], "not valid TOML"),
    ("batch-spec-nan", ["batch", "{spec_nan.toml}"], "mu must be finite"),
    ("batch-spec-negative-traffic", ["batch", "{spec_neg_traffic.toml}"], "traffic must be an integer"),
    ("batch-workers-zero", ["batch", "{spec_ok.toml}", "--workers", "0"], "--workers must be >= 1"),
    ("batch-spec-empty", ["batch", "{spec_empty.toml}", "--dry-run"], "is empty"),
]


def _fill(arg: str, fx: dict) -> str:
    for k, v in fx.items():
        arg = arg.replace("{" + k + "}", str(v))
    assert "{" not in arg, arg
    return arg


def _argv(args, fx) -> list[str]:
    argv = [_fill(a, fx) for a in args]
    if "--out" not in argv and argv[0] in ("run", "batch"):
        argv += ["--out", str(fx["out"])]
    if argv[0] == "run":  # --overwrite: the bad part must fail, not the non-empty folder (a case of its own)
        argv += ["--no-plot", "--quiet", "--overwrite"]
    return argv


def _case_fields(c):
    return tuple(c.values) if hasattr(c, "values") else c


@pytest.fixture(scope="module")
def outcomes(fx):
    """Every case's CLI outcome (two at a time: each is a fresh interpreter, ~1 s of imports), and the
    earlier result folder's snapshot taken before any of them ran."""
    from concurrent.futures import ThreadPoolExecutor

    before = _snapshot(fx["out"])
    cases = [_case_fields(c) for c in CASES]
    with ThreadPoolExecutor(max_workers=2) as ex:
        res = dict(zip([c[0] for c in cases], ex.map(lambda c: _cli(*_argv(c[1], fx)), cases)))
    return before, res


@pytest.mark.slow
@pytest.mark.parametrize("case, args, needle", CASES, ids=[c[0] if isinstance(c, tuple) else c.id for c in CASES])
def test_bad_input_is_one_error_line_exit_2_and_keeps_earlier_results(fx, outcomes, case, args, needle):
    before, res = outcomes
    r = res[case]
    assert r.returncode == 2, (case, r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr and "Traceback" not in r.stdout, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and lines[0].strip() != "error:", r.stderr
    assert needle in lines[0], (needle, lines[0])
    assert _snapshot(fx["out"]) == before, f"the earlier result in {fx['out']} changed"


def test_non_empty_output_folder_is_refused_without_overwrite(fx):
    before = _snapshot(fx["out"])
    r = _cli("run", "--network", fx["net"], "--route", "e0,e1,e2", "--duration", "1", "--traffic", "0",
             "--no-plot", "--quiet", "--out", fx["out"])
    lines = r.stderr.splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert lines[0] == (f"error: output folder {fx['out']} is not empty (it holds scenario.json, summary.json, "
                        "sumo.log, ...); pass --overwrite to replace it, or choose another --out")
    assert _snapshot(fx["out"]) == before


def test_vehicle_table_is_accepted_and_used(fx, tmp_path):
    """The [vehicle] table reaches the plant: a good override runs and is recorded in scenario.json."""
    toml = tmp_path / "v.toml"
    toml.write_text(f'[scenario]\nnetwork = "{fx["net"]}"\nroute = "e0,e1,e2"\nduration_s = 1.0\ntraffic = 0\n'
                    "[vehicle]\nmass_kg = 1600.0\n")
    r = _cli("run", "--scenario", toml, "--backend", "none", "--no-plot", "--quiet", "--out", tmp_path / "o")
    assert r.returncode == 0, r.stderr
    import json

    sc = json.loads((tmp_path / "o" / "scenario.json").read_text())
    assert sc["vehicle"] == {"mass_kg": 1600.0}
