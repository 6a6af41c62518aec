"""`run` says whether the ego obeyed the road (issue 25): the traffic-rules line beside the coupling check,
with the red-light and right-of-way violations and their first times; `--ignore-traffic-rules` says the
rules were off and still counts. Real SUMO on a netconvert-built signalised crossing."""

from __future__ import annotations

import json

import pytest

from netgen import cross_net
from sumo_bridge.cli import main

# the signal of tests/sumo/test_rules.py: red from 13 s to 36 s, the ego at the line at about 20 s
PHASES = [(10, "rrGG"), (3, "rryy"), (20, "GGrr"), (3, "yyrr"), (30, "rrGG")]


@pytest.fixture(scope="module")
def signal_net(tmp_path_factory):
    return cross_net(tmp_path_factory.mktemp("signal"), phases=PHASES)


@pytest.mark.slow
@pytest.mark.parametrize("ignore", [False, True])
def test_run_prints_the_traffic_rules_beside_the_coupling_check(signal_net, tmp_path, capsys, ignore):
    out = tmp_path / "run"
    argv = ["run", "--network", str(signal_net), "--route", "WJ,JE", "--duration", "25", "--traffic", "0",
            "--quiet", "--no-plot", "--out", str(out)] + (["--ignore-traffic-rules"] if ignore else [])
    assert main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    i = next(k for k, ln in enumerate(lines) if "SUMO coupling:" in ln)
    rules = lines[i + 1]
    summ = json.loads((out / "summary.json").read_text())
    if ignore:
        assert rules.startswith("  traffic rules: IGNORED")
        assert summ["traffic_rules"] == "ignored" and summ["red_light_violations"] == 1
        t = summ["first_red_light_violation_s"]
        assert 13.0 < t < 25.0 and f"1 red-light violation from t = {t:.2f} s" in rules
        assert "junction J" in rules
    else:
        assert rules == "  traffic rules: obeyed (signals and right of way): 0 red-light violations, " \
                        "0 right-of-way violations"
        assert summ["traffic_rules"] == "obeyed" and summ["red_light_violations"] == 0
        assert summ["first_red_light_violation_s"] is None  # (NaN is written as null)
    assert summ["right_of_way_violations"] == 0
