"""Tiny SUMO networks built with the wheel's netconvert, for tests."""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import numpy as np
import sumolib


def netconvert(nod: Path, edg: Path, out: Path) -> Path:
    cmd = [sumolib.checkBinary("netconvert"), "-n", str(nod), "-e", str(edg), "-o", str(out),
           "--offset.disable-normalization", "true", "--no-turnarounds", "true",
           "--junctions.limit-turn-speed", "-1", "--no-warnings", "true"]
    subprocess.run(cmd, check=True, capture_output=True)
    return out


def write_chain(folder: Path, name: str, pts_per_edge: list[np.ndarray], speed_mps: float = 20.0,
                lanes: int = 1, width_m: float = 3.5) -> Path:
    """A chain of one-way edges e0, e1, ... whose lane-0 centres follow the given polylines
    (spreadType center with one lane, so the edge shape *is* the lane centre)."""
    folder.mkdir(parents=True, exist_ok=True)
    nodes = [pts_per_edge[0][0]] + [p[-1] for p in pts_per_edge]
    nod = folder / f"{name}.nod.xml"
    edg = folder / f"{name}.edg.xml"
    with nod.open("w") as f:
        f.write("<nodes>\n")
        for i, (x, y) in enumerate(nodes):
            f.write(f'  <node id="n{i}" x="{x:.4f}" y="{y:.4f}" type="priority"/>\n')
        f.write("</nodes>\n")
    with edg.open("w") as f:
        f.write("<edges>\n")
        for i, p in enumerate(pts_per_edge):
            shape = " ".join(f"{x:.4f},{y:.4f}" for x, y in p)
            f.write(f'  <edge id="e{i}" from="n{i}" to="n{i + 1}" numLanes="{lanes}" speed="{speed_mps}" '
                    f'width="{width_m}" spreadType="center" shape="{shape}"/>\n')
        f.write("</edges>\n")
    return netconvert(nod, edg, folder / f"{name}.net.xml")


def arc_points(radius_m: float, start_rad: float, end_rad: float, step_m: float = 2.0, cx=0.0, cy=0.0):
    n = max(int(abs(end_rad - start_rad) * radius_m / step_m), 2)
    a = np.linspace(start_rad, end_rad, n + 1)
    return np.c_[cx + radius_m * np.cos(a), cy + radius_m * np.sin(a)]


def circle_arc_net(folder: Path, radius_m: float = 100.0, n_edges: int = 3, speed_mps: float = 20.0,
                   lead_in_m: float = 60.0) -> Path:
    """A straight lead-in along +x ending at (0, -R), then a left-turning arc of radius R around the
    origin split into ``n_edges`` edges of 90 degrees each."""
    lead = np.c_[np.linspace(-lead_in_m, 0.0, 31), np.full(31, -radius_m)]
    parts = [lead]
    a0 = -math.pi / 2
    for k in range(n_edges):
        parts.append(arc_points(radius_m, a0 + k * math.pi / 2, a0 + (k + 1) * math.pi / 2))
    return write_chain(folder, "arc", parts, speed_mps=speed_mps)


def straight_net(folder: Path, length_m: float = 1500.0, n_edges: int = 3, speed_mps: float = 20.0,
                 lanes: int = 1) -> Path:
    xs = np.linspace(0.0, length_m, n_edges + 1)
    parts = [np.c_[np.linspace(xs[i], xs[i + 1], 5), np.zeros(5)] for i in range(n_edges)]
    return write_chain(folder, "straight", parts, speed_mps=speed_mps, lanes=lanes)


def stadium_points(straight_m: float = 2500.0, radius_m: float = 300.0, step_m: float = 5.0) -> np.ndarray:
    """A closed stadium (two straights joined by two half circles, counter-clockwise), sampled about every
    ``step_m``; the first point is not repeated at the end."""
    n_s = max(int(straight_m / step_m), 1)
    n_a = max(int(math.pi * radius_m / step_m), 2)
    bottom = np.c_[np.linspace(0.0, straight_m, n_s + 1)[:-1], np.full(n_s, -radius_m)]
    a = np.linspace(-math.pi / 2, math.pi / 2, n_a + 1)[:-1]
    right = np.c_[straight_m + radius_m * np.cos(a), radius_m * np.sin(a)]
    top = np.c_[np.linspace(straight_m, 0.0, n_s + 1)[:-1], np.full(n_s, radius_m)]
    left = np.c_[-radius_m * np.cos(a), -radius_m * np.sin(a)]
    return np.vstack([bottom, right, top, left])


