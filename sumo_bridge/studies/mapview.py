"""A run on the map: the road network, the driven route coloured by the lateral error, the failure point.

Drawn from saved files only (a run folder's ``timeseries.csv`` and ``summary.json``) and the road's outline
polygons, which the caller reads from the network file (``sumo_bridge.sumo.netshapes``): this module draws,
it never reads a network. matplotlib's object API (no pyplot state, no backend switched).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UserError

ROAD_FACE = "#d9d9d9"
ROAD_EDGE = "#bdbdbd"
FAIL_COLOUR = "#d62728"
E_Y_CMAP = "RdYlBu_r"
"""The colours of e_y: blue right of the path, yellow on it, red left of it (yellow stands out on the grey road)."""


@dataclass(frozen=True)
class Track:
    """One run's drive for a map: ``x_m, y_m`` of the CG per SUMO step, ``e_y_m`` the lateral error,
    ``t_s`` the time, its ``label``, and where it failed (``fail_xy`` None: it completed) and why."""

    label: str
    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    e_y_m: np.ndarray
    fail_xy: tuple[float, float] | None = None
    fail_text: str = ""

    @classmethod
    def of(cls, label: str, ts, summary: dict) -> "Track":
        """From a time-series table (pandas or a mapping of columns) and the run's summary."""
        t, x, y, e = (np.asarray(ts[c], float) for c in ("t_s", "x_m", "y_m", "e_y_m"))
        ok = np.isfinite(x) & np.isfinite(y)
        t, x, y, e = t[ok], x[ok], y[ok], e[ok]
        fail, text = None, ""
        if summary and summary.get("completed") is False and len(x):
            fail = (float(x[-1]), float(y[-1]))
            ft = summary.get("failure_time_s")
            when = f" at t = {ft:.2f} s" if isinstance(ft, (int, float)) and math.isfinite(ft) else ""
            text = f"{summary.get('end_reason', 'failed')}{when}"
        return cls(label, t, x, y, e, fail, text)


def bbox_of(tracks: list[Track], margin_m: float = 30.0) -> tuple[float, float, float, float]:
    """The box around every track, ``margin_m`` wider on each side, with an aspect no flatter than 1:3."""
    xs = np.concatenate([t.x_m for t in tracks]) if tracks else np.zeros(1)
    ys = np.concatenate([t.y_m for t in tracks]) if tracks else np.zeros(1)
    x0, x1, y0, y1 = xs.min() - margin_m, xs.max() + margin_m, ys.min() - margin_m, ys.max() + margin_m
    w, h = x1 - x0, y1 - y0
    if h < w / 3:
        y0, y1 = 0.5 * (y0 + y1) - w / 6, 0.5 * (y0 + y1) + w / 6
    elif w < h / 3:
        x0, x1 = 0.5 * (x0 + x1) - h / 6, 0.5 * (x0 + x1) + h / 6
    return float(x0), float(y0), float(x1), float(y1)


def polys_in(polys, box) -> list[np.ndarray]:
    """The polygons that overlap ``box`` = (x0, y0, x1, y1)."""
    x0, y0, x1, y1 = box
    out = []
    for p in polys:
        if len(p) and p[:, 0].max() >= x0 and p[:, 0].min() <= x1 and p[:, 1].max() >= y0 and p[:, 1].min() <= y1:
            out.append(p)
    return out


def draw_road(ax, polys, box) -> None:
    """The road (lane outlines and junction areas) inside ``box``, light grey, under everything else."""
    from matplotlib.collections import PolyCollection

    shown = polys_in(polys, box)
    if shown:
        ax.add_collection(PolyCollection(shown, facecolors=ROAD_FACE, edgecolors=ROAD_EDGE, linewidths=0.3,
                                         zorder=0))
    ax.set_xlim(box[0], box[2])
    ax.set_ylim(box[1], box[3])
    ax.set_aspect("equal", adjustable="box")


def mark_failure(ax, track: Track, colour: str = FAIL_COLOUR) -> None:
    """A cross where the run stopped without completing, with why and when."""
    if track.fail_xy is None:
        return
    x, y = track.fail_xy
    ax.plot([x], [y], marker="X", ms=11, color=colour, mec="k", mew=0.8, zorder=5, linestyle="none")
    ax.annotate(track.fail_text, (x, y), xytext=(6, 6), textcoords="offset points", fontsize=8, color=colour,
                zorder=6)


def e_y_norm(tracks: list[Track]):
    """A symmetric colour scale of e_y over the tracks [m] (at least +-1 cm)."""
    from matplotlib.colors import Normalize

    m = max([float(np.nanmax(np.abs(t.e_y_m))) for t in tracks if len(t.e_y_m)] + [0.01])
    return Normalize(-m, m)


