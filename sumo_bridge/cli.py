"""``lateral-study``: the command line.

Every user error is one line on stderr (``error: ...``) and exit code 2; a diverging run is a result
(``completed = false``), not an error. Every command writes under the current folder unless ``--out``
says otherwise (``./lateral-study-out/<command>/...``, :func:`sumo_bridge.package_data.default_out`), and
refuses an output folder that already holds something unless ``--overwrite`` (or, for ``batch``,
``--resume``) is given.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import UserError
from .package_data import check_out_dir, default_out, resolve_toml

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
    from .sim.scenario import CONFIGS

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


NOISE_CHANNELS = {"e_y": "noise_e_y_m", "e_psi": "noise_e_psi_rad", "r": "noise_r_radps", "v_y": "noise_v_y_mps",
                  "v_x": "noise_v_x_mps"}


def _parse_noise(text: str) -> tuple[str, float]:
    k, v = _parse_gain(text.replace("--gain", "--noise")) if "=" in text else (text, None)
    if v is None:
        raise argparse.ArgumentTypeError(f"--noise expects CHANNEL=STD, got {text!r}")
    if k not in NOISE_CHANNELS:
        raise argparse.ArgumentTypeError(f"--noise: unknown channel {k!r}; channels: {', '.join(NOISE_CHANNELS)}")
    return NOISE_CHANNELS[k], v


def _parse_trace(text: str) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--trace expects START,DURATION in seconds, got {text!r}") from None
    return a, b


def _add_scenario_args(p: argparse.ArgumentParser) -> None:
    from controllers.registry import CONTROLLERS

    from .sim.scenario import CONFIGS

    g = p.add_argument_group("scenario")
    g.add_argument("--scenario", help="scenario TOML file, or the name of a shipped example (`lateral-study "
                                      "examples`); command-line options override it")
    g.add_argument("--network", help="catalogue name or path to a .net.xml, .net.xml.gz or .osm (default paper_track)")
    g.add_argument("--route", help="route name from the catalogue, 'auto' (sharpest drivable curves), "
                                   "'FROM..TO' or 'FROM..VIA..TO' (edges; routed by SUMO's duarouter for a "
                                   "passenger car) or an edge list 'e1,e2,...' (a closing list is a circuit; "
                                   "'@N' = N laps; ids may start with '-', as OSM ids do)")
    g.add_argument("--sumocfg", help="your own SUMO scenario: a .sumocfg (its net, route and additional files, "
                                     "relative to it, and its options), or a catalogue network that ships one "
                                     "(a10kw_exit); its demand is the traffic")
    g.add_argument("--routes", metavar="FILE[,FILE]",
                   help="SUMO route files (vehicles, flows, trips; beside --network, or replacing the .sumocfg's)")
    g.add_argument("--additional", metavar="FILE[,FILE]",
                   help="SUMO additional files (vTypes, calibrators, ...; beside --network, or replacing the .sumocfg's)")
    g.add_argument("--ego-depart", type=float, dest="ego_depart_s", metavar="S",
                   help="SUMO time at which the ego enters its route [s] (default: SUMO's begin); the demand "
                        "runs from the begin, so the road has filled by then")
    g.add_argument("--controller", help=f"one of: {', '.join(CONTROLLERS)} (default st-smc)")
    g.add_argument("--config", help=f"one of: {', '.join(CONFIGS)} (default realistic)")
    g.add_argument("--duration", type=float, dest="duration_s", help="simulated time [s] (default 90)")
    g.add_argument("--traffic", type=int, help="synthetic background vehicles on the route's roads (default 20; "
                                               "0 with --sumocfg or --routes, whose demand is the traffic)")
    g.add_argument("--no-traffic-refill", action="store_false", dest="traffic_refill", default=None,
                   help="let the traffic thin out as vehicles reach the route's end (default: each is "
                        "replaced by one entering at the start)")
    g.add_argument("--traffic-speed-factor", type=float, dest="traffic_speed_factor", metavar="F",
                   help="mean desired speed of the traffic over the lane limit (default 1; below 1 the ego "
                        "catches up and follows)")
    g.add_argument("--seed", type=int, help="random seed for traffic and SUMO (default 0)")
    g.add_argument("--speed-profile", dest="speed_profile", choices=["feasible", "as-stated"],
                   help="feasible (default): lane limits capped by sqrt(friction_margin mu g/|kappa|) and the "
                        "steering limits; as-stated: limits only")
    g.add_argument("--friction-margin", type=float, dest="friction_margin", metavar="F",
                   help="feasible profile: curves at most at sqrt(F mu g/|kappa|) (default 0.8)")
    g.add_argument("--steering-margin", type=float, dest="steering_margin", metavar="F",
                   help="feasible profile: the path's steady-state steering at most F x the configuration's "
                        "steering angle and rate limits (default 0.8)")
    g.add_argument("--mu", type=float, help="constant tyre-road friction on the route (default: lane friction)")
    g.add_argument("--uncertainty", type=float, help="plant m, Cf, Cr scaled by (1 + this), e.g. 0.15")
    g.add_argument("--tyre", choices=["linear", "linear-mu", "dugoff"], help="plant tyre (default: config's)")
    g.add_argument("--disturbance", choices=["none", "sine", "steps"], help="mismatched disturbance on e_y_dot")
    g.add_argument("--lookahead", type=float, dest="lookahead_m", help="look-ahead L_s [m] (default 5)")
    g.add_argument("--dt-control", type=float, dest="dt_control_s", help="control period [s] (default: config's)")
    g.add_argument("--sumo-step", type=float, dest="sumo_step_s", help="SUMO step length [s] (default 0.01)")
    g.add_argument("--sumo-lateral-resolution", type=float, dest="sumo_lateral_resolution_m", metavar="M",
                   help="SUMO sublane resolution [m] (default 0.8; 0 = sublane model off: SUMO steps 2.5-6x "
                        "faster, but neighbours no longer see a partial lane intrusion)")
    g.add_argument("--e-y0", type=float, dest="e_y0_m", help="initial lateral offset [m]")
    g.add_argument("--gain", action="append", type=_parse_gain, default=[], metavar="NAME=VALUE",
                   help="override a gain of the controller (repeatable), e.g. --gain c_1ps=4; "
                        "`lateral-study controllers` lists every law's gains with units and defaults")
    m = p.add_argument_group("measurement (off by default)")
    m.add_argument("--noise", action="append", type=_parse_noise, default=[], metavar="CHANNEL=STD",
                   help="white sensor noise on a measured channel, standard deviation in SI units "
                        "(repeatable): e_y [m], e_psi [rad], r [rad/s], v_y [m/s], v_x [m/s]; seeded by --seed, "
                        "e.g. --noise e_y=0.02 --noise e_psi=0.002")
    m.add_argument("--delay", type=int, dest="delay_periods", metavar="N",
                   help="measurement delay: the controller sees the state of N control periods ago")
    m.add_argument("--trace", metavar="START,DURATION", type=_parse_trace,
                   help="also write trace.csv: the steering command at the control rate over [START, START + "
                        "DURATION) s (the time series is per SUMO step and aliases chattering)")


def _scenario_from_args(a):
    from .sim.scenario import Scenario, has_demand, load_scenario_toml, scenario_from_mapping

    base = load_scenario_toml(resolve_toml(a.scenario, "scenarios")).asdict() if a.scenario else {}
    before = dict(base)
    for k in ("network", "route", "controller", "config", "duration_s", "traffic", "seed", "speed_profile",
              "mu", "uncertainty", "tyre", "disturbance", "lookahead_m", "dt_control_s", "sumo_step_s", "e_y0_m",
              "sumo_lateral_resolution_m", "traffic_refill", "traffic_speed_factor", "friction_margin",
              "steering_margin", "delay_periods", "sumocfg", "routes", "additional", "ego_depart_s"):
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


class _Parser(argparse.ArgumentParser):
    """argparse with the CLI's error convention: one ``error:`` line, exit code 2 (no usage dump)."""

    def error(self, message):
        if "expected one argument" in message:
            message += " (write a negative number as --option=-1)"
        raise UserError(f"{self.prog}: {message}; see {self.prog} --help")


