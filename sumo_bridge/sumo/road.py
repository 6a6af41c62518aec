"""Scenario -> Road: the network, the route (by name, edge list or ``auto``), its reference path and
the lanes' friction, as the SUMO-agnostic core needs them (:class:`sumo_bridge.sim.setup.Road`)."""

from __future__ import annotations

import numpy as np

from vehiclemodel.path import PathCol

from ..errors import UserError
from ..sim.scenario import Scenario
from ..sim.setup import Road
from .autoroute import auto_route
from .demand import network_of, scenario_files
from .geometry import sumo_route_edges
from .network import NetworkEntry, RouteSpec, lane_frictions, read_net, resolve_network
from .pathcache import cached_route_path


def resolve_route(entry: NetworkEntry, route: str | None, net=None) -> RouteSpec:
    """A route name from the catalogue entry, ``auto``, ``FROM..TO`` / ``FROM..VIA..TO`` (routed by SUMO,
    :func:`routed`), or a comma/space separated edge list.

    An edge list whose last edge connects back to its first is a closed circuit (add ``@N`` to drive it
    for N laps, e.g. ``a,b,c@3``)."""
    if route and route.strip().lower().startswith("auto"):
        return auto_route(net if net is not None else read_net(entry.net_file), entry)
    if route and ".." in route and route not in entry.routes:
        return routed(entry, route, net if net is not None else read_net(entry.net_file))
    if not route:
        if not entry.default_route:
            raise UserError(f"network {entry.name} has no default route; pass --route EDGE1,EDGE2,...")
        return entry.routes[entry.default_route]
    if route in entry.routes:
        return entry.routes[route]
    laps = 1
    if "@" in route:
        route, _, n = route.rpartition("@")
        try:
            laps = int(n)
            if laps < 1:
                raise ValueError
        except ValueError:
            raise UserError(f"route laps must be a positive integer after '@', got {n!r}") from None
    edges = tuple(e for e in route.replace(",", " ").split() if e)
    if not edges:
        raise UserError(f"empty route {route!r}")
    closed = False
    net = net if net is not None else read_net(entry.net_file)
    if len(edges) > 1 and all(net.hasEdge(e) for e in edges[-1:] + edges[:1]):
        closed = net.getEdge(edges[0]) in net.getEdge(edges[-1]).getOutgoing()
    if laps > 1 and not closed:
        raise UserError(f"route with {laps} laps does not close: no connection from its last edge "
                        f"{edges[-1]!r} back to its first {edges[0]!r}")
    return RouteSpec("custom", edges, laps=laps, closed=closed)


ROUTER_VCLASSES = ("passenger", "vip")
"""The vehicle classes a FROM..TO route is routed for, in order (vip: race tracks allow nothing else)."""


def routed(entry: NetworkEntry, text: str, net) -> RouteSpec:
    """``FROM..TO`` or ``FROM..VIA..TO`` (any number of vias): the route SUMO's router (duarouter, the
    fastest route on the empty network) finds for a passenger car (else a vip) through those edges, on
    the network's lane permissions."""
    parts = [p.strip() for p in text.split("..")]
    if len(parts) < 2 or not all(parts) or any("," in p or " " in p for p in parts):
        raise UserError(f"route {text!r}: expected FROM..TO or FROM..VIA..TO (edge ids)")
    missing = [p for p in parts if not net.hasEdge(p)]
    if missing:
        raise UserError(f"route {text!r}: no edge {missing[0]!r} in network {entry.name}")
    errors = []
    for vclass in ROUTER_VCLASSES:
        edges, err = _duarouter(entry.net_file, parts, vclass)
        if edges:
            length = sum(net.getEdge(e).getLength() for e in edges)
            return RouteSpec(text, tuple(edges), note=f"routed by SUMO's duarouter for a {vclass} car: "
                                                       f"{len(edges)} edges, {length:.0f} m")
        errors.append(err)
    raise UserError(f"route {text!r}: SUMO's router found no route for a car: {errors[0]}")