def map_figure(tracks: list[Track], polys, title: str, coloured: bool = True, size_in=None):
    """The map of one run (``coloured``: its route coloured by e_y, with a colour bar) or of several (one
    colour per run, a legend); failure points marked. Returns the matplotlib Figure."""
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure

    box = bbox_of(tracks)
    if size_in is None:  # as tall as the map is, for a 9-inch width (the colour bar beside it)
        size_in = (9.0, min(9.0, max(4.0, 7.0 * (box[3] - box[1]) / max(box[2] - box[0], 1e-9) + 1.2)))
    fig = Figure(figsize=size_in, layout="constrained")
    ax = fig.add_subplot()
    draw_road(ax, polys, box)
    if coloured:
        norm = e_y_norm(tracks)
        for t in tracks:
            pts = np.c_[t.x_m, t.y_m]
            seg = np.stack([pts[:-1], pts[1:]], axis=1)
            ax.plot(t.x_m, t.y_m, color="k", lw=5.0, zorder=2.9, solid_capstyle="round")  # an outline: e_y ~ 0 is pale
            lc = LineCollection(seg, cmap=E_Y_CMAP, norm=norm, linewidths=3.6, zorder=3)
            lc.set_array(0.5 * (t.e_y_m[:-1] + t.e_y_m[1:]))
            ax.add_collection(lc)
        fig.colorbar(lc, ax=ax, shrink=0.6, label="e_y [m] (left of the path > 0)")
    else:
        for k, t in enumerate(tracks):
            ax.plot(t.x_m, t.y_m, lw=1.6, color=f"C{k % 10}", label=t.label, zorder=3)
        ax.legend(loc="best", fontsize=8)
    for k, t in enumerate(tracks):
        if len(t.x_m):
            ax.plot([t.x_m[0]], [t.y_m[0]], "o", ms=6, color="#2ca02c", mec="k", mew=0.6, zorder=4)
        mark_failure(ax, t, FAIL_COLOUR if coloured else f"C{k % 10}")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title, fontsize=10, wrap=True)
    return fig


def save_map(tracks: list[Track], polys, out: Path, title: str, coloured: bool = True, dpi: int = 110) -> Path:
    """:func:`map_figure`, saved as ``out`` (PNG)."""
    fig = map_figure(tracks, polys, title, coloured)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    return out


def run_title(summary: dict) -> str:
    """``controller [config] on network: completed`` or ``... FAILED at t = 12.34 s: reason``."""
    head = f"{summary.get('controller', '')} [{summary.get('config', '')}] on {summary.get('network', '')}"
    if summary.get("completed", True):
        return head + ": completed"
    ft = summary.get("failure_time_s")
    when = f" at t = {ft:.2f} s" if isinstance(ft, (int, float)) and math.isfinite(ft) else ""
    return head + f": FAILED{when}: {summary.get('failure_reason', '')}"


def read_run(run_dir: Path):
    """(time series, summary, scenario, neighbours or None) of a run folder; a UserError naming what is
    missing."""
    import json

    import pandas as pd

    run_dir = Path(run_dir)
    if not (run_dir / "timeseries.csv").is_file() or not (run_dir / "summary.json").is_file():
        raise UserError(f"{run_dir} is not a run folder (timeseries.csv and summary.json): pass the folder "
                        "`lateral-study run --out` wrote")
    ts = pd.read_csv(run_dir / "timeseries.csv")
    if len(ts) < 2:
        raise UserError(f"{run_dir}/timeseries.csv has fewer than two rows: nothing to draw")
    summary = json.loads((run_dir / "summary.json").read_text())
    sc_path = run_dir / "scenario.json"
    scenario = json.loads(sc_path.read_text()) if sc_path.is_file() else {}
    nb = run_dir / "neighbours.csv"
    neighbours = pd.read_csv(nb) if nb.is_file() else None
    return ts, summary, scenario, neighbours


def map_run(run_dir: Path, polys, out: Path | None = None) -> Path:
    """``lateral-study map RUN_DIR``: the map of a run folder (``map.png`` in it unless ``out``)."""
    ts, summary, _scenario, _nb = read_run(run_dir)
    out = Path(out) if out is not None else Path(run_dir) / "map.png"
    return save_map([Track.of("", ts, summary)], polys, out, run_title(summary))


__all__ = ["read_run", "map_run", "Track", "map_figure", "save_map", "draw_road", "bbox_of", "run_title", "e_y_norm", "mark_failure"]
