"""``lateral-study batch``: run a study spec (base scenario x sweep) into DIR: runs.csv, runs/, manifest.json.

Run every run of a TOML study spec ([scenario] base, [sweep] Cartesian product, optional [[runs]]), one SUMO
per worker process.
"""

from __future__ import annotations

import sys

from ..errors import UserError
from ..package_data import resolve_toml
from .common import add_out, add_pool, out_path


def add_arguments(p) -> None:
    p.add_argument("spec", help="study spec TOML, or the name of a shipped one (traffic_density; "
                                "`lateral-study examples` lists them)")
    add_out(p, "batch/<spec name>", what="batch folder", overwrite="remove DIR's earlier batch and start afresh")
    add_pool(p, resume="continue DIR: skip the runs already complete and valid (the same spec only)")
    p.add_argument("--dry-run", action="store_true", help="print the run list and exit; runs nothing")
    p.add_argument("--backend", choices=["process", "dask"], default="process",
                   help="process (default): local worker processes; dask: a Dask distributed cluster")
    p.add_argument("--scheduler", help="Dask scheduler address (tcp://host:8786), or 'local' for a loopback "
                                       "LocalCluster of --workers processes")


def command(a) -> int:
    from ..studies.spec import format_run_list, load_study

    study = load_study(resolve_toml(a.spec, "studies"))  # every run is validated here, before anything starts
    if a.dry_run:
        print(format_run_list(study))
        return 0
    if a.scheduler and a.backend != "dask":
        raise UserError("--scheduler needs --backend dask")
    from ..studies.batch import run_batch

    out = out_path(a, "batch", study.path.stem)
    if out.exists() and not out.is_dir():
        raise UserError(f"output folder {out} is an existing file, not a folder")
    res = run_batch(study, out, workers=a.workers, backend=a.backend, scheduler=a.scheduler,
                    resume=a.resume, overwrite=a.overwrite, progress=not a.quiet, argv=sys.argv)
    done = res.n_runs - res.n_missing
    print(f"{study.name}: {done} of {res.n_runs} runs recorded ({res.n_skipped} skipped as complete, "
          f"{res.n_ran} run now), {res.n_failed} failed; wrote {out}/runs.csv")
    if res.interrupted:
        print(f"error: interrupted with {res.n_missing} run(s) missing; continue with --resume", file=sys.stderr)
        return 130
    return 0
