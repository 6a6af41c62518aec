"""The drawable geometry of a SUMO network: lane outlines and junction areas, for map views and animations.

Read straight from the ``.net.xml`` (or ``.net.xml.gz``) with a streaming XML parser: no sumolib network
object is built (that takes seconds on a city network), only the shapes, as numpy arrays in the network's
x/y frame (the frame of the time series' ``x_m, y_m``).
"""

from __future__ import annotations

import gzip
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class NetShapes:
    """``lanes``: (centre line (n, 2), width [m]) of every lane a vehicle drives on (internal junction lanes
    excluded: ``junctions`` cover them); ``junctions``: the outline polygons (n, 2) of the junctions;
    ``lane_edges``: the edge id of each lane (the same order as ``lanes``)."""

    lanes: tuple[tuple[np.ndarray, float], ...]
    junctions: tuple[np.ndarray, ...]
    lane_edges: tuple[str, ...]

    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) of every lane."""
        pts = np.vstack([c for c, _w in self.lanes]) if self.lanes else np.zeros((1, 2))
        return float(pts[:, 0].min()), float(pts[:, 1].min()), float(pts[:, 0].max()), float(pts[:, 1].max())

    def outlines(self, edges: set[str] | None = None) -> list[np.ndarray]:
        """Each lane's outline polygon (its centre line offset by half its width on both sides), of the
        lanes of ``edges`` only if given."""
        out = []
        for (c, w), e in zip(self.lanes, self.lane_edges):
            if edges is None or e in edges:
                out.append(lane_outline(c, w))
        return out


def _points(shape: str) -> np.ndarray:
    pts = [tuple(float(v) for v in p.split(",")[:2]) for p in shape.split()]
    return np.asarray(pts, dtype=float).reshape(-1, 2)


def lane_outline(centre: np.ndarray, width_m: float) -> np.ndarray:
    """The polygon of a lane: its centre line offset by +-width/2 along the normals (the mean of the two
    segment normals at an inner point)."""
    c = np.asarray(centre, float)
    if len(c) < 2:
        return c
    d = np.diff(c, axis=0)
    n = np.c_[-d[:, 1], d[:, 0]]
    n /= np.maximum(np.hypot(n[:, 0], n[:, 1]), 1e-12)[:, None]
    normals = np.vstack([n[:1], 0.5 * (n[:-1] + n[1:]), n[-1:]])
    normals /= np.maximum(np.hypot(normals[:, 0], normals[:, 1]), 1e-12)[:, None]
    h = 0.5 * width_m
    return np.vstack([c + h * normals, (c - h * normals)[::-1]])


def read_net_shapes(net_file: Path) -> NetShapes:
    """The lanes and junctions of a SUMO network file."""
    net_file = Path(net_file)
    opener = gzip.open if net_file.suffix == ".gz" else open
    lanes, edges, junctions = [], [], []
    edge_id, internal = "", False
    with opener(net_file, "rb") as fh:
        for event, el in ET.iterparse(fh, events=("start", "end")):
            tag = el.tag
            if event == "start":
                if tag == "edge":
                    edge_id, internal = el.get("id", ""), el.get("function") == "internal"
                continue
            if tag == "lane" and not internal and el.get("shape"):
                lanes.append((_points(el.get("shape")), float(el.get("width", 3.2))))
                edges.append(edge_id)
            elif tag == "junction" and el.get("type") != "internal" and el.get("shape"):
                pts = _points(el.get("shape"))
                if len(pts) >= 3:
                    junctions.append(pts)
            if tag in ("edge", "junction", "connection", "tlLogic", "request"):
                el.clear()
    return NetShapes(tuple(lanes), tuple(junctions), tuple(edges))


_CACHE: dict[tuple, NetShapes] = {}


def net_shapes(net_file: Path) -> NetShapes:
    """:func:`read_net_shapes`, memoised in this process by the file's path and modification time."""
    p = Path(net_file).resolve()
    key = (str(p), p.stat().st_mtime_ns)
    hit = _CACHE.get(key)
    if hit is None:
        hit = _CACHE[key] = read_net_shapes(p)
    return hit


__all__ = ["NetShapes", "read_net_shapes", "net_shapes", "lane_outline"]