def _check_out_dir(out: Path, refuse_nonempty: bool = False, hint: str = "pass --overwrite to replace it") -> Path:
    """The output folder, created and writable (see :func:`sumo_bridge.package_data.check_out_dir`)."""
    return check_out_dir(out, refuse_nonempty=refuse_nonempty, hint=hint)


def cmd_run(a) -> int:
    from .runner import RUN_FILES, run_to_dir, scenario_label
    from .sim.loop import RunInterrupted

    sc = _scenario_from_args(a)
    if sc.network and Path(sc.network).is_file():  # a wrong kind of file is the user's first error, not the folder
        from .sumo.network import refuse_non_network

        refuse_non_network(Path(sc.network))
    out = Path(a.out) if a.out else default_out("run")
    created = not out.exists()
    out = _check_out_dir(out, refuse_nonempty=not a.overwrite)
    before = {f for f in RUN_FILES if (out / f).exists()}
    try:
        summary = run_to_dir(sc, out, backend=a.backend, gui=a.gui, progress=not a.quiet, plot=not a.no_plot)
    except RunInterrupted as exc:
        s = exc.summary
        print(f"{sc.controller} [{sc.config}] on {scenario_label(sc)}: interrupted at t = {s['t_end_s']:.2f} s")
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
        _print_import_warnings(sc.network)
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
    print(f"  wrote {out}/timeseries.csv, summary.json" + ("" if a.no_plot else ", lateral_error.png")
          + (", trace.csv" if sc.trace_duration_s > 0 else ""))
    return 0


def _print_import_warnings(network: str) -> None:
    """--verbose: every warning of an OSM import (netconvert's and ours), one per line on stderr."""
    from .sumo.network import resolve_network

    for w in resolve_network(network).import_warnings:
        print(f"warning: OSM import: {w}", file=sys.stderr)


