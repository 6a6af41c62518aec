"""``lateral-study bench``: time where users wait against the goals (:mod:`sumo_bridge.bench`)."""

from __future__ import annotations

from .scenario_options import add_field_option


def add_parser(sub) -> None:
    b = sub.add_parser("bench", help="time where users wait (coupling, paper run, start-up, batch, no-traffic "
                                     "step, compile) against the goals")
    b.add_argument("--quick", action="store_true", help="short version (about a minute; some goals not checked)")
    b.add_argument("--repeats", type=int, help="repeats per figure (default 3, quick 1); medians are reported")
    b.add_argument("--traffic", type=int, default=50, help="traffic vehicles for figures 1-3 (default 50)")
    b.add_argument("--json", help="also write the figures to this JSON file")
    add_field_option(b, "sumo_lateral_resolution_m", prefix="for every figure: ", default=0.8)
    b.set_defaults(func=command)


def command(a) -> int:
    from ..bench import main_bench

    return main_bench(a)
