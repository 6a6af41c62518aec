"""``lateral-study run``: run one scenario and write timeseries.csv, summary.json and a plot."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import UserError
from ..package_data import check_out_dir
from .common import add_no_plot, add_out, add_quiet, out_path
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
    p.add_argument("--gui", action="store_true",
                   help="watch in sumo-gui (runs through TraCI): the view follows the ego, near real time; the "
                        "window stays open at the end")
    p.add_argument("--gui-delay", type=float, dest="gui_delay_ms", metavar="MS",
                   help="sumo-gui's delay between SUMO steps [ms] (default: the step length, near real time; 0 = "
                        "as fast as it goes)")
    p.add_argument("--gui-close", action="store_true", help="close sumo-gui when the run ends")
    add_no_plot(p, "skip the PNG")
    add_quiet(p)
    p.add_argument("--verbose", action="store_true", help="list every warning of an OSM import (netconvert's)")


def resolve_gui(a) -> None:
    """--gui implies the TraCI backend (libsumo has no GUI); --gui-delay / --gui-close need --gui.
    ``a.gui`` becomes False or the sumo-gui options."""
    if not a.gui:
        if a.gui_delay_ms is not None or a.gui_close:
            raise UserError("--gui-delay and --gui-close need --gui")
        a.backend = a.backend or "libsumo"
        return
    if a.backend not in (None, "traci"):
        raise UserError(f"--gui runs through TraCI; --backend {a.backend} has no GUI (drop --backend)")
    if a.gui_delay_ms is not None and not (a.gui_delay_ms >= 0 and a.gui_delay_ms < 1e6):
        raise UserError(f"--gui-delay must be a delay in ms >= 0, got {a.gui_delay_ms:g}")
    from ..sumo.session import GuiOptions, display_available

    if not display_available():  # before anything is built: fail at once
        raise UserError("--gui needs a display and none is set (DISPLAY is empty): run on a desktop, under "
                        "xvfb-run, or without --gui")
    a.backend = "traci"
    a.gui = GuiOptions(delay_ms=a.gui_delay_ms, close=a.gui_close)


def command(a) -> int:
    from ..runner import RUN_FILES, run_to_dir, scenario_label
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
    try:
        summary = run_to_dir(sc, out, backend=a.backend, gui=a.gui, progress=not a.quiet, plot=not a.no_plot)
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
    stale = {"lateral_error.png": a.no_plot, "trace.csv": sc.trace_duration_s <= 0}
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
    print(f"  wrote {out}/timeseries.csv, summary.json" + ("" if no_plot else ", lateral_error.png")
          + (", trace.csv" if sc.trace_duration_s > 0 else ""))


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
