"""``lateral-study bench``: time where users wait (coupling, paper run, start-up, batch, no-traffic step,
compile) against the goals.

The figures and goals are sumo_bridge/bench.py's (README, Performance).
"""

from __future__ import annotations

from .scenario_options import add_field_option


def add_arguments(p) -> None:
    p.add_argument("--quick", action="store_true", help="short version (about a minute; some goals not checked)")
    p.add_argument("--repeats", type=int, help="repeats per figure (default 3, quick 1); medians are reported")
    p.add_argument("--traffic", type=int, default=50, help="traffic vehicles for figures 1-3 (default 50)")
    p.add_argument("--json", help="also write the figures to this JSON file")
    add_field_option(p, "sumo_lateral_resolution_m", prefix="for every figure: ", default=0.8)


def command(a) -> int:
    from ..bench import main_bench

    return main_bench(a)