def circuit_net(folder: Path, n_edges: int, pts: np.ndarray | None = None, speed_mps: float = 30.0,
                lanes: int = 1, width_m: float = 3.5, name: str | None = None) -> Path:
    """A closed one-way circuit through the polyline ``pts`` (default :func:`stadium_points`, 6.9 km) cut
    into ``n_edges`` edges c0..c{n-1} of about equal length; the route ``c0,...,c{n-1}`` closes on itself."""
    pts = stadium_points() if pts is None else np.asarray(pts, float)
    seg = np.hypot(*np.diff(np.vstack([pts, pts[:1]]), axis=0).T)
    u = np.concatenate([[0.0], np.cumsum(seg)])
    cuts = [int(np.argmin(np.abs(u[:-1] - k * u[-1] / n_edges))) for k in range(n_edges)]
    folder.mkdir(parents=True, exist_ok=True)
    name = name or f"circuit{n_edges}"
    nod, edg = folder / f"{name}.nod.xml", folder / f"{name}.edg.xml"
    with nod.open("w") as f:
        f.write("<nodes>\n")
        for k, i in enumerate(cuts):
            f.write(f'  <node id="n{k}" x="{pts[i, 0]:.4f}" y="{pts[i, 1]:.4f}" type="priority"/>\n')
        f.write("</nodes>\n")
    ring = np.vstack([pts, pts])
    with edg.open("w") as f:
        f.write("<edges>\n")
        for k in range(n_edges):
            a, b = cuts[k], cuts[(k + 1) % n_edges] + (len(pts) if k == n_edges - 1 else 0)
            shape = " ".join(f"{x:.4f},{y:.4f}" for x, y in ring[a:b + 1])
            f.write(f'  <edge id="c{k}" from="n{k}" to="n{(k + 1) % n_edges}" numLanes="{lanes}" '
                    f'speed="{speed_mps}" width="{width_m}" spreadType="center" shape="{shape}"/>\n')
        f.write("</edges>\n")
    return netconvert(nod, edg, folder / f"{name}.net.xml")


def write_net(folder: Path, name: str, nodes: dict, edges: list[dict], connections: list[dict] = ()) -> Path:
    """A network from plain descriptions: ``nodes`` {id: (x, y)}; ``edges`` dicts of edge attributes
    (``id``, ``from``, ``to``, ``numLanes``, ...) with an optional ``lanes`` {index: {attribute: value}}
    (e.g. ``{0: {"allow": "bus"}}``); ``connections`` dicts of connection attributes (explicit
    connections replace netconvert's guess for their edge pair)."""
    folder.mkdir(parents=True, exist_ok=True)
    nod, edg, con = (folder / f"{name}.{k}.xml" for k in ("nod", "edg", "con"))
    nod.write_text("<nodes>\n" + "".join(f'  <node id="{k}" x="{x:.4f}" y="{y:.4f}" type="priority"/>\n'
                                         for k, (x, y) in nodes.items()) + "</nodes>\n")
    lines = ["<edges>"]
    for e in edges:
        e = dict(e)
        lanes = e.pop("lanes", {})
        attrs = " ".join(f'{k}="{v}"' for k, v in e.items())
        if lanes:
            lines.append(f"  <edge {attrs}>")
            for i, la in sorted(lanes.items()):
                lines.append(f'    <lane index="{i}" ' + " ".join(f'{k}="{v}"' for k, v in la.items()) + "/>")
            lines.append("  </edge>")
        else:
            lines.append(f"  <edge {attrs}/>")
    edg.write_text("\n".join(lines + ["</edges>"]) + "\n")
    con.write_text("<connections>\n" + "".join("  <connection " + " ".join(f'{k}="{v}"' for k, v in c.items())
                                               + "/>\n" for c in connections) + "</connections>\n")
    out = folder / f"{name}.net.xml"
    cmd = [sumolib.checkBinary("netconvert"), "-n", str(nod), "-e", str(edg), "-x", str(con), "-o", str(out),
           "--offset.disable-normalization", "true", "--no-turnarounds", "true", "--no-warnings", "true"]
    subprocess.run(cmd, check=True, capture_output=True)
    return out