def _duarouter(net_file, parts: list[str], vclass: str) -> tuple[list[str], str]:
    """(edges, "") of duarouter's route for one trip through ``parts``, or ([], its first error line)."""
    import subprocess
    import tempfile
    import xml.etree.ElementTree as ET
    from pathlib import Path
    from xml.sax.saxutils import quoteattr

    import sumolib

    with tempfile.TemporaryDirectory(prefix="lateral-study-route-") as tmp:
        trips, out = Path(tmp) / "trip.xml", Path(tmp) / "route.rou.xml"
        via = f" via={quoteattr(' '.join(parts[1:-1]))}" if len(parts) > 2 else ""
        trips.write_text(f'<routes>\n  <vType id="t" vClass="{vclass}"/>\n  <trip id="ego" type="t" depart="0" '
                         f'from={quoteattr(parts[0])} to={quoteattr(parts[-1])}{via}/>\n</routes>\n')
        cmd = [sumolib.checkBinary("duarouter"), "-n", str(net_file), "--route-files", str(trips), "-o", str(out),
               "--no-step-log", "true", "--no-warnings", "true", "--write-trips", "false"]
        r = subprocess.run(cmd, capture_output=True, text=True)
        err = next((ln.strip() for ln in (r.stderr + r.stdout).splitlines() if ln.startswith("Error")), "")
        if r.returncode != 0 or not out.is_file():
            return [], err or f"duarouter exit code {r.returncode}"
        route = ET.parse(out).getroot().find("./vehicle/route")
        if route is None:
            return [], err or "no route"
        return route.get("edges", "").split(), ""


def mu_profile_of(entry: NetworkEntry, name: str) -> dict[str, float]:
    """The per-lane friction of the network's profile ``name``; an unknown name is a UserError."""
    try:
        return entry.mu_profiles[name]
    except KeyError:
        have = ", ".join(entry.mu_profiles) or "none"
        raise UserError(f"network {entry.name} has no friction profile {name!r} (mu_profile); it has: {have}") \
            from None


def check_network(sc: Scenario) -> None:
    """That the scenario's network, route and friction profile resolve (reads the catalogue entry and,
    for an edge list, the network; builds no path)."""
    entry = resolve_network(network_of(sc))
    scenario_files(sc)
    resolve_route(entry, sc.route)
    if sc.mu_profile != "none":
        mu_profile_of(entry, sc.mu_profile)


def road_of(sc: Scenario) -> Road:
    """The road of a scenario on its SUMO network (UserError on bad input)."""
    entry = resolve_network(network_of(sc))
    files = scenario_files(sc)
    friction = lane_frictions(entry.net_file)
    # a network given as a file is parsed (and so checked) first; a catalogue one only when needed: for an
    # edge list or "auto", or when its path is not cached yet (the parse is 26 ms of every start-up)
    net = None if entry.kind == "catalogue" else read_net(entry.net_file)
    rspec = resolve_route(entry, sc.route, net)
    geom, path, lane_idx = cached_route_path(entry, lambda: net if net is not None else read_net(entry.net_file),
                                             rspec, sc.path_tol_m)  # by content, on disk
    profile = {}
    if sc.mu_profile != "none":
        prof = mu_profile_of(entry, sc.mu_profile)
        profile = {lid: prof[lid] for lid in geom.lanes_in_order if lid in prof}
        friction = {**friction, **profile}
    mu = np.array([friction.get(geom.lanes_in_order[i], 1.0) for i in lane_idx])
    path = path.with_column(PathCol.MU, mu)
    return Road(path=path, start_s_m=rspec.start_s_m, net_file=entry.net_file,
                route_edges=sumo_route_edges(rspec, path, rspec.start_s_m, sc.duration_s),  # laps repeated
                lane_ids=tuple(geom.lanes_in_order), lane_idx=lane_idx, lane_friction=profile,
                lap_edges=len(rspec.edges) if rspec.closed else 0,
                warnings=(entry.warnings_summary,) if entry.warnings_summary else (),
                sumo_config=files.config, route_files=files.routes, additional_files=files.additional,
                begin_s=files.begin_s)


__all__ = ["resolve_route", "road_of", "check_network", "mu_profile_of"]
