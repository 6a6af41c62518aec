"""``lateral-study map``: a run on the map: the route on the road network coloured by the lateral error,
the failure point marked.

Draws a run folder (lateral-study run --out DIR) into DIR/map.png (every run with a plot writes it too).
"""

from __future__ import annotations

from pathlib import Path

from ..errors import UserError


def add_arguments(p) -> None:
    p.add_argument("run", metavar="RUN_DIR", type=Path, help="a run folder (timeseries.csv, summary.json)")
    p.add_argument("--out", type=Path, help="the figure (default RUN_DIR/map.png)")


def command(a) -> int:
    from ..runner import road_polygons, run_network_file
    from ..studies.mapview import map_run

    if not a.run.is_dir():
        raise UserError(f"{a.run} is not a folder: pass a run folder (lateral-study run --out DIR)")
    out = map_run(a.run, road_polygons(run_network_file(a.run)), a.out)
    print(f"wrote {out}")
    return 0
