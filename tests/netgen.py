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