def cmd_networks(a) -> int:
    from .sumo import network as netmod

    if not a.net_cmd:
        raise UserError("networks: expected an action: list, show or build (see lateral-study networks --help)")
    if a.net_cmd == "list":
        for name, e in netmod.catalogue().items():
            print(f"{name:<16} {e.description}")
            print(f"{'':<16} routes: {', '.join(e.routes) or '-'} (or 'auto', or an edge list); "
                  f"path tolerance {e.path_tol_m:g} m")
            print(f"{'':<16} licence: {e.licence or 'not stated'}")
            print(f"{'':<16} source: {e.source or 'not stated'}; net: {e.net_file}")
        return 0
    if a.net_cmd == "show":
        return _networks_show(a, netmod)
    if a.net_cmd == "build":
        if a.name != "paper_track":
            raise UserError(f"only 'paper_track' is generated in code; got {a.name!r}")
        from .paper.track.build import build as build_paper_track
        from .paper.track.measure import report_lines

        target = _check_out_dir(Path(a.out) if a.out else default_out("networks", "paper_track"),
                                refuse_nonempty=not a.overwrite)
        out = build_paper_track(target)
        print(f"wrote {out}")
        print("\n".join(report_lines(out)))
        return 0
    raise UserError("networks: expected 'list', 'show' or 'build'")


def _networks_show(a, netmod) -> int:
    """``networks show NAME --route R``: curvature, speed profile and smoothing deviation of a route."""
    import numpy as np

    from vehiclemodel.path import PathCol

    from .sim.scenario import Scenario
    from .sim.setup import finish_path, profile_report
    from .sumo.geometry import route_path
    from .sumo.road import resolve_route

    sc = Scenario(network=a.name, route=a.route or "", config=a.config or "realistic")
    entry = netmod.resolve_network(a.name)
    net = netmod.read_net(entry.net_file)
    rspec = resolve_route(entry, a.route, net)
    geom, path, _ = route_path(entry, net, rspec)
    k = path.col(PathCol.KAPPA_1PM)
    v_lim = path.col(PathCol.VREF_MPS)
    v = finish_path(path, sc).col(PathCol.VREF_MPS)
    i = int(np.argmax(np.abs(k)))
    inf = path.info
    print(f"{entry.name} route {rspec.name}: {len(rspec.edges)} edges, {'closed circuit' if path.closed else 'open'}, "
          f"length {path.length_m:.1f} m, drives as vClass {inf.get('vclass')}")
    if rspec.note:
        print(f"  {rspec.note}")
    if entry.warnings_summary:
        print(f"  {entry.warnings_summary}")
        if a.verbose:
            _print_import_warnings(a.name)
    print(f"  edges: {','.join(rspec.edges)}")
    print(f"  smoothing: max deviation from SUMO's lane centre {inf['smoothing_max_dev_m']:.3f} m "
          f"(tolerance {inf['tol_m']:g} m" + (f", relaxed from {inf['tol_requested_m']:g} m to keep the radius "
                                                 "drivable" if inf.get("tol_relaxed") else "") + ")")
    print(f"  curvature: max |kappa| {abs(k[i]):.4f} 1/m (radius {1 / max(abs(k[i]), 1e-12):.1f} m) at "
          f"s = {path.s_m[i]:.1f} m; tightest corner of the raw lane centre (10 m chords) "
          f"{inf.get('real_min_radius_m', float('nan')):.1f} m")
    print(f"  speed: lane limit {v_lim.min():.1f}-{v_lim.max():.1f} m/s, feasible profile "
          f"{v.min():.1f}-{v.max():.1f} m/s, lap time {np.sum(path.ds_m / np.maximum(v, 0.1)):.1f} s")
    for line in profile_report(path, sc):
        print(f"  {line}")
    if a.no_plot:
        return 0
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vehiclemodel.polyline import hausdorff_local, arc_length_of_points

    raw = geom.xy
    if path.closed:
        raw = np.vstack([raw, raw[:1]])
    from vehiclemodel.polyline import dedupe_polyline

    raw = dedupe_polyline(raw, 0.1)
    u_raw = arc_length_of_points(raw)
    xy = np.c_[path.col(PathCol.X_M), path.col(PathCol.Y_M)]
    u_path = path.s_m * (u_raw[-1] / (path.length_m + (0.0 if path.closed else 0.0)))
    dev, _ = hausdorff_local(raw, xy, u_raw, u_path, False, window_m=40.0)
    fig, ax = plt.subplots(4, 1, figsize=(9, 11), constrained_layout=True)
    ax[0].plot(raw[:, 0], raw[:, 1], "k.-", lw=0.6, ms=2, label="SUMO lane centre")
    ax[0].plot(xy[:, 0], xy[:, 1], "r-", lw=0.8, label="reference path")
    ax[0].set_aspect("equal")
    ax[0].legend(loc="best", fontsize=8)
    ax[0].set_title(f"{entry.name} / {rspec.name}: {path.length_m:.0f} m")
    ax[1].plot(path.s_m, k, lw=0.8)
    ax[1].set_ylabel("kappa [1/m]")
    ax[2].plot(path.s_m, v_lim, "k--", lw=0.8, label="lane limit")
    ax[2].plot(path.s_m, v, lw=0.8, label="feasible profile")
    ax[2].set_ylabel("v [m/s]")
    ax[2].legend(fontsize=8)
    ax[3].plot(path.s_m, dev * 100.0, lw=0.8)
    ax[3].axhline(inf["tol_m"] * 100.0, color="r", ls=":", lw=0.8)
    ax[3].set_ylabel("deviation [cm]")
    ax[3].set_xlabel("s [m]")
    out = Path(a.out) if a.out else default_out("networks", f"{entry.name}_{rspec.name}.png")
    if out.exists() and not a.overwrite:
        raise UserError(f"{out} exists; pass --overwrite to replace it, or choose another --out")
    _check_out_dir(out.parent)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    print(f"  wrote {out}")
    return 0


