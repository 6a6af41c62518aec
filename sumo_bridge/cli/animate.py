"""``lateral-study animate``: an MP4 (or GIF) of a run: the ego on the map with the traffic around it and its
lateral error.

Draws a run folder (lateral-study run --out DIR; a step-API run's folder too): a view that follows the ego
(the road, the ego, the vehicles recorded around it with run --record-neighbours, the last seconds of its
track coloured by e_y), beside e_y(t) with a cursor and the route. MP4 needs the video extra (pip install
"lateral-study[video]": imageio-ffmpeg, which ships ffmpeg); a .gif name writes a GIF with Pillow.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import UserError
from .common import add_quiet


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise UserError(f"--size expects WIDTHxHEIGHT in pixels, e.g. 1280x720, got {text!r}") from None
    return w, h


def add_arguments(p) -> None:
    p.add_argument("run", metavar="RUN_DIR", type=Path, help="a run folder (timeseries.csv, summary.json)")
    p.add_argument("--out", type=Path, help="the video: .mp4 (default RUN_DIR/animation.mp4) or .gif")
    p.add_argument("--overwrite", action="store_true", help="replace an existing video")
    p.add_argument("--fps", type=float, default=20.0, help="frames per second of video (default 20)")
    p.add_argument("--speed", type=float, default=1.0, help="simulated seconds per second of video (default 1)")
    p.add_argument("--start", type=float, dest="start_s", metavar="S", help="from this run time [s] (default 0)")
    p.add_argument("--end", type=float, dest="end_s", metavar="S", help="to this run time [s] (default the run's end)")
    p.add_argument("--radius", type=float, default=40.0, dest="radius_m", metavar="M",
                   help="half the width of the view that follows the ego [m] (default 40)")
    p.add_argument("--size", type=_size, default=(1280, 720), metavar="WxH", help="frame size (default 1280x720)")
    add_quiet(p)


def command(a) -> int:
    import time

    from ..runner import road_polygons, run_network_file
    from ..studies.animate import AnimationOptions, animate_run

    out = a.out or a.run / "animation.mp4"
    if out.exists() and not a.overwrite:
        raise UserError(f"{out} exists; pass --overwrite to replace it, or choose another --out")
    if not a.run.is_dir():
        raise UserError(f"{a.run} is not a folder: pass a run folder (lateral-study run --out DIR)")
    opts = AnimationOptions(fps=a.fps, speed=a.speed, start_s=a.start_s, end_s=a.end_s, radius_m=a.radius_m,
                            size_px=a.size)
    opts.check()
    if out.suffix.lower() == ".mp4":
        from ..studies.animate import ffmpeg_exe

        ffmpeg_exe()  # the video extra, before anything is drawn
    bar = None
    cb = None
    if not a.quiet:
        from tqdm import tqdm

        bar = tqdm(unit="frame", desc="animate", file=sys.stderr, leave=False, mininterval=0.5, disable=None)

        def cb(i, n):
            bar.total = n
            bar.n = i
            bar.refresh()

    t0 = time.perf_counter()
    try:
        info = animate_run(a.run, out, road_polygons(run_network_file(a.run)), opts, progress=cb)
    finally:
        if bar is not None:
            bar.close()
    w, h = info["size_px"]
    print(f"wrote {out}: {info['frames']} frames, {w}x{h}, {info['fps']:g} fps, in {time.perf_counter() - t0:.1f} s"
          + ("" if info["neighbours"] else " (no traffic recorded: run with --record-neighbours M to draw it)"))
    return 0
