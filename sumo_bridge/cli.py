"""``lateral-study``: the command line.

Every user error is one line on stderr (``error: ...``) and exit code 2; a diverging run is a result
(``completed = false``), not an error.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from .errors import UserError

REPO_RESULTS = Path(__file__).resolve().parent.parent / "results"


def _controller_help() -> str:
    from controllers.registry import CONTROLLERS

    lines = [f"  {name:<12} {spec.summary}" + ("" if spec.in_paper else "  [not in the paper]")
             for name, spec in CONTROLLERS.items()]
    return "controllers:\n" + "\n".join(lines)


def _config_help() -> str:
    from .scenario import CONFIGS

    return "configurations:\n" + "\n".join(f"  {n:<12} {c.summary}" for n, c in CONFIGS.items())


def _parse_gain(text: str) -> tuple[str, float]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"--gain expects NAME=VALUE, got {text!r}")
    k, v = text.split("=", 1)
    try:
        val = float(v)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--gain {k}: {v!r} is not a number") from None
    return k.strip(), val


def _add_scenario_args(p: argparse.ArgumentParser) -> None:
    from controllers.registry import CONTROLLERS

    from .scenario import CONFIGS

    g = p.add_argument_group("scenario")
    g.add_argument("--scenario", type=Path, help="scenario TOML file (command-line options override it)")
    g.add_argument("--network", help="catalogue name or path to a .net.xml (default paper_track)")
    g.add_argument("--route", help="route name from the catalogue or an edge list 'e1,e2,...'")
    g.add_argument("--controller", help=f"one of: {', '.join(CONTROLLERS)} (default st-smc)")
    g.add_argument("--config", help=f"one of: {', '.join(CONFIGS)} (default realistic)")
    g.add_argument("--duration", type=float, dest="duration_s", help="simulated time [s] (default 90)")
    g.add_argument("--traffic", type=int, help="background vehicles on the route's roads (default 20)")
    g.add_argument("--seed", type=int, help="random seed for traffic and SUMO (default 0)")
    g.add_argument("--speed-profile", dest="speed_profile", choices=["feasible", "as-stated"],
                   help="feasible (default): lane limits capped by sqrt(0.8 mu g/|kappa|); as-stated: limits only")
    g.add_argument("--mu", type=float, help="constant tyre-road friction on the route (default: lane friction)")
    g.add_argument("--uncertainty", type=float, help="plant m, Cf, Cr scaled by (1 + this), e.g. 0.15")
    g.add_argument("--tyre", choices=["linear", "linear-mu", "dugoff"], help="plant tyre (default: config's)")
    g.add_argument("--disturbance", choices=["none", "sine", "steps"], help="mismatched disturbance on e_y_dot")
    g.add_argument("--lookahead", type=float, dest="lookahead_m", help="look-ahead L_s [m] (default 5)")
    g.add_argument("--dt-control", type=float, dest="dt_control_s", help="control period [s] (default: config's)")
    g.add_argument("--sumo-step", type=float, dest="sumo_step_s", help="SUMO step length [s] (default 0.01)")
    g.add_argument("--e-y0", type=float, dest="e_y0_m", help="initial lateral offset [m]")
    g.add_argument("--gain", action="append", type=_parse_gain, default=[], metavar="NAME=VALUE",
                   help="override a controller gain (repeatable), e.g. --gain k1=15")


def _scenario_from_args(a):
    from .scenario import Scenario, load_scenario_toml, scenario_from_mapping

    base = load_scenario_toml(a.scenario).asdict() if a.scenario else {}
    for k in ("network", "route", "controller", "config", "duration_s", "traffic", "seed", "speed_profile",
              "mu", "uncertainty", "tyre", "disturbance", "lookahead_m", "dt_control_s", "sumo_step_s", "e_y0_m"):
        v = getattr(a, k, None)
        if v is not None:
            base[k] = v
    if a.gain:
        g = dict(base.get("gains") or {})
        g.update(dict(a.gain))
        base["gains"] = g
    if not base:
        return Scenario()
    return scenario_from_mapping(base, where="command line")


def _check_out_dir(out: Path) -> Path:
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create output folder {out}: {exc.strerror or exc}") from None
    probe = out / ".write_probe"
    try:
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise UserError(f"output folder {out} is not writable: {exc.strerror or exc}") from None
    return out


def cmd_run(a) -> int:
    from .runner import run_to_dir

    sc = _scenario_from_args(a)
    out = _check_out_dir(a.out if a.out else REPO_RESULTS / "default_run")
    summary = run_to_dir(sc, out, backend=a.backend, gui=a.gui, progress=not a.quiet, plot=not a.no_plot)
    status = "completed" if summary["completed"] else f"FAILED at t = {summary['failure_time_s']:.2f} s: {summary['failure_reason']}"
    print(f"{sc.controller} [{sc.config}] on {sc.network}: {status}")
    print(f"  max |e_y| = {summary['max_abs_e_y_m']:.4g} m, rms e_y = {summary['rms_e_y_m']:.4g} m, "
          f"max |y_L| = {summary['max_abs_y_l_m']:.4g} m, rms delta = {summary['rms_delta_rad']:.4g} rad")
    drift = summary["max_sumo_drift_m"]
    print(f"  max SUMO drift = {drift:.3g} m, collisions = {summary['collisions']}, wall = {summary['wall_s']:.2f} s"
          if drift == drift else f"  wall = {summary['wall_s']:.2f} s")
    print(f"  wrote {out}/timeseries.csv, summary.json" + ("" if a.no_plot else ", lateral_error.png"))
    return 0


def cmd_networks(a) -> int:
    from . import network as netmod

    if a.net_cmd == "list":
        for name, e in netmod.catalogue().items():
            print(f"{name:<16} {e.description}")
            print(f"{'':<16} routes: {', '.join(e.routes)}; licence: {e.licence}; source: {e.source}")
        return 0
    if a.net_cmd == "build":
        if a.name != "paper_track":
            raise UserError(f"only 'paper_track' is generated in code; got {a.name!r}")
        from . import paper_track

        out = paper_track.build(Path(a.out) if a.out else netmod.NETWORKS_DIR / "paper_track")
        print(f"wrote {out}")
        return 0
    raise UserError("networks: expected 'list' or 'build'")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="lateral-study",
        description="Lateral path-following control studies (SMC family, AFSMC-DOB) on SUMO networks "
                    "with real traffic.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="cmd")
    r = sub.add_parser("run", help="run one scenario and write timeseries.csv, summary.json and a plot",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog=_controller_help() + "\n\n" + _config_help())
    _add_scenario_args(r)
    r.add_argument("--out", type=Path, help="output folder (default results/default_run)")
    r.add_argument("--backend", choices=["libsumo", "traci", "none"], default="libsumo",
                   help="libsumo (default), traci (socket; enables --gui) or none (offline, no traffic)")
    r.add_argument("--gui", action="store_true", help="watch in sumo-gui (needs --backend traci)")
    r.add_argument("--no-plot", action="store_true", help="skip the PNG")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=cmd_run)
    n = sub.add_parser("networks", help="list the network catalogue or rebuild the paper track")
    n.add_argument("net_cmd", choices=["list", "build"])
    n.add_argument("name", nargs="?", default="paper_track")
    n.add_argument("--out", help="output folder for build")
    n.set_defaults(func=cmd_networks)
    return p


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    if not argv:
        argv = ["run"]
    try:
        a = parser.parse_args(argv)
        if not getattr(a, "func", None):
            parser.print_help()
            return 2
        if getattr(a, "gui", False) and getattr(a, "backend", "libsumo") != "traci":
            raise UserError("--gui needs --backend traci (libsumo has no GUI here)")
        return a.func(a)
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