def cmd_batch(a) -> int:
    from .studies.spec import format_run_list, load_study

    study = load_study(resolve_toml(a.spec, "studies"))  # every run is validated here, before anything starts
    if a.dry_run:
        print(format_run_list(study))
        return 0
    if a.workers is not None and a.workers < 1:
        raise UserError(f"--workers must be >= 1, got {a.workers}")
    if a.scheduler and a.backend != "dask":
        raise UserError("--scheduler needs --backend dask")
    from .studies.batch import run_batch

    out = Path(a.out) if a.out else default_out("batch", study.path.stem)
    if out.exists() and not out.is_dir():
        raise UserError(f"output folder {out} is an existing file, not a folder")
    res = run_batch(study, out, workers=a.workers, backend=a.backend, scheduler=a.scheduler,
                    resume=a.resume, overwrite=a.overwrite, progress=not a.quiet, argv=sys.argv)
    done = res.n_runs - res.n_missing
    print(f"{study.name}: {done} of {res.n_runs} runs recorded ({res.n_skipped} skipped as complete, "
          f"{res.n_ran} run now), {res.n_failed} failed; wrote {out}/runs.csv")
    if res.interrupted:
        print(f"error: interrupted with {res.n_missing} run(s) missing; continue with --resume", file=sys.stderr)
        return 130
    return 0


def cmd_table(a) -> int:
    from .studies.table import make_table

    paired = None
    if a.paired:
        parts = [x.strip() for x in a.paired.split(",")]
        if len(parts) != 2 or not all(parts):
            raise UserError(f"--paired expects A,B (two values of the first --by column), got {a.paired!r}")
        paired = (parts[0], parts[1])
    res = make_table(a.dir, a.by.split(","), plot=not a.no_plot, metric=a.metric,
                     columns=[c.strip() for c in a.columns.split(",") if c.strip()] if a.columns else None,
                     paired_with=paired, pair_on=[c.strip() for c in a.pair_on.split(",")] if a.pair_on else None,
                     seed=a.seed)
    print(res["markdown"], end="")
    if paired:
        print(res["paired_md"], end="")
    print(f"wrote {res['csv']}, {res['md']}" + (f", {res['png']}" if "png" in res else "")
          + (f", {res['paired_csv']}" if paired else ""))
    return 0


def cmd_reproduce(a) -> int:
    from .paper import runs as rep

    if a.workers is not None and a.workers < 1:
        raise UserError(f"--workers must be >= 1, got {a.workers}")
    if a.runs_every < 1:
        raise UserError(f"--runs-every must be >= 1, got {a.runs_every}")
    out = Path(a.out) if a.out else default_out("reproduce")
    out = _check_out_dir(out, refuse_nonempty=not (a.overwrite or a.report_only))
    if a.fair is not None and not (a.fair / "test" / "runs.csv").exists():
        raise UserError(f"--fair {a.fair}: no fair comparison there (test/runs.csv); run `lateral-study fair` first")
    if a.report_only:
        if not (out / "table.csv").exists():
            raise UserError(f"{out}/table.csv does not exist; run without --report-only first")
        res = rep.report(out, fair=a.fair)
        print(f"wrote {res['report']} and {len(res['figures'])} figures")
        return 0
    res = rep.reproduce(out, quick=a.quick, workers=a.workers, progress=not a.quiet, runs_every=a.runs_every,
                        fair=a.fair)
    print(f"{res['n_runs']} runs ({res['n_failed']} not completed) on {res['workers']} workers in "
          f"{res['wall_s']:.0f} s; wrote {out}/table.csv, runs/, figures/, report.md")
    return 0


def cmd_warmup(a) -> int:
    from .sim.warmup import warm_up

    warm_up()
    return 0


def cmd_compare(a) -> int:
    from .studies.compare import compare

    if not a.runs:
        raise UserError("compare needs at least one run folder, batch folder or batch run (BATCH/runs/NAME)")
    out = _check_out_dir(Path(a.out) if a.out else default_out("compare"), refuse_nonempty=not a.overwrite)
    res = compare(a.runs, out, by=a.by.split(",") if a.by else [], x=a.x, plot=not a.no_plot)
    print(res["markdown"], end="")
    print(f"{len(res['runs'])} run(s); wrote {res['csv']}, {res['md']}"
          + (f", {len(res['figures'])} figures in {out / 'figures'}" if res["figures"] else ""))
    return 0