def lane_addition_net(folder: Path) -> Path:
    """A motorway piece: A (2 lanes) gains a lane on the right from an on-ramp (B, 3 lanes: A's lanes
    continue on B_1, B_2) and drops it again (C, 2 lanes: B_0 and B_1 merge into C_0), then D (2 lanes)."""
    nodes = {"a": (0.0, 0.0), "b": (300.0, 0.0), "c": (600.0, 0.0), "d": (900.0, 0.0), "e": (1300.0, 0.0),
             "r": (150.0, -60.0)}
    edges = [dict(id="A", **{"from": "a"}, to="b", numLanes=2, speed=30),
             dict(id="ramp", **{"from": "r"}, to="b", numLanes=1, speed=30),
             dict(id="B", **{"from": "b"}, to="c", numLanes=3, speed=30),
             dict(id="C", **{"from": "c"}, to="d", numLanes=2, speed=30),
             dict(id="D", **{"from": "d"}, to="e", numLanes=2, speed=30)]
    conns = [{"from": "A", "to": "B", "fromLane": 0, "toLane": 1}, {"from": "A", "to": "B", "fromLane": 1, "toLane": 2},
             {"from": "ramp", "to": "B", "fromLane": 0, "toLane": 0},
             {"from": "B", "to": "C", "fromLane": 0, "toLane": 0}, {"from": "B", "to": "C", "fromLane": 1, "toLane": 0},
             {"from": "B", "to": "C", "fromLane": 2, "toLane": 1}]
    return write_net(folder, "laneadd", nodes, edges, conns)


def restricted_lanes_net(folder: Path, length_m: float = 400.0, n_edges: int = 3) -> Path:
    """A straight road of ``n_edges`` edges with three lanes: lane 0 a bike lane, lane 1 bus-only, lane 2
    for everyone else (passenger cars)."""
    nodes = {f"n{i}": (i * length_m, 0.0) for i in range(n_edges + 1)}
    lanes = {0: {"allow": "bicycle", "width": "1.5"}, 1: {"allow": "bus"}, 2: {"disallow": "bicycle bus"}}
    edges = [dict(id=f"e{i}", **{"from": f"n{i}"}, to=f"n{i + 1}", numLanes=3, speed=20, lanes=lanes)
             for i in range(n_edges)]
    return write_net(folder, "restricted", nodes, edges)


def forced_lane_change_net(folder: Path) -> Path:
    """Z and A (2 lanes each): both of Z's lanes lead into A's right lane A_0 only, and only A's left lane
    A_1 continues into B (A_0 turns off to a side road S): a route Z, A, B must change lane on A."""
    nodes = {"z": (0.0, 0.0), "a": (200.0, 0.0), "b": (600.0, 0.0), "c": (900.0, 0.0), "s": (650.0, -200.0)}
    edges = [dict(id="Z", **{"from": "z"}, to="a", numLanes=2, speed=20),
             dict(id="A", **{"from": "a"}, to="b", numLanes=2, speed=20),
             dict(id="B", **{"from": "b"}, to="c", numLanes=1, speed=20),
             dict(id="S", **{"from": "b"}, to="s", numLanes=1, speed=20)]
    conns = [{"from": "Z", "to": "A", "fromLane": 0, "toLane": 0}, {"from": "Z", "to": "A", "fromLane": 1, "toLane": 0},
             {"from": "A", "to": "B", "fromLane": 1, "toLane": 0},
             {"from": "A", "to": "S", "fromLane": 0, "toLane": 0}]
    return write_net(folder, "forcedlc", nodes, edges, conns)


