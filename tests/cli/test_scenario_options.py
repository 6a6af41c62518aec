"""The scenario options of ``lateral-study run`` come from the Scenario fields' declarations
(sumo_bridge/cli/scenario_options.py): every declared flag exists and sets its field; the composite
options (--gain, --noise, --trace) name themselves in their errors."""

from __future__ import annotations

import pytest

from sumo_bridge.cli import build_parser, main
from sumo_bridge.cli.scenario_options import plain_flag_fields, scenario_from_args
from sumo_bridge.errors import UserError
from sumo_bridge.sim.scenario import NOISE_CHANNELS, SCENARIO_SPECS, Scenario


def _sample(name: str):
    """A valid value of the field, other than its default."""
    s = SCENARIO_SPECS[name]
    if s.kind is bool:
        return not s.default
    if s.choices:
        return next(c for c in s.choice_names() if c != s.default)
    cands = {float: (0.5, 2.0, 0.002, 1.0), int: (1, 3), str: ("x.net.xml", "e0,e1")}[s.kind]
    for v in cands:
        try:
            Scenario(**{name: v})
        except UserError:
            continue
        if v != s.default:
            return v
    raise AssertionError(name)


@pytest.mark.parametrize("name", list(plain_flag_fields()))
def test_every_declared_flag_sets_its_field(name):
    s = SCENARIO_SPECS[name]
    v = _sample(name)
    argv = ["run", s.flag] if s.kind is bool else ["run", f"{s.flag}={v}"]
    sc = scenario_from_args(build_parser().parse_args(argv))
    assert getattr(sc, name) == v
    others = {k: x for k, x in sc.asdict().items() if k != name and k != "traffic"}  # a demand sets traffic = 0
    assert others == {k: x for k, x in Scenario().asdict().items() if k != name and k != "traffic"}


def test_every_field_flag_is_in_run_help_with_its_default(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = capsys.readouterr().out
    for name, s in SCENARIO_SPECS.items():
        if s.flag:
            assert s.flag.split()[0] in text, name
    assert "(> 0, <= 2; default 1)" in " ".join(text.split())  # --traffic-speed-factor: range and default
    assert "docs/scenario.md" in text


def test_composite_options_set_their_fields():
    a = build_parser().parse_args(["run", "--noise", "e_y=0.02", "--noise", "v_x=0.1", "--trace", "1,0.5",
                                   "--gain", "c_1ps=4", "--gain", "alpha1=3"])
    sc = scenario_from_args(a)
    assert (sc.noise_e_y_m, sc.noise_v_x_mps, sc.noise_r_radps) == (0.02, 0.1, 0.0)
    assert (sc.trace_start_s, sc.trace_duration_s) == (1.0, 0.5)
    assert sc.gains == (("alpha1", 3.0), ("c_1ps", 4.0))
    assert set(NOISE_CHANNELS) == {s.flag.split()[1].split("=")[0] for n, s in SCENARIO_SPECS.items()
                                   if s.flag.startswith("--noise")}


@pytest.mark.parametrize("argv, words", [
    (["--noise", "e_y=abc"], "argument --noise: --noise e_y: 'abc' is not a number"),
    (["--noise", "e_y"], "--noise expects CHANNEL=STD"),
    (["--noise", "q=1"], "--noise: unknown channel 'q'"),
    (["--gain", "c_1ps=abc"], "argument --gain: --gain c_1ps: 'abc' is not a number"),
    (["--trace", "1"], "--trace expects START,DURATION"),
    (["--speed-profile", "fast"], "speed_profile must be one of feasible, as-stated, got 'fast'"),
])
def test_bad_composite_values_name_their_option(argv, words, capsys):
    assert main(["run", *argv, "--backend", "none", "--quiet", "--no-plot"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and words in err[0], err
    if argv[0] == "--noise":
        assert "--gain" not in err[0]