def cmd_controllers(a) -> int:
    """Every law with its gains: name, unit, default per configuration, meaning."""
    from controllers.gaindoc import gain_docs
    from controllers.registry import CONTROLLERS

    from .sim.scenario import CONFIGS

    names = [a.name] if a.name else list(CONTROLLERS)
    if a.name and a.name not in CONTROLLERS:
        raise UserError(f"unknown controller {a.name!r}; known: {', '.join(CONTROLLERS)}")
    configs = list(CONFIGS)
    for n in names:
        spec = CONTROLLERS[n]
        print(f"{n}: {spec.summary}" + ("" if spec.in_paper else "  [not in the paper]"))
        docs = gain_docs(spec, configs)
        w = max(len(d.name) for d in docs)
        wu = max(len(d.unit) for d in docs)
        print(f"  {'gain':<{w}}  {'unit':<{wu}}  " + "  ".join(f"{c:>10}" for c in configs) + "  meaning")
        for d in docs:
            vals = "  ".join(f"{d.defaults[c]:>10g}" for c in configs)
            print(f"  {d.name:<{w}}  {d.unit:<{wu}}  {vals}  {d.meaning or '-'}")
        print()
    print("override with --gain NAME=VALUE (repeatable), a [scenario.gains] table, or gains.NAME in a study's [sweep]")
    return 0


def cmd_examples(a) -> int:
    """The shipped example scenarios and study specs; with a name, print that file."""
    from .package_data import shipped

    files = {**{f"{k}": v for k, v in shipped("scenarios").items()}, **shipped("studies")}
    if a.name:
        if a.name not in files:
            raise UserError(f"no shipped example {a.name!r}; shipped: {', '.join(files) or '(none)'}")
        print(files[a.name].read_text(), end="")
        return 0
    for kind, use in (("scenarios", "lateral-study run --scenario NAME"),
                      ("studies", "lateral-study batch NAME; a spec with [tune]: tune or fair NAME")):
        print(f"{kind} ({use}; `lateral-study examples NAME > my.toml` copies one):")
        for name, path in shipped(kind).items():
            first = next((ln.lstrip("# ").strip() for ln in path.read_text().splitlines() if ln.startswith("#")), "")
            print(f"  {name:<20} {first}")
    return 0


class _Version(argparse.Action):
    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings=option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        import platform
        from importlib import metadata

        def ver(name):
            try:
                return metadata.version(name)
            except metadata.PackageNotFoundError:
                return "not installed"

        import sumo_bridge

        print(f"lateral-study {sumo_bridge.__version__} (SUMO {ver('eclipse-sumo')}, Python "
              f"{platform.python_version()}; {Path(sumo_bridge.__file__).parent})")
        parser.exit(0)


def cmd_tune(a) -> int:
    from .studies.tune import load_tune_spec, run_tune

    spec = load_tune_spec(resolve_toml(a.spec, "studies"))
    if a.workers is not None and a.workers < 1:
        raise UserError(f"--workers must be >= 1, got {a.workers}")
    ctrls = [c.strip() for c in a.controllers.split(",") if c.strip()] if a.controllers else None
    # run_tune refuses a measure's folder that holds a tune unless --resume (several measures share OUT)
    out = _check_out_dir(Path(a.out) if a.out else default_out("tune", spec.name))
    res = run_tune(spec, out, measure=a.measure, controllers=ctrls, workers=a.workers, resume=a.resume,
                   progress=not a.quiet)
    m = res["measure"]
    offline = all(int({**spec.base, **o}.get("traffic", 20)) == 0 for _n, o in spec.train)
    print(f"tuned {len(res['results'])} controller(s) on {len(spec.train)} training scenario(s), measure "
          f"{m.name}: mean {m.metric} <= {m.budget:g}" + (" (runs offline: no traffic, no SUMO)" if offline else ""))
    for c, r in res["results"].items():
        b = r["best"]
        print(f"  {c:<13} J = {b['cost']:.4g} m (default {r['default_cost']:.4g} m), effort {b['effort']:.4g} "
              f"({b['effort'] / m.budget:.0%} of budget), {r['n_evals']} candidates; gains "
              + ", ".join(f"{k} = {v:.4g}" for k, v in b["gains"].items()))
    print(f"wrote {res['dir']}/gains/*.toml, evaluations.csv, tuned.csv, convergence.png")
    return 0


