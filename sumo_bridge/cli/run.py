"""``lateral-study run``: run one scenario and write timeseries.csv, summary.json and a plot."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import UserError
from ..package_data import check_out_dir
from .common import add_no_plot, add_out, add_quiet, out_path
from .gui_options import add_gui_args, resolve_gui
from .scenario_options import add_scenario_args, scenario_from_args

RUN_EXAMPLES = """\
examples (every one runs as written; `lateral-study controllers` lists each law's gains):
  lateral-study run                                       the default job: st-smc on paper_track, 90 s, 20 vehicles
  lateral-study run --controller afsmc-dob --traffic 0 --duration 30
  lateral-study run --gain alpha1=3 --gain c_1ps=4 --out runs/st-tuned
  lateral-study run --controller smc-sat --gain phi_mps=0.1 --mu 0.6
  lateral-study run --controller stanley --traffic 30 --traffic-speed-factor 0.7
  lateral-study run --scenario example                    the shipped example scenario (lateral-study examples example)
  lateral-study run --network spreewaldring --route auto --duration 60
  lateral-study run --sumocfg a10kw_exit --ego-depart 120 --duration 60   your own scenario: its net and demand
  lateral-study run --network a10kw --route 264308375..38234312 --traffic 0 --controller stanley   routed by SUMO
"""


def _controller_help() -> str:
    from controllers.registry import CONTROLLERS

    lines = [f"  {name:<12} {spec.summary}" + ("" if spec.in_paper else "  [not in the paper]")
             for name, spec in CONTROLLERS.items()]
    return "controllers:\n" + "\n".join(lines)


def _config_help() -> str:
    from ..sim.scenario import CONFIGS

    return "configurations:\n" + "\n".join(f"  {n:<12} {c.summary}" for n, c in CONFIGS.items())


def add_arguments(p) -> None:
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.epilog = (RUN_EXAMPLES + "\n" + _controller_help() + "\n\n" + _config_help()
                + "\n\nevery scenario field, with its range and unit: docs/scenario.md")
    add_scenario_args(p)
    add_out(p, "run", overwrite="write into a non-empty output folder, replacing its run")
    p.add_argument("--backend", choices=["libsumo", "traci", "none", "auto"], default=None,
                   help="libsumo (default), traci (socket; the default with --gui), none (offline, no traffic) "
                        "or auto (offline when the scenario has no traffic, else libsumo)")
    add_gui_args(p)
    p.add_argument("--record-neighbours", type=float, dest="record_neighbours_m", metavar="M",
                   help="record the vehicles within M metres of the ego every 0.05 s into neighbours.csv, for "
                        "lateral-study animate")
    p.add_argument("--check-integration", action="store_true",
                   help="run the scenario a second time with the plant step halved and add the step-doubling "
                        "estimate of the plant step's e_y error to summary.json (integration_error_m; "
                        "docs/model.md, plant step)")
    add_no_plot(p, "skip the PNG")
    add_quiet(p)
    p.add_argument("--verbose", action="store_true", help="list every warning of an OSM import (netconvert's)")


def command(a) -> int:
    from ..runner import RUN_FILES, run_to_dir, scenario_label, sumo_notes
    from ..sim.loop import RunInterrupted

    resolve_gui(a)
    sc = scenario_from_args(a)
    if sc.network and Path(sc.network).is_file():  # a wrong kind of file is the user's first error, not the folder
        from ..sumo.network import refuse_non_network

        refuse_non_network(Path(sc.network))
    out = out_path(a, "run")
    created = not out.exists()
    out = check_out_dir(out, refuse_nonempty=not a.overwrite)
    before = {f for f in RUN_FILES if (out / f).exists()}
    if a.record_neighbours_m is not None and not a.record_neighbours_m > 0:
        raise UserError(f"--record-neighbours must be a radius > 0 m, got {a.record_neighbours_m:g}")
    for line in sumo_notes(sc, out):  # each option of the user's configuration the run overrides, first
        print(f"note: {line}", file=sys.stderr)
    try:
        summary = run_to_dir(sc, out, backend=a.backend, gui=a.gui, progress=not a.quiet, plot=not a.no_plot,
                             check_integration=a.check_integration,
                             record_neighbours_m=a.record_neighbours_m)
    except RunInterrupted as exc:
        s = exc.summary
        where = s["failure_reason"].split(": ", 1)[1] if "warm-up" in s.get("failure_reason", "") else \
            f"interrupted at t = {s['t_end_s']:.2f} s"
        print(f"{sc.controller} [{sc.config}] on {scenario_label(sc)}: {where}")
        print(f"  wrote {out}/timeseries.csv ({len(exc.rows)} rows), summary.json (completed: false, "
              "end_reason: interrupted)")
        raise
    except (KeyboardInterrupt, UserError):
        if created and out.is_dir() and not any(out.iterdir()):  # nothing ran: leave no empty folder
            out.rmdir()
        raise
    stale = {"lateral_error.png": a.no_plot, "trace.csv": sc.trace_duration_s <= 0,
             "neighbours.csv": not a.record_neighbours_m}
    for f in before:  # a figure or trace of the run it replaced would mislead
        if stale.get(f):
            (out / f).unlink()
    for w in filter(None, summary.get("warnings", "").split("; ")):
        print(f"warning: {w}", file=sys.stderr)
    if a.verbose:
        print_import_warnings(sc.network)
    _print_summary(sc, summary, out, a.no_plot)
    return 0


def _print_summary(sc, summary: dict, out: Path, no_plot: bool) -> None:
    from ..runner import scenario_label

    status = ("completed" + (f" at the end of the route, t = {summary['t_end_s']:.2f} s"
                             if summary.get("end_reason") == "route_end" else "")
              if summary["completed"] else f"FAILED at t = {summary['failure_time_s']:.2f} s: {summary['failure_reason']}")
    print(f"{sc.controller} [{sc.config}] on {scenario_label(sc)}: {status}")
    print(f"  max |e_y| = {summary['max_abs_e_y_m']:.4g} m, rms e_y = {summary['rms_e_y_m']:.4g} m, "
          f"max |y_L| = {summary['max_abs_y_l_m']:.4g} m, rms delta = {summary['rms_delta_rad']:.4g} rad")
    drift = summary["max_sumo_drift_m"]
    print(f"  max SUMO drift = {drift:.3g} m, collisions = {summary['collisions']}, wall = {summary['wall_s']:.2f} s"
          if drift == drift else f"  wall = {summary['wall_s']:.2f} s")
    if drift == drift:
        n_off = summary["n_off_route_steps"]
        print("  SUMO coupling: " + ("healthy (the ego on its route every step)" if summary["sumo_coupled"] else
              f"NOT healthy: {n_off} off-route step{'' if n_off == 1 else 's'}" + (f" from t = {summary['first_off_route_time_s']:.2f} s"
                                                       if n_off else "") + f"; {summary['sumo_faults']}"))
    if summary.get("traffic_rules", "none") != "none":
        print("  " + traffic_rules_line(summary))
    if "integration_error_m" in summary:
        print(f"  plant step {summary['integration_plant_step_s']:.3g} s: step-doubling estimate of its e_y error "
              f"{summary['integration_error_m']:.2g} m (tolerance {summary['integration_tolerance_m']:g} m: "
              + ("within)" if summary["integration_ok"] else "NOT within; docs/model.md, the plant step)"))
    if summary.get("mpc_solves", 0) > 0:  # a law that plans in Python between kernel calls (the MPC)
        print(f"  planner: {summary['mpc_solves']} solves, {summary['mpc_failures']} failed (the last feasible plan "
              f"kept), per solve median {summary['mpc_solve_median_s'] * 1e3:.2f} ms, "
              f"p99 {summary['mpc_solve_p99_s'] * 1e3:.2f} ms")
    print(f"  route: {route_text(summary.get('route_edges') or [])}")
    if "sumo_warnings" in summary:
        n = summary["sumo_warnings"]
        print(f"  SUMO: {n} warning{'' if n == 1 else 's'} in {out}/sumo.log")
    outputs = summary.get("sumo_outputs") or []
    print(f"  wrote {out}/timeseries.csv, summary.json" + ("" if no_plot else ", lateral_error.png")
          + (", trace.csv" if sc.trace_duration_s > 0 else "")
          + (", sumo.log" if "sumo_warnings" in summary else "")
          + (", neighbours.csv" if (out / "neighbours.csv").exists() else "")
          + (f"; SUMO's {', '.join(outputs)}" if outputs else ""))


def route_text(edges: list[str], head: int = 8, tail: int = 4) -> str:
    """The route's edges for the printout: all of them up to 20, else the first and last few (the whole list
    is in summary.json and scenario.json)."""
    n = len(edges)
    if n <= 20:
        return f"{n} edge{'' if n == 1 else 's'} {','.join(edges)}"
    return f"{n} edges {','.join(edges[:head])},...,{','.join(edges[-tail:])} (all in summary.json)"


def traffic_rules_line(summary: dict) -> str:
    """The run's traffic-rule line: obeyed or ignored, and its red-light and right-of-way violations."""
    def count(n: int, what: str, first) -> str:
        return f"{n} {what} violation{'' if n == 1 else 's'}" + (f" from t = {first:.2f} s" if n else "")

    n_red, n_row = summary["red_light_violations"], summary["right_of_way_violations"]
    counts = (count(n_red, "red-light", summary["first_red_light_violation_s"]) + ", "
              + count(n_row, "right-of-way", summary["first_right_of_way_violation_s"]))
    if summary["traffic_rules"] == "ignored":
        head = "traffic rules: IGNORED (ignore_traffic_rules, a closed-track study)"
    else:
        head = "traffic rules: obeyed (signals and right of way)" + ("" if n_red + n_row == 0 else ", NOT kept")
    detail = f"; {summary['traffic_violations']}" if summary.get("traffic_violations") else ""
    return f"{head}: {counts}{detail}"


def print_import_warnings(network: str) -> None:
    """--verbose: every warning of an OSM import (netconvert's and ours), one per line on stderr."""
    from ..sumo.network import resolve_network

    for w in resolve_network(network).import_warnings:
        print(f"warning: OSM import: {w}", file=sys.stderr)
