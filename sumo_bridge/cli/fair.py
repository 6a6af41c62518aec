"""``lateral-study fair``: a fair comparison in one command: tune every law with several seeds at several
effort budgets, evaluate every end point on held-back scenarios, Monte Carlo, ablations, report.md.

Fair controller comparison (sumo_bridge/studies/fair.py): the stages tune, test, monte_carlo, ablations and
report of a spec such as networks/studies/fair_comparison.toml; each stage resumable (--resume continues an
interrupted stage, --stages runs a subset).
"""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import UserError
from ..package_data import check_out_dir, resolve_toml
from .common import add_out, add_pool, out_path


def add_arguments(p) -> None:
    p.add_argument("spec", type=Path, help="fair-comparison spec TOML")
    add_out(p, "fair/<study name>", overwrite=None)
    p.add_argument("--stages", help="comma-separated stages to run (default all: tune,test,monte_carlo,"
                                     "ablations,report)")
    add_pool(p, resume="continue OUT: finished runs and candidates are kept", quiet="no progress bars")


def command(a) -> int:
    from ..studies.fair import STAGES, load_fair_spec, run_fair

    spec = load_fair_spec(resolve_toml(a.spec, "studies"))
    stages = tuple(s.strip() for s in a.stages.split(",")) if a.stages else STAGES
    bad = [s for s in stages if s not in STAGES]
    if bad:
        raise UserError(f"--stages: unknown stage(s) {bad}; stages: {', '.join(STAGES)}")
    # run_fair refuses a folder that holds a comparison unless --resume
    out = check_out_dir(out_path(a, "fair", spec.name))
    res = run_fair(spec, out, workers=a.workers, resume=a.resume, progress=not a.quiet, stages=stages,
                   argv=sys.argv)
    for stage in ("test", "monte_carlo", "ablations"):
        if stage in res:
            r = res[stage]
            print(f"{stage}: {r.n_runs - r.n_missing} of {r.n_runs} runs recorded ({r.n_failed} not completed)")
            if r.interrupted:
                print("error: interrupted; continue with --resume", file=sys.stderr)
                return 130
    if "report" in res:
        print(f"wrote {res['report']}")
    return 0
