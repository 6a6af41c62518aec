"""``lateral-study networks``: list the network catalogue, show a route's geometry, or rebuild the paper
track."""

from __future__ import annotations

from pathlib import Path

from ..errors import UserError
from ..package_data import check_out_dir
from .common import add_no_plot, add_out, out_path
from .run import print_import_warnings


def add_arguments(p) -> None:
    p.set_defaults(net_cmd=None)
    nsub = p.add_subparsers(dest="net_cmd", metavar="{list,show,build}")
    nsub.add_parser("list", help="the catalogue: routes, path tolerance, licence and source of each network")
    ns = nsub.add_parser("show", help="a route's curvature, speed profile and smoothing deviation (printed and plotted)")
    ns.add_argument("name", nargs="?", default="paper_track",
                    help="catalogue name, or a path to a .net.xml/.net.xml.gz/.osm file (default paper_track)")
    ns.add_argument("--route", help="route name, edge list or 'auto' (default: the network's default)")
    add_no_plot(ns, "print only")
    ns.add_argument("--config", help="the configuration whose steering limits the speed profile respects "
                                     "(default realistic)")
    ns.add_argument("--verbose", action="store_true", help="list every warning of an OSM import (netconvert's)")
    add_out(ns, "networks/NAME_ROUTE.png", what="output PNG", overwrite="replace an existing PNG")
    nb = nsub.add_parser("build", help="rebuild the paper track with netconvert (the catalogue's copy is "
                                       "networks/paper_track: pass --out networks/paper_track in a checkout)")
    nb.add_argument("name", nargs="?", default="paper_track", choices=["paper_track"], help="paper_track")
    add_out(nb, "networks/paper_track", overwrite="write into a non-empty folder")


def command(a) -> int:
    from ..sumo import network as netmod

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
        return _show(a, netmod)
    if a.net_cmd == "build":
        if a.name != "paper_track":
            raise UserError(f"only 'paper_track' is generated in code; got {a.name!r}")
        from ..paper.track.build import build as build_paper_track
        from ..paper.track.measure import report_lines

        target = check_out_dir(out_path(a, "networks", "paper_track"), refuse_nonempty=not a.overwrite)
        out = build_paper_track(target)
        print(f"wrote {out}")
        print("\n".join(report_lines(out)))
        return 0
    raise UserError("networks: expected 'list', 'show' or 'build'")


def _show(a, netmod) -> int:
    """``networks show NAME --route R``: curvature, speed profile and smoothing deviation of a route."""
    import numpy as np

    from vehiclemodel.path import PathCol

    from ..sim.scenario import Scenario
    from ..sim.setup import finish_path, profile_report
    from ..sumo.geometry import route_path
    from ..sumo.road import resolve_route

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
            print_import_warnings(a.name)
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
    out = out_path(a, "networks", f"{entry.name}_{rspec.name}.png")
    if out.exists() and not a.overwrite:
        raise UserError(f"{out} exists; pass --overwrite to replace it, or choose another --out")
    check_out_dir(out.parent)
    _plot_route(out, f"{entry.name} / {rspec.name}", geom.xy, path, v_lim, v)
    print(f"  wrote {out}")
    return 0


def _plot_route(out: Path, title: str, raw, path, v_lim, v) -> None:
    """The route's figure: lane centre and reference path, curvature, speeds, smoothing deviation.
    matplotlib's object API (a Figure saved by its Agg canvas): the process's backend stays as it is."""
    import numpy as np
    from matplotlib.figure import Figure

    from vehiclemodel.path import PathCol
    from vehiclemodel.polyline import arc_length_of_points, dedupe_polyline, hausdorff_local

    if path.closed:
        raw = np.vstack([raw, raw[:1]])
    raw = dedupe_polyline(raw, 0.1)
    u_raw = arc_length_of_points(raw)
    xy = np.c_[path.col(PathCol.X_M), path.col(PathCol.Y_M)]
    u_path = path.s_m * (u_raw[-1] / path.length_m)
    dev, _ = hausdorff_local(raw, xy, u_raw, u_path, False, window_m=40.0)
    fig = Figure(figsize=(9, 11), layout="constrained")
    ax = fig.subplots(4, 1)
    ax[0].plot(raw[:, 0], raw[:, 1], "k.-", lw=0.6, ms=2, label="SUMO lane centre")
    ax[0].plot(xy[:, 0], xy[:, 1], "r-", lw=0.8, label="reference path")
    ax[0].set_aspect("equal")
    ax[0].legend(loc="best", fontsize=8)
    ax[0].set_title(f"{title}: {path.length_m:.0f} m")
    ax[1].plot(path.s_m, path.col(PathCol.KAPPA_1PM), lw=0.8)
    ax[1].set_ylabel("kappa [1/m]")
    ax[2].plot(path.s_m, v_lim, "k--", lw=0.8, label="lane limit")
    ax[2].plot(path.s_m, v, lw=0.8, label="feasible profile")
    ax[2].set_ylabel("v [m/s]")
    ax[2].legend(fontsize=8)
    ax[3].plot(path.s_m, dev * 100.0, lw=0.8)
    ax[3].axhline(path.info["tol_m"] * 100.0, color="r", ls=":", lw=0.8)
    ax[3].set_ylabel("deviation [cm]")
    ax[3].set_xlabel("s [m]")
    fig.savefig(out, dpi=110)