def s_bend_net(folder: Path, radius_m: float = 10.0, angle_deg: float = 60.0, step_m: float = 10.0,
               speed_mps: float = 12.0, lead_in_m: float = 120.0) -> Path:
    """An S-bend drawn as sparsely as OpenStreetMap draws one: a straight lead-in, a left arc and a right
    arc of ``radius_m`` and ``angle_deg`` each (a vertex every ``step_m``), 200 m straight on; edges
    e0..e3. Its smoothed curvature reverses within a few metres: at the lane speed the path's
    steady-state steering rate is above what a 0.7 rad/s actuator gives."""
    ang = math.radians(angle_deg)
    lead = np.c_[np.linspace(-lead_in_m, 0.0, 7), np.zeros(7)]
    a = np.linspace(-math.pi / 2, -math.pi / 2 + ang, max(int(ang * radius_m / step_m), 2) + 1)
    left = np.c_[radius_m * np.cos(a), radius_m + radius_m * np.sin(a)]
    c2 = left[-1] + radius_m * np.array([math.sin(ang), -math.cos(ang)])
    b = np.linspace(math.pi / 2 + ang, math.pi / 2, len(a))
    right = np.c_[c2[0] + radius_m * np.cos(b), c2[1] + radius_m * np.sin(b)]
    tail = np.c_[right[-1, 0] + np.linspace(0.0, 200.0, 9), np.full(9, right[-1, 1])]
    return write_chain(folder, "sbend", [lead, left, right, tail], speed_mps=speed_mps)


def cross_net(folder: Path, junction: str = "traffic_light", arm_m: float = 300.0, speed_mps: float = 13.89,
              phases: list[tuple[float, str]] | None = None, name: str = "cross",
              approach_radius_m: float = 0.0) -> Path:
    """A four-arm crossing: one-way roads W -> J -> E (edges WJ, JE; the main road, priority 2) and N -> J
    -> S (NJ, JS; priority 1), each arm ``arm_m`` long, one lane, ``speed_mps``. ``junction``:
    ``traffic_light`` (a signal; ``phases`` [(duration s, state)] its static programme, links 0-1 from NJ
    (straight, left), 2-3 from WJ (right, straight)) or ``priority`` (NJ yields to WJ: its links are
    ``m``). ``approach_radius_m`` > 0: WJ comes from the north and ends in a left-turning quarter circle of
    that radius that meets J heading east, so a stop at its line is in the curve."""
    folder.mkdir(parents=True, exist_ok=True)
    nod, edg, tll = (folder / f"{name}.{k}.xml" for k in ("nod", "edg", "tll"))
    r = approach_radius_m
    west = (-arm_m, 0.0) if r <= 0 else (-r, r + arm_m - 0.5 * math.pi * r)
    nod.write_text("<nodes>\n" + "".join(
        f'  <node id="{k}" x="{x:.1f}" y="{y:.1f}" type="{junction if k == "J" else "priority"}"/>\n'
        for k, (x, y) in {"W": west, "E": (arm_m, 0.0), "N": (0.0, arm_m), "S": (0.0, -arm_m),
                          "J": (0.0, 0.0)}.items()) + "</nodes>\n")
    shape = ""
    if r > 0:  # straight south, then the quarter circle around (0, r) from (-r, r) to J
        a = np.linspace(math.pi, 1.5 * math.pi, 46)
        pts = [west] + list(zip(r * np.cos(a), r + r * np.sin(a)))
        shape = ' shape="' + " ".join(f"{x:.3f},{y:.3f}" for x, y in pts) + '"'
    edg.write_text("<edges>\n" + "".join(
        f'  <edge id="{e}" from="{a}" to="{b}" numLanes="1" speed="{speed_mps}" priority="{p}"'
        f'{shape if e == "WJ" else ""}/>\n'
        for e, a, b, p in (("WJ", "W", "J", 2), ("JE", "J", "E", 2), ("NJ", "N", "J", 1), ("JS", "J", "S", 1)))
        + "</edges>\n")
    out = folder / f"{name}.net.xml"
    cmd = [sumolib.checkBinary("netconvert"), "-n", str(nod), "-e", str(edg), "-o", str(out),
           "--offset.disable-normalization", "true", "--no-turnarounds", "true", "--no-warnings", "true"]
    if phases:
        tll.write_text('<tlLogics>\n  <tlLogic id="J" type="static" programID="0" offset="0">\n' + "".join(
            f'    <phase duration="{d:g}" state="{s}"/>\n' for d, s in phases) + "  </tlLogic>\n</tlLogics>\n")
        cmd += ["--tllogic-files", str(tll)]
    subprocess.run(cmd, check=True, capture_output=True)
    return out
