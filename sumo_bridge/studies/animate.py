"""An animation of a run: the ego on the map with the traffic around it and its lateral error.

``lateral-study animate RUN_DIR`` draws, per frame, a view that follows the ego (the road, the ego's
outline in red, the vehicles within the recorded radius in grey, the last seconds of its track coloured by
e_y), beside the lateral error e_y(t) of the whole run with a cursor and an overview of the route. It reads
only saved files: ``timeseries.csv``, ``summary.json``, ``scenario.json`` and, when the run recorded them
(``--record-neighbours``), ``neighbours.csv``; the road's outline polygons come from the caller.

Frames are rendered with matplotlib's Agg canvas and written as H.264 MP4 through the ffmpeg binary that
the ``imageio-ffmpeg`` wheel ships (``pip install "lateral-study[video]"``; no system ffmpeg needed), or as
a GIF through Pillow (matplotlib's own dependency) when the output name ends in ``.gif``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UserError
from .mapview import E_Y_CMAP, FAIL_COLOUR, read_run, ROAD_EDGE, ROAD_FACE, Track, bbox_of, e_y_norm, polys_in

EGO_COLOUR = "#ff2828"
"""The ego's colour (sumo-gui's ego colour of the run, 255/40/40)."""
TRAFFIC_COLOUR = "#5a6e8c"


@dataclass(frozen=True)
class AnimationOptions:
    """``fps`` frames per second of video; ``speed`` simulated seconds per video second; ``start_s`` /
    ``end_s`` the window of the run's time [s] (None: all of it); ``radius_m`` half the width of the
    following view [m]; ``trail_s`` the seconds of track drawn behind the ego; ``size_px`` the frame size
    (even numbers, for H.264)."""

    fps: float = 20.0
    speed: float = 1.0
    start_s: float | None = None
    end_s: float | None = None
    radius_m: float = 40.0
    trail_s: float = 5.0
    size_px: tuple[int, int] = (1280, 720)

    def check(self) -> None:
        if not (self.fps > 0 and math.isfinite(self.fps) and self.fps <= 120):
            raise UserError(f"--fps must be in (0, 120], got {self.fps:g}")
        if not (self.speed > 0 and math.isfinite(self.speed)):
            raise UserError(f"--speed must be > 0, got {self.speed:g}")
        if not (self.radius_m > 0 and math.isfinite(self.radius_m)):
            raise UserError(f"--radius must be > 0 m, got {self.radius_m:g}")
        w, h = self.size_px
        if w < 320 or h < 240 or w % 2 or h % 2:
            raise UserError(f"--size must be even and at least 320x240, got {w}x{h}")


def frame_times(t: np.ndarray, opts: AnimationOptions) -> np.ndarray:
    """The run times [s] of the frames: from the window's start to its end, ``speed / fps`` apart."""
    t0 = float(t[0]) if opts.start_s is None else max(float(t[0]), opts.start_s)
    t1 = float(t[-1]) if opts.end_s is None else min(float(t[-1]), opts.end_s)
    if not t1 > t0:
        raise UserError(f"the animation window [{t0:g}, {t1:g}] s holds no time of the run "
                        f"(it ran {float(t[0]):g} to {float(t[-1]):g} s)")
    dt = opts.speed / opts.fps
    return t0 + dt * np.arange(int(math.floor((t1 - t0) / dt + 1e-9)) + 1)


def _fit(x0: float, x1: float, y0: float, y1: float, aspect: float) -> tuple[float, float, float, float]:
    """Limits around the box (x0..x1, y0..y1) widened to the axes' width/height ``aspect`` in pixels, so
    one metre is as long across as up (equal scales without matplotlib adjusting the limits)."""
    w, h = x1 - x0, y1 - y0
    if w / max(h, 1e-9) < aspect:
        cx, w = 0.5 * (x0 + x1), h * aspect
        return cx - 0.5 * w, cx + 0.5 * w, y0, y1
    cy, h = 0.5 * (y0 + y1), w / aspect
    return x0, x1, cy - 0.5 * h, cy + 0.5 * h


def box_outline(x: float, y: float, psi: float, length: float, width: float) -> np.ndarray:
    """The four corners of a vehicle's body centred at (x, y) with yaw psi [rad]."""
    c, s = math.cos(psi), math.sin(psi)
    hl, hw = 0.5 * length, 0.5 * width
    local = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
    return np.c_[x + local[:, 0] * c - local[:, 1] * s, y + local[:, 0] * s + local[:, 1] * c]