def cmd_fair(a) -> int:
    from .studies.fair import STAGES, load_fair_spec, run_fair

    spec = load_fair_spec(resolve_toml(a.spec, "studies"))
    if a.workers is not None and a.workers < 1:
        raise UserError(f"--workers must be >= 1, got {a.workers}")
    stages = tuple(s.strip() for s in a.stages.split(",")) if a.stages else STAGES
    bad = [s for s in stages if s not in STAGES]
    if bad:
        raise UserError(f"--stages: unknown stage(s) {bad}; stages: {', '.join(STAGES)}")
    # run_fair refuses a folder that holds a comparison unless --resume
    out = _check_out_dir(Path(a.out) if a.out else default_out("fair", spec.name))
    res = run_fair(spec, out, workers=a.workers, resume=a.resume, progress=not a.quiet, stages=stages,
                   argv=sys.argv)
    for stage in ("test", "monte_carlo", "ablations"):
        if stage in res:
            r = res[stage]
            print(f"{stage}: {r.n_runs - r.n_missing} of {r.n_runs} runs recorded ({r.n_failed} not completed)")
            if r.interrupted:
                print("error: interrupted; continue with --resume", file=sys.stderr)
                return 130
    if "report" in res:
        print(f"wrote {res['report']}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="lateral-study",
        description="Lateral path-following control studies (SMC family, AFSMC-DOB) on SUMO networks "
                    "with real traffic.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--version", action=_Version, help="print the version (and SUMO's, Python's) and exit")
    sub = p.add_subparsers(dest="cmd")
    r = sub.add_parser("run", help="run one scenario and write timeseries.csv, summary.json and a plot",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog=RUN_EXAMPLES + "\n" + _controller_help() + "\n\n" + _config_help())
    _add_scenario_args(r)
    r.add_argument("--out", type=Path, help="output folder (default ./lateral-study-out/run)")
    r.add_argument("--overwrite", action="store_true", help="write into a non-empty output folder, replacing its run")
    r.add_argument("--backend", choices=["libsumo", "traci", "none", "auto"], default=None,
                   help="libsumo (default), traci (socket; the default with --gui), none (offline, no traffic) "
                        "or auto (offline when the scenario has no traffic, else libsumo)")
    r.add_argument("--gui", action="store_true",
                   help="watch in sumo-gui (runs through TraCI): the view follows the ego, near real time; the "
                        "window stays open at the end")
    r.add_argument("--gui-delay", type=float, dest="gui_delay_ms", metavar="MS",
                   help="sumo-gui's delay between SUMO steps [ms] (default: the step length, near real time; 0 = "
                        "as fast as it goes)")
    r.add_argument("--gui-close", action="store_true", help="close sumo-gui when the run ends")
    r.add_argument("--no-plot", action="store_true", help="skip the PNG")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument("--verbose", action="store_true", help="list every warning of an OSM import (netconvert's)")
    r.set_defaults(func=cmd_run)
    b = sub.add_parser("bench", help="time where users wait (coupling, paper run, start-up, batch, no-traffic "
                                     "step, compile) against the goals")
    b.add_argument("--quick", action="store_true", help="short version (about a minute; some goals not checked)")
    b.add_argument("--repeats", type=int, help="repeats per figure (default 3, quick 1); medians are reported")
    b.add_argument("--traffic", type=int, default=50, help="traffic vehicles for figures 1-3 (default 50)")
    b.add_argument("--json", help="also write the figures to this JSON file")
    b.add_argument("--sumo-lateral-resolution", type=float, default=0.8, dest="sumo_lateral_resolution_m",
                   metavar="M", help="SUMO sublane resolution [m] for every figure (default 0.8; 0 = sublane "
                                     "model off)")
    b.set_defaults(func=lambda a: __import__("sumo_bridge.bench", fromlist=["main_bench"]).main_bench(a))
    w = sub.add_parser("warmup", help="compile the simulation kernel (every controller law) and the other "
                                      "compiled code once, into the user cache; later runs compile nothing")
    w.set_defaults(func=cmd_warmup)
    n = sub.add_parser("networks", help="list the network catalogue, show a route's geometry, or rebuild the paper track")
    n.set_defaults(func=cmd_networks, net_cmd=None)
    nsub = n.add_subparsers(dest="net_cmd", metavar="{list,show,build}")
    nsub.add_parser("list", help="the catalogue: routes, path tolerance, licence and source of each network")
    ns = nsub.add_parser("show", help="a route's curvature, speed profile and smoothing deviation (printed and plotted)")
    ns.add_argument("name", nargs="?", default="paper_track",
                    help="catalogue name, or a path to a .net.xml/.net.xml.gz/.osm file (default paper_track)")
    ns.add_argument("--route", help="route name, edge list or 'auto' (default: the network's default)")
    ns.add_argument("--no-plot", action="store_true", help="print only")
    ns.add_argument("--config", help="the configuration whose steering limits the speed profile respects "
                                     "(default realistic)")
    ns.add_argument("--verbose", action="store_true", help="list every warning of an OSM import (netconvert's)")
    ns.add_argument("--out", help="output PNG (default ./lateral-study-out/networks/NAME_ROUTE.png)")
    ns.add_argument("--overwrite", action="store_true", help="replace an existing PNG")
    nb = nsub.add_parser("build", help="rebuild the paper track with netconvert (the catalogue's copy is "
                                       "networks/paper_track: pass --out networks/paper_track in a checkout)")
    nb.add_argument("name", nargs="?", default="paper_track", choices=["paper_track"], help="paper_track")
    nb.add_argument("--out", help="output folder (default ./lateral-study-out/networks/paper_track)")
    nb.add_argument("--overwrite", action="store_true", help="write into a non-empty folder")
    b = sub.add_parser("batch", help="run a study spec (base scenario x sweep) into DIR: runs.csv, runs/, manifest.json",
                       description="Run every run of a TOML study spec ([scenario] base, [sweep] Cartesian "
                                   "product, optional [[runs]]), one SUMO per worker process.")
    b.add_argument("spec", help="study spec TOML, or the name of a shipped one (traffic_density; "
                                "`lateral-study examples` lists them)")
    b.add_argument("--out", type=Path, help="batch folder (default ./lateral-study-out/batch/<spec name>)")
    b.add_argument("--workers", type=int, help="worker processes (default: the number of CPUs)")
    b.add_argument("--resume", action="store_true", help="continue DIR: skip the runs already complete and valid "
                                                         "(the same spec only)")
    b.add_argument("--overwrite", action="store_true", help="remove DIR's earlier batch and start afresh")
    b.add_argument("--dry-run", action="store_true", help="print the run list and exit; runs nothing")
    b.add_argument("--backend", choices=["process", "dask"], default="process",
                   help="process (default): local worker processes; dask: a Dask distributed cluster")
    b.add_argument("--scheduler", help="Dask scheduler address (tcp://host:8786), or 'local' for a loopback "
                                       "LocalCluster of --workers processes")
    b.add_argument("--quiet", action="store_true", help="no progress bar")
    b.set_defaults(func=cmd_batch)
    t = sub.add_parser("table", help="grouped statistics of a batch folder (CSV, markdown, box-plot figure)",
                       description="Per group: n, failures, mean, std, median, a seeded bootstrap 95 % interval "
                                   "of the mean, p95 and max of the lateral-error, effort and chattering metrics; "
                                   "optionally a paired comparison of two groups over matched runs.")
    t.add_argument("dir", type=Path, help="batch folder holding runs.csv")
    t.add_argument("--by", default="controller", help="comma-separated runs.csv columns (default controller)")
    t.add_argument("--metric", default="max_abs_e_y_m",
                   help="the metric of the box plot and of --paired (default max_abs_e_y_m)")
    t.add_argument("--columns", help="metrics shown in the markdown table (default rms_y_l_m,max_abs_e_y_m,"
                                     "rms_delta_fb_rate_radps); the CSV has them all")
    t.add_argument("--paired", metavar="A,B", help="compare two values of the first --by column over matched "
                                                   "runs: median ratio A/B with its CI, Wilcoxon signed-rank p")
    t.add_argument("--pair-on", dest="pair_on", metavar="COLS",
                   help="columns that match a run of A to one of B (default: every column whose values are "
                        "the same set in both groups, e.g. scenario, draw, seed)")
    t.add_argument("--seed", type=int, default=0, help="seed of the bootstrap resampling (default 0)")
    t.add_argument("--no-plot", action="store_true", help="skip the figure")
    t.set_defaults(func=cmd_table)
    tu = sub.add_parser("tune", help="tune controllers to one effort budget on a training set (differential "
                                     "evolution): gains TOML per controller, evaluations.csv, convergence plot",
                        description="Equal-effort tuning (sumo_bridge/studies/tune.py): for each controller of "
                                    "the spec's [tune] table, minimise the training cost subject to the budget of "
                                    "one effort measure ([[tune.measure]]) and the law's discrete-time bound.")
    tu.add_argument("spec", type=Path, help="spec TOML with [scenario] and [tune], e.g. "
                                            "networks/studies/fair_comparison.toml")
    tu.add_argument("--out", type=Path, help="output folder (default ./lateral-study-out/tune/<study>); the "
                                             "measure's results go to OUT/<measure>/")
    tu.add_argument("--measure", help="the [[tune.measure]] to budget (default: the first)")
    tu.add_argument("--controllers", help="comma-separated subset of [tune] controllers")
    tu.add_argument("--workers", type=int, help="worker processes (default: the number of CPUs)")
    tu.add_argument("--resume", action="store_true", help="continue OUT/<measure>/ from its journal")
    tu.add_argument("--quiet", action="store_true", help="no progress bar")
    tu.set_defaults(func=cmd_tune)
    fa = sub.add_parser("fair", help="a fair comparison in one command: tune every law to one effort budget, "
                                     "evaluate on held-back scenarios, Monte Carlo, ablations, report.md",
                        description="Fair controller comparison (sumo_bridge/studies/fair.py): the stages tune, "
                                    "test, monte_carlo, ablations and report of a spec such as "
                                    "networks/studies/fair_comparison.toml; each stage resumable.")
    fa.add_argument("spec", type=Path, help="fair-comparison spec TOML")
    fa.add_argument("--out", type=Path, help="output folder (default ./lateral-study-out/fair/<study name>)")
    fa.add_argument("--stages", help="comma-separated stages to run (default all: tune,test,monte_carlo,"
                                     "ablations,report)")
    fa.add_argument("--workers", type=int, help="worker processes (default: the number of CPUs)")
    fa.add_argument("--resume", action="store_true", help="continue OUT: finished runs and candidates are kept")
    fa.add_argument("--quiet", action="store_true", help="no progress bars")
    fa.set_defaults(func=cmd_fair)
    rp = sub.add_parser("reproduce", help="run the paper's three tests (both configurations) into DIR: "
                                          "table.csv, runs/, figures/, report.md",
                        description="Reproduce the paper's Section 4 tests (docs/model.md 5.2): feasibility check, "
                                    "as-stated and feasible variants, paper and realistic configurations, "
                                    "one SUMO per worker process; traffic 0, seed 0.")
    rp.add_argument("--out", type=Path, help="output folder (default ./lateral-study-out/reproduce; the committed "
                                             "reference is results/paper_reproduction)")
    rp.add_argument("--overwrite", action="store_true", help="write into a non-empty output folder")
    rp.add_argument("--quick", action="store_true", help="shortened runs (3 s) of every test, for CI")
    rp.add_argument("--workers", type=int, help="worker processes (default: the number of CPUs)")
    rp.add_argument("--runs-every", type=int, default=10, dest="runs_every",
                    help="keep every N-th SUMO step in runs/<name>.csv (default 10: 0.1 s; the steering "
                         "envelope keeps every step's min and max)")
    rp.add_argument("--fair", type=Path, help="the fair comparison's folder, for the ranking at equal effort "
                                              "(default: a sibling folder fair_comparison of --out, if present)")
    rp.add_argument("--report-only", action="store_true", dest="report_only",
                    help="redraw figures and report.md from DIR's CSVs; runs nothing")
    rp.add_argument("--quiet", action="store_true", help="no progress bar")
    rp.set_defaults(func=cmd_reproduce)
    c = sub.add_parser("compare", help="summaries side by side and overlay figures (e_y, y_L, steering, speed) "
                                       "of run folders and batch runs",
                       description="Compare runs you already have: run folders (lateral-study run), batch "
                                   "folders (every run with results) and batch runs (BATCH/runs/<run_id or "
                                   "name>). Writes compare.csv, compare.md and figures/<q>_vs_<x>.png.")
    c.add_argument("runs", nargs="*", metavar="RUN_DIR", help="run folder, batch folder or BATCH/runs/<run_id or name>")
    c.add_argument("--by", help="comma-separated column(s) that label and colour the runs (a scenario field such "
                                "as controller or vehicle.mass_kg, or a summary metric); default: the fields in "
                                "which the runs differ")
    c.add_argument("--x", choices=["t", "s"], default="t", help="x axis of the overlays: t (time, default) or s "
                                                                "(arc length)")
    c.add_argument("--out", type=Path, help="output folder (default ./lateral-study-out/compare)")
    c.add_argument("--overwrite", action="store_true", help="write into a non-empty output folder")
    c.add_argument("--no-plot", action="store_true", help="table only")
    c.set_defaults(func=cmd_compare)
    k = sub.add_parser("controllers", help="every control law with its gains: unit, default per configuration, "
                                           "meaning")
    k.add_argument("name", nargs="?", help="one law only")
    k.set_defaults(func=cmd_controllers)
    e = sub.add_parser("examples", help="the shipped example scenario(s) and study specs; with NAME, print one")
    e.add_argument("name", nargs="?", help="print this file (e.g. `lateral-study examples example > my.toml`)")
    e.set_defaults(func=cmd_examples)
    return p


