"""``lateral-study table``: grouped statistics of a batch folder or a folder of run folders (CSV, markdown,
box-plot figure).

Per group: n, failures, mean, std, median, a seeded bootstrap 95 % interval of the mean, p95 and max of the
lateral-error, effort and chattering metrics; optionally a paired comparison of two groups over matched runs
(--paired), or a clustered one (--paired with --cluster, and --replicate).
"""

from __future__ import annotations

from pathlib import Path

from ..errors import UserError
from .common import add_no_plot


def add_arguments(p) -> None:
    p.add_argument("dir", type=Path, help="batch folder holding runs.csv, or a folder of run folders (lateral-study "
                                          "run --out DIR/NAME, the step API's Env(out=DIR/NAME))")
    p.add_argument("--by", default="controller", help="comma-separated runs.csv columns (default controller)")
    p.add_argument("--metric", default="max_abs_e_y_m",
                   help="the metric of the box plot and of --paired (default max_abs_e_y_m)")
    p.add_argument("--columns", help="metrics shown in the markdown table (default rms_y_l_m,max_abs_e_y_m,"
                                     "rms_delta_fb_rate_radps); the CSV has them all")
    p.add_argument("--paired", metavar="A,B", help="compare two values of the first --by column over matched "
                                                   "runs: median ratio A/B with its CI, Wilcoxon signed-rank p")
    p.add_argument("--pair-on", dest="pair_on", metavar="COLS",
                   help="columns that match a run of A to one of B (default: every column whose values are "
                        "the same set in both groups, e.g. scenario, draw, seed)")
    p.add_argument("--cluster", metavar="COL", help="with --paired: the clustered comparison instead; runs that "
                                                     "share COL (e.g. test: a scenario's noise variants) are one "
                                                     "cluster; geometric-mean ratio, two-level bootstrap interval, "
                                                     "signed-rank test of the cluster log ratios, failures apart")
    p.add_argument("--replicate", metavar="COL", help="with --cluster: the column naming independent replicates "
                                                       "of each group (e.g. gains_id or tune_seed), resampled too")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap resampling (default 0)")
    add_no_plot(p, "skip the figure")


def _names(text: str | None) -> list[str] | None:
    return [c.strip() for c in text.split(",") if c.strip()] if text else None


def command(a) -> int:
    from ..studies.table import make_table

    paired = None
    if a.paired:
        parts = [x.strip() for x in a.paired.split(",")]
        if len(parts) != 2 or not all(parts):
            raise UserError(f"--paired expects A,B (two values of the first --by column), got {a.paired!r}")
        paired = (parts[0], parts[1])
    res = make_table(a.dir, a.by.split(","), plot=not a.no_plot, metric=a.metric, columns=_names(a.columns),
                     paired_with=paired, pair_on=_names(a.pair_on), seed=a.seed, cluster=a.cluster,
                     replicate=a.replicate)
    print(res["markdown"], end="")
    if paired:
        print(res["paired_md"], end="")
    print(f"wrote {res['csv']}, {res['md']}" + (f", {res['png']}" if "png" in res else "")
          + (f", {res['paired_csv']}" if paired else ""))
    return 0