class Neighbours:
    """``neighbours.csv`` grouped by recorded time, for the frame at any run time."""

    def __init__(self, df=None):
        self.times = np.zeros(0)
        self.groups: list[np.ndarray] = []
        if df is None or len(df) == 0:
            return
        arr = df[["t_s", "x_m", "y_m", "psi_rad", "length_m", "width_m"]].to_numpy(float)
        times, starts = np.unique(arr[:, 0], return_index=True)
        bounds = list(starts) + [len(arr)]
        self.times = times
        self.groups = [arr[bounds[i]:bounds[i + 1], 1:] for i in range(len(times))]

    def at(self, t: float) -> np.ndarray:
        """The vehicles recorded last at or before ``t`` (within one recording period), rows of x, y, psi,
        length, width."""
        if not len(self.times):
            return np.zeros((0, 5))
        i = int(np.searchsorted(self.times, t + 1e-9, side="right")) - 1
        if i < 0 or t - self.times[i] > 0.5:
            return np.zeros((0, 5))
        return self.groups[i]


class _Frames:
    """The figure of an animation and its per-frame update."""

    def __init__(self, ts, summary: dict, scenario: dict, polys, neighbours: Neighbours, opts: AnimationOptions):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import LineCollection, PolyCollection
        from matplotlib.figure import Figure
        from matplotlib.patches import Polygon

        self.opts = opts
        self.t = np.asarray(ts["t_s"], float)
        self.x, self.y = np.asarray(ts["x_m"], float), np.asarray(ts["y_m"], float)
        self.psi, self.e_y = np.asarray(ts["psi_rad"], float), np.asarray(ts["e_y_m"], float)
        self.vx = np.asarray(ts["vx_mps"], float)
        self.gap = np.asarray(ts["leader_gap_m"], float) if "leader_gap_m" in ts else np.full(len(self.t), np.nan)
        veh = scenario.get("vehicle") or {}
        self.length = float(veh.get("length_m", 4.6))
        self.width = float(veh.get("width_m", 1.8))
        # the body centre is ahead of the CG by (CG-to-front-bumper - length / 2)
        self.ahead = float(veh.get("cog_to_bumper_m", 0.5 * self.length)) - 0.5 * self.length
        self.neigh = neighbours
        dt_row = float(np.median(np.diff(self.t))) if len(self.t) > 1 else 0.01
        self.trail_every = max(1, int(round(0.05 / max(dt_row, 1e-6))))
        track = Track.of("", ts, summary)
        self.track = track
        self.norm = e_y_norm([track])
        self.polys = list(polys)
        b = np.array([[p[:, 0].min(), p[:, 1].min(), p[:, 0].max(), p[:, 1].max()] for p in self.polys]) \
            if self.polys else np.zeros((0, 4))
        self.poly_bounds = b
        w, h = opts.size_px
        dpi = 100.0
        fig = self.fig = Figure(figsize=(w / dpi, h / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(fig)
        self.ax = fig.add_axes((0.01, 0.06, 0.56, 0.88))
        self.ax_e = fig.add_axes((0.64, 0.58, 0.34, 0.34))
        self.ax_o = fig.add_axes((0.64, 0.07, 0.34, 0.40))
        ax = self.ax
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_facecolor("#f4f6f0")
        self.road = PolyCollection([], facecolors=ROAD_FACE, edgecolors=ROAD_EDGE, linewidths=0.5, zorder=0)
        ax.add_collection(self.road)
        self.trail_outline, = ax.plot([], [], color="k", lw=4.6, zorder=1.9, solid_capstyle="round")
        self.trail = LineCollection([], cmap=E_Y_CMAP, norm=self.norm, linewidths=3.0, zorder=2)
        ax.add_collection(self.trail)
        self.others = PolyCollection([], facecolors=TRAFFIC_COLOUR, edgecolors="k", linewidths=0.5, zorder=3)
        ax.add_collection(self.others)
        self.ego = Polygon(np.zeros((4, 2)), closed=True, fc=EGO_COLOUR, ec="k", lw=0.8, zorder=4)
        ax.add_patch(self.ego)
        self.label = ax.text(0.02, 0.98, "", transform=ax.transAxes, va="top", ha="left", fontsize=11,
                             family="monospace", bbox=dict(fc="white", ec="0.7", alpha=0.85), zorder=6)
        title = f"{summary.get('controller', '')} [{summary.get('config', '')}] on {summary.get('network', '')}"
        fig.text(0.01, 0.965, title, fontsize=12, ha="left", va="center")
        ae = self.ax_e
        ae.plot(self.t, self.e_y * 100.0, lw=1.0, color="k")
        ae.axhline(0.0, color="0.6", lw=0.6)
        ae.set_xlabel("t [s]", fontsize=9)
        ae.set_ylabel("e_y [cm]", fontsize=9)
        ae.tick_params(labelsize=8)
        ae.grid(alpha=0.3)
        ae.set_title("lateral error (CG)", fontsize=10)
        self.cursor = ae.axvline(self.t[0], color=EGO_COLOUR, lw=1.2)
        self.dot_e, = ae.plot([self.t[0]], [self.e_y[0] * 100.0], "o", color=EGO_COLOUR, ms=5)
        ao = self.ax_o
        box = bbox_of([track], margin_m=20.0)
        ao.add_collection(PolyCollection(polys_in(self.polys, box), facecolors=ROAD_FACE, edgecolors="none",
                                         zorder=0))
        ao.plot(track.x_m, track.y_m, lw=1.0, color="0.3", zorder=1)
        if track.fail_xy is not None:
            ao.plot(*track.fail_xy, marker="X", ms=9, color=FAIL_COLOUR, mec="k", zorder=3)
        ao.set_xlim(*_fit(box[0], box[2], box[1], box[3], 0.34 * w / (0.40 * h))[:2])
        ao.set_ylim(*_fit(box[0], box[2], box[1], box[3], 0.34 * w / (0.40 * h))[2:])
        ao.set_xticks([])
        ao.set_yticks([])
        ao.set_title("route", fontsize=10)
        self.dot_o, = ao.plot([self.x[0]], [self.y[0]], "o", color=EGO_COLOUR, mec="k", ms=6, zorder=4)
        # blitting: everything but these is drawn once, into the background every frame starts from
        self.dynamic = (self.road, self.trail_outline, self.trail, self.others, self.ego, self.label, self.cursor, self.dot_e, self.dot_o)
        for a in self.dynamic:
            a.set_animated(True)
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(fig.bbox)

    def draw(self, tf: float) -> np.ndarray:
        """Render the frame at run time ``tf``; returns its RGB pixels (h, w, 3) uint8."""
        o = self.opts
        i = min(int(np.searchsorted(self.t, tf + 1e-9, side="right")) - 1, len(self.t) - 1)
        i = max(i, 0)
        x, y, psi = self.x[i], self.y[i], self.psi[i]
        cx, cy = x + self.ahead * math.cos(psi), y + self.ahead * math.sin(psi)
        w, h = o.size_px
        rx = o.radius_m
        ry = rx * (0.88 * h) / (0.56 * w)
        self.ax.set_xlim(cx - rx, cx + rx)
        self.ax.set_ylim(cy - ry, cy + ry)
        b = self.poly_bounds
        if len(b):
            vis = (b[:, 2] >= cx - rx) & (b[:, 0] <= cx + rx) & (b[:, 3] >= cy - ry) & (b[:, 1] <= cy + ry)
            self.road.set_verts([self.polys[k] for k in np.flatnonzero(vis)])
        self.ego.set_xy(box_outline(cx, cy, psi, self.length, self.width))
        j0 = max(int(np.searchsorted(self.t, tf - o.trail_s)), 0)
        # the trail every 0.05 s (a segment per SUMO step would be 500 paths a frame), ending at the ego
        idx = np.unique(np.r_[np.arange(j0, i + 1, self.trail_every), i])
        pts = np.c_[self.x[idx], self.y[idx]]
        self.trail_outline.set_data(pts[:, 0], pts[:, 1])
        if len(pts) >= 2:
            self.trail.set_segments(np.stack([pts[:-1], pts[1:]], axis=1))
            self.trail.set_array(0.5 * (self.e_y[idx[:-1]] + self.e_y[idx[1:]]))
        else:
            self.trail.set_segments([])
        nb = self.neigh.at(tf)
        self.others.set_verts([box_outline(*r) for r in nb])
        gap = self.gap[i]
        self.label.set_text(f"t   {self.t[i]:7.2f} s\nv   {self.vx[i] * 3.6:7.1f} km/h\ne_y {self.e_y[i] * 100:+7.1f} cm"
                            + (f"\ngap {gap:7.1f} m" if gap == gap else "")
                            + (f"\nnear {len(nb):4d} vehicles" if self.neigh.times.size else ""))
        self.cursor.set_xdata([self.t[i], self.t[i]])
        self.dot_e.set_data([self.t[i]], [self.e_y[i] * 100.0])
        self.dot_o.set_data([x], [y])
        self.canvas.restore_region(self.background)
        for a in self.dynamic:
            a.axes.draw_artist(a)
        return np.asarray(self.canvas.buffer_rgba())[:, :, :3].copy()


def ffmpeg_exe() -> str:
    """The ffmpeg binary of the ``imageio-ffmpeg`` wheel; a UserError that says how to install it if the
    extra is missing."""
    try:
        import imageio_ffmpeg
    except ImportError:
        raise UserError("an MP4 needs the video extra: pip install \"lateral-study[video]\" (imageio-ffmpeg, "
                        "which ships ffmpeg); or write a GIF: --out animation.gif") from None
    return imageio_ffmpeg.get_ffmpeg_exe()


def write_animation(ts, summary: dict, scenario: dict, polys, out: Path, opts: AnimationOptions,
                    neighbours_df=None, progress=None) -> dict:
    """Render the frames and write ``out`` (``.mp4``: H.264 through imageio-ffmpeg; ``.gif``: Pillow).
    Returns {"path", "frames", "size_px", "fps"}. ``progress(i, n)`` is called after each frame."""
    opts.check()
    out = Path(out)
    kind = out.suffix.lower()
    if kind not in (".mp4", ".gif"):
        raise UserError(f"an animation is written as .mp4 or .gif, not {out.name!r}")
    times = frame_times(np.asarray(ts["t_s"], float), opts)
    frames = _Frames(ts, summary, scenario, polys, Neighbours(neighbours_df), opts)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.part{out.suffix}")
    try:
        if kind == ".mp4":
            _write_mp4(frames, times, tmp, opts, progress)
        else:
            _write_gif(frames, times, tmp, opts, progress)
        tmp.replace(out)
    finally:
        tmp.unlink(missing_ok=True)
    return {"path": out, "frames": len(times), "size_px": opts.size_px, "fps": opts.fps}


def _write_mp4(frames: _Frames, times, path: Path, opts: AnimationOptions, progress) -> None:
    import imageio_ffmpeg

    ffmpeg_exe()
    w, h = opts.size_px
    writer = imageio_ffmpeg.write_frames(str(path), (w, h), fps=opts.fps, codec="libx264", pix_fmt_out="yuv420p",
                                         quality=7, macro_block_size=2, ffmpeg_log_level="error",
                                         output_params=["-preset", "veryfast", "-movflags", "+faststart"])
    writer.send(None)
    try:
        for k, tf in enumerate(times):
            writer.send(np.ascontiguousarray(frames.draw(float(tf))))
            if progress is not None:
                progress(k + 1, len(times))
    finally:
        writer.close()


def _write_gif(frames: _Frames, times, path: Path, opts: AnimationOptions, progress) -> None:
    from PIL import Image

    imgs = []
    for k, tf in enumerate(times):
        imgs.append(Image.fromarray(frames.draw(float(tf))).quantize(colors=128, method=Image.Quantize.MEDIANCUT))
        if progress is not None:
            progress(k + 1, len(times))
    imgs[0].save(path, save_all=True, append_images=imgs[1:], duration=int(round(1000.0 / opts.fps)), loop=0,
                 optimize=False)


def vehicle_dims(scenario: dict) -> dict:
    """The ego's length, width and CG-to-front-bumper distance [m] from a run's ``scenario.json`` (its
    vehicle overrides on the default vehicle)."""
    from vehiclemodel.params import VehicleParams

    try:
        v = VehicleParams(**(scenario.get("vehicle") or {}))
    except (TypeError, ValueError):
        v = VehicleParams()
    return {"length_m": v.length_m, "width_m": v.width_m, "cog_to_bumper_m": v.cog_to_bumper_m}


def animate_run(run_dir: Path, out: Path, polys, opts: AnimationOptions | None = None, progress=None) -> dict:
    """``lateral-study animate RUN_DIR``: the animation of a run folder (:func:`write_animation`), with
    ``polys`` the road's outline polygons. Returns its info and whether traffic was recorded."""
    ts, summary, scenario, neighbours = read_run(run_dir)
    info = write_animation(ts, summary, {**scenario, "vehicle": vehicle_dims(scenario)}, polys, out,
                           opts or AnimationOptions(), neighbours, progress)
    info["neighbours"] = neighbours is not None
    return info


__all__ = ["AnimationOptions", "read_run", "animate_run", "vehicle_dims", "write_animation", "frame_times", "box_outline", "Neighbours", "ffmpeg_exe",
           "EGO_COLOUR"]
