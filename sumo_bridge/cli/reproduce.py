"""``lateral-study reproduce``: run the paper's three tests (both configurations) into DIR: table.csv, runs/,
figures/, report.md.

Reproduce the paper's Section 4 tests (docs/model.md 5.2): feasibility check, as-stated and feasible variants,
paper and realistic configurations, one SUMO per worker process; traffic 0, seed 0.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import UserError
from ..package_data import check_out_dir
from .common import add_out, add_pool, out_path


def add_arguments(p) -> None:
    add_out(p, "reproduce", note="the committed reference is results/paper_reproduction")
    p.add_argument("--quick", action="store_true", help="shortened runs (3 s) of every test, for CI")
    p.add_argument("--runs-every", type=int, default=10, dest="runs_every",
                    help="keep every N-th SUMO step in runs/<name>.csv (default 10: 0.1 s; the steering "
                         "envelope keeps every step's min and max)")
    p.add_argument("--fair", type=Path, help="the fair comparison's folder, for the ranking at equal effort "
                                              "(default: a sibling folder fair_comparison of --out, if present)")
    p.add_argument("--report-only", action="store_true", dest="report_only",
                    help="redraw figures and report.md from DIR's CSVs; runs nothing")
    add_pool(p)


def command(a) -> int:
    from ..paper import runs as rep

    if a.runs_every < 1:
        raise UserError(f"--runs-every must be >= 1, got {a.runs_every}")
    out = check_out_dir(out_path(a, "reproduce"), refuse_nonempty=not (a.overwrite or a.report_only))
    if a.fair is not None and not (a.fair / "test" / "runs.csv").exists():
        raise UserError(f"--fair {a.fair}: no fair comparison there (test/runs.csv); run `lateral-study fair` first")
    if a.report_only:
        if not (out / "table.csv").exists():
            raise UserError(f"{out}/table.csv does not exist; run without --report-only first")
        res = rep.report(out, fair=a.fair)
        print(f"wrote {res['report']} and {len(res['figures'])} figures")
        return 0
    res = rep.reproduce(out, quick=a.quick, workers=a.workers, progress=not a.quiet, runs_every=a.runs_every,
                        fair=a.fair)
    print(f"{res['n_runs']} runs ({res['n_failed']} not completed) on {res['workers']} workers in "
          f"{res['wall_s']:.0f} s; wrote {out}/table.csv, runs/, figures/, report.md")
    return 0
