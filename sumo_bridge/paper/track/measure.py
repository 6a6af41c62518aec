"""A built paper-track net checked against its design, and the figures quoted in its README."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vehiclemodel.polyline import arc_length_of_points, polyline_deviation_m, resample_polyline

from .design import TrackDesign, design
from .profiles import limit_speed_profile_mps, profile_v_mps, s_ref_m, t_of_s_ref_s


def measure_net(net_path, des: TrackDesign | None = None) -> dict:
    """Compare a built net with the design.

    The route polyline is the one every run smooths: the lane-0 shapes and junction (via) lanes of the
    route, joined by :func:`sumo_bridge.sumo.geometry.route_geometry`; distances use the polyline toolkit
    (:func:`vehiclemodel.polyline.polyline_deviation_m`, arc-length windowed so the self-crossing loop is
    not matched to its other branch).

    Parameters
    ----------
    net_path : path-like
        The built ``paper_track.net.xml``.
    des : TrackDesign, optional
        The design it was built from; :func:`.design.design` of the default spec if omitted.

    Returns
    -------
    dict
        ``route_length_m`` (geometric length of the lane-0 + via polyline) [m], ``sumo_length_m`` (sum of
        SUMO lane lengths) [m], ``design_length_m`` [m], ``max_dev_m`` (largest distance between the route
        polyline and the designed centreline, both ways, both resampled at 0.1 m) [m],
        ``start_offset_m``, ``end_offset_m`` (distance of the route's ends from the design's) [m],
        ``n_edges``, ``internal_lengths_m`` (array) [m], ``speeds_mps`` (per edge) [m/s], ``pieces``
        (lane id and SUMO lane length [m] of every lane in driving order).
    """
    from ...sumo.geometry import route_geometry
    from ...sumo.network import RouteSpec, read_net

    des = design() if des is None else des
    net = read_net(Path(net_path))
    geom = route_geometry(net, RouteSpec("main", tuple(des.edge_ids), lane=0))
    xy = geom.xy
    pieces = [(lid, net.getLane(lid).getLength()) for lid in geom.lanes_in_order]
    ref = np.column_stack((des.x_m, des.y_m))
    xy_f, _ = resample_polyline(xy, 0.1)
    ref_f, _ = resample_polyline(ref, 0.1)
    dev_route = polyline_deviation_m(xy_f, ref)
    dev_design = polyline_deviation_m(ref_f, xy)
    internal = np.array([length for lid, length in pieces if lid.startswith(":")])
    return {
        "route_length_m": float(arc_length_of_points(xy)[-1]),
        "sumo_length_m": float(sum(length for _, length in pieces)),
        "design_length_m": des.length_m,
        "max_dev_m": float(max(dev_route.max(), dev_design.max())),
        "start_offset_m": float(np.hypot(*(xy[0] - ref[0]))),
        "end_offset_m": float(np.hypot(*(xy[-1] - ref[-1]))),
        "n_edges": len(des.edges),
        "internal_lengths_m": internal,
        "speeds_mps": [net.getEdge(e).getSpeed() for e in des.edge_ids],
        "pieces": pieces,
    }


def report_lines(net_path) -> list[str]:
    """The measured figures of a built net against the default design (:func:`summary_lines` of
    :func:`measure_net`): what ``lateral-study networks build paper_track`` prints after the build.

    Parameters
    ----------
    net_path : path-like
        The built ``paper_track.net.xml``.

    Returns
    -------
    list of str
        One line per figure.
    """
    des = design()
    return summary_lines(des, measure_net(net_path, des))


def summary_lines(des: TrackDesign, measured: dict) -> list[str]:
    """Human-readable measured figures of a built net (the ones quoted in networks/paper_track/README.md).

    Parameters
    ----------
    des : TrackDesign
        The design.
    measured : dict
        :func:`measure_net` of the built net.

    Returns
    -------
    list of str
        One line per figure (lengths in m, curvature in 1/m, heading in rad, speeds in km/h, the
        deviation in mm).
    """
    t_sharp = des.t_ref_s[np.abs(des.kappa_1pm) >= 0.05 - 1e-12]
    lengths = np.array([e.s_end_m - e.s_start_m for e in des.edges])
    s_paper = np.arange(des.start_s_m, des.start_s_m + float(s_ref_m(np.array([90.0]), des.spec)[0]), 0.1)
    v_paper = profile_v_mps(t_of_s_ref_s(s_paper - des.start_s_m, des.spec), des.spec)
    v_lim = limit_speed_profile_mps(s_paper, des.edges, 3.0, 3.0)
    internal = measured["internal_lengths_m"]
    v_kmh = [e.speed_kmh for e in des.edges]
    return [
        f"edges {measured['n_edges']} (lengths {lengths.min():.2f}..{lengths.max():.2f} m), "
        f"speed limits {min(v_kmh):.1f}..{max(v_kmh):.1f} km/h",
        f"design length {des.length_m:.3f} m (paper t = 0 at s = {des.start_s_m:.1f} m, t = 90 s at "
        f"s = {s_paper[-1]:.1f} m), {len(des.s_m)} samples, spacing {np.diff(des.s_m).min():.3f}.."
        f"{np.diff(des.s_m).max():.3f} m",
        f"kappa {des.kappa_1pm.min():.4f}..{des.kappa_1pm.max():.4f} 1/m; kappa = 0.05 on t = "
        f"{t_sharp.min():.3f}..{t_sharp.max():.3f} s; heading {des.psi_rad.min():.4f}.."
        f"{des.psi_rad.max():.4f} rad, end {des.psi_rad[-1]:.4f} rad",
        f"route lane-0 + via polyline {measured['route_length_m']:.4f} m; SUMO lengths "
        f"{measured['sumo_length_m']:.4f} m (lanes + {len(internal)} internal lanes of "
        f"{internal.min():.3f}..{internal.max():.3f} m)",
        f"max |lane0 route - design| {measured['max_dev_m'] * 1e3:.4f} mm",
        f"lane-limit speed at 3 m/s^2 minus v(t): {(v_lim - v_paper).min() * 3.6:.3f}.."
        f"{(v_lim - v_paper).max() * 3.6:.3f} km/h",
    ]

