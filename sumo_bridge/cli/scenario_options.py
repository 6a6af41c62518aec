"""The scenario options of ``lateral-study run``, derived from the Scenario fields' declarations.

Each field whose declaration names a plain flag (``--duration``) becomes one option: its type from the
field's type, its help from the declaration (meaning, unit, allowed values, default), its value checked
by the Scenario itself (one ``error:`` line naming the field). A bool field's flag switches it (``--no-``
sets it false). Three options set several fields or a table and are written here: ``--gain NAME=VALUE``
(the ``gains`` table), ``--noise CHANNEL=STD`` (the ``noise_*`` fields, channels from
:data:`sumo_bridge.sim.scenario.NOISE_CHANNELS`) and ``--trace START,DURATION``.
"""

from __future__ import annotations

import argparse
import re

from ..package_data import resolve_toml
from ..sim.fields import FieldSpec, allowed_words, default_words
from ..sim.scenario import NOISE_CHANNELS, SCENARIO_SPECS

PLAIN_FLAG = re.compile(r"--[a-z0-9][a-z0-9-]*")
MEASUREMENT_FLAGS = ("--noise", "--delay", "--trace")
"""The options of the "measurement" group (off by default); the others are in "scenario"."""


def plain_flag_fields() -> dict[str, FieldSpec]:
    """{field: declaration} of the fields set by an option of their own (not --gain, --noise, --trace)."""
    return {n: s for n, s in SCENARIO_SPECS.items() if PLAIN_FLAG.fullmatch(s.flag)}


def option_help(spec: FieldSpec, prefix: str = "") -> str:
    """The help of a field's option: meaning, unit, allowed values and default, from its declaration."""
    unit = f" [{spec.unit}]" if spec.unit and spec.kind is float else ""
    names = spec.choice_names()
    allowed = ("one of " + ", ".join(names)) if names else allowed_words(spec)
    if spec.kind is bool:
        return f"{prefix}{spec.name} = {str(not spec.default).lower()} (default {str(spec.default).lower()}: {spec.help})"
    if allowed in ("any", "finite", "any integer"):
        allowed = ""
    d = f"default: {spec.default_text}" if spec.default_text else f"default {default_words(spec, quote=False)}"
    return f"{prefix}{spec.help}{unit} ({allowed + '; ' if allowed else ''}{d})"


def add_field_option(p, name: str, prefix: str = "", **override) -> None:
    """The option of one field (``dest`` = the field's name; default None: the field keeps the TOML's or
    its own default)."""
    spec = SCENARIO_SPECS[name]
    kw = dict(dest=name, help=option_help(spec, prefix), default=None)
    if spec.kind is bool:
        kw["action"] = "store_false" if spec.flag.startswith("--no-") else "store_true"
    else:
        kw["type"] = {float: float, int: int, str: str}[spec.kind]
        if spec.metavar:
            kw["metavar"] = spec.metavar
    kw.update(override)
    p.add_argument(spec.flag, **kw)


def _number(option: str, key: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{option} {key}: {text!r} is not a number") from None


def parse_gain(text: str) -> tuple[str, float]:
    """``--gain NAME=VALUE`` -> (name, value)."""
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"--gain expects NAME=VALUE, got {text!r}")
    k, v = text.split("=", 1)
    return k.strip(), _number("--gain", k.strip(), v)


def parse_noise(text: str) -> tuple[str, float]:
    """``--noise CHANNEL=STD`` -> (the channel's Scenario field, std)."""
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"--noise expects CHANNEL=STD, got {text!r}")
    k, v = (x.strip() for x in text.split("=", 1))
    if k not in NOISE_CHANNELS:
        raise argparse.ArgumentTypeError(f"--noise: unknown channel {k!r}; channels: {', '.join(NOISE_CHANNELS)}")
    return NOISE_CHANNELS[k][0], _number("--noise", k, v)


def parse_trace(text: str) -> tuple[float, float]:
    """``--trace START,DURATION`` -> (trace_start_s, trace_duration_s)."""
    try:
        a, b = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--trace expects START,DURATION in seconds, got {text!r}") from None
    return a, b


def _add_composite(p, flag: str) -> None:
    """The options that set a table or several fields."""
    if flag == "--gain":
        p.add_argument("--gain", action="append", type=parse_gain, default=[], metavar="NAME=VALUE",
                       help="override a gain of the controller (repeatable), e.g. --gain c_1ps=4; "
                            "`lateral-study controllers` lists every law's gains with units and defaults")
    elif flag == "--noise":
        channels = ", ".join(f"{c} [{unit}]" for c, (_f, unit) in NOISE_CHANNELS.items())
        p.add_argument("--noise", action="append", type=parse_noise, default=[], metavar="CHANNEL=STD",
                       help="white sensor noise on a measured channel, standard deviation in SI units "
                            f"(repeatable): {channels}; seeded by --seed, e.g. --noise e_y=0.02 --noise e_psi=0.002")
    elif flag == "--trace":
        p.add_argument("--trace", metavar="START,DURATION", type=parse_trace,
                       help="also write trace.csv: the steering command at the control rate over [START, START + "
                            "DURATION) s (at most 10 s; the time series is per SUMO step and aliases chattering)")
    else:  # pragma: no cover - a declaration names an option nobody wrote
        raise ValueError(f"no option {flag} for a Scenario field")


def add_scenario_args(p: argparse.ArgumentParser) -> None:
    """``--scenario`` and one option per field that declares a flag, in the fields' order, in the groups
    "scenario" and "measurement (off by default)"."""
    g = p.add_argument_group("scenario")
    m = p.add_argument_group("measurement (off by default)")
    g.add_argument("--scenario", help="scenario TOML file, or the name of a shipped example (`lateral-study "
                                      "examples`); command-line options override it")
    done = set()
    for name, spec in SCENARIO_SPECS.items():
        if not spec.flag:
            continue
        flag = spec.flag.split()[0]
        group = m if flag in MEASUREMENT_FLAGS else g
        if PLAIN_FLAG.fullmatch(spec.flag):
            add_field_option(group, name)
        elif flag not in done:
            _add_composite(group, flag)
        done.add(flag)


def scenario_from_args(a):
    """The Scenario of the parsed options: the ``--scenario`` file (or the defaults), overridden by every
    option given."""
    from ..sim.scenario import Scenario, has_demand, load_scenario_toml, scenario_from_mapping

    base = load_scenario_toml(resolve_toml(a.scenario, "scenarios")).asdict() if a.scenario else {}
    before = dict(base)
    for k in plain_flag_fields():
        v = getattr(a, k, None)
        if v is not None:
            base[k] = v
    if (a.sumocfg or a.routes) and a.traffic is None and not has_demand(before):
        base["traffic"] = 0  # the demand given here is the traffic; synthetic vehicles only if asked
    for k, v in a.noise:
        base[k] = v
    if getattr(a, "trace", None):
        base["trace_start_s"], base["trace_duration_s"] = a.trace
    if a.gain:
        g = dict(base.get("gains") or {})
        g.update(dict(a.gain))
        base["gains"] = g
    if not base:
        return Scenario()
    return scenario_from_mapping(base, where="command line")
