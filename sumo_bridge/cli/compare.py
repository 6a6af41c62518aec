"""``lateral-study compare``: summaries side by side and overlay figures (e_y, y_L, steering, speed) of run
folders and batch runs.

Compare runs you already have: run folders (lateral-study run), batch folders (every run with results) and
batch runs (BATCH/runs/<run_id or name>). Writes compare.csv, compare.md and figures/<q>_vs_<x>.png.
"""

from __future__ import annotations

from ..errors import UserError
from ..package_data import check_out_dir
from .common import add_no_plot, add_out, out_path


def add_arguments(p) -> None:
    p.add_argument("runs", nargs="*", metavar="RUN_DIR", help="run folder, batch folder or BATCH/runs/<run_id or name>")
    p.add_argument("--by", help="comma-separated column(s) that label and colour the runs (a scenario field such "
                                "as controller or vehicle.mass_kg, or a summary metric); default: the fields in "
                                "which the runs differ")
    p.add_argument("--x", choices=["t", "s"], default="t", help="x axis of the overlays: t (time, default) or s "
                                                                "(arc length)")
    add_out(p, "compare")
    add_no_plot(p, "table only")


def command(a) -> int:
    from ..studies.compare import compare

    if not a.runs:
        raise UserError("compare needs at least one run folder, batch folder or batch run (BATCH/runs/NAME)")
    out = check_out_dir(out_path(a, "compare"), refuse_nonempty=not a.overwrite)
    res = compare(a.runs, out, by=a.by.split(",") if a.by else [], x=a.x, plot=not a.no_plot)
    print(res["markdown"], end="")
    print(f"{len(res['runs'])} run(s); wrote {res['csv']}, {res['md']}"
          + (f", {len(res['figures'])} figures in {out / 'figures'}" if res["figures"] else ""))
    return 0