DASH_VALUE_OPTIONS = ("--route",)
"""Options whose value may start with '-' (OpenStreetMap edge ids such as -26842749 do)."""


def _attach_dash_values(argv: list[str]) -> list[str]:
    """``--route -a,b`` -> ``--route=-a,b``: argparse would take a value that starts with '-' for an
    option of its own."""
    out, i = [], 0
    while i < len(argv):
        tok = argv[i]
        if tok in DASH_VALUE_OPTIONS and i + 1 < len(argv) and argv[i + 1].startswith("-") \
                and not argv[i + 1].startswith("--") and argv[i + 1] != "-h":
            out.append(f"{tok}={argv[i + 1]}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


def _resolve_gui(a) -> None:
    """``run``: --gui implies the TraCI backend (libsumo has no GUI); --gui-delay / --gui-close need --gui.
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
    from .sumo.session import GuiOptions, display_available

    if not display_available():  # before anything is built: fail at once
        raise UserError("--gui needs a display and none is set (DISPLAY is empty): run on a desktop, under "
                        "xvfb-run, or without --gui")
    a.backend = "traci"
    a.gui = GuiOptions(delay_ms=a.gui_delay_ms, close=a.gui_close)


def main(argv: list[str] | None = None) -> int:
    argv = _attach_dash_values(list(sys.argv[1:] if argv is None else argv))
    parser = build_parser()
    if not argv:
        argv = ["run"]
    try:
        a = parser.parse_args(argv)
        if not getattr(a, "func", None):
            parser.print_help()
            return 2
        if a.cmd == "run":
            _resolve_gui(a)
        return a.func(a)
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `lateral-study controllers | head`
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
