"""``lateral-study tune``: tune controllers to one effort budget on a training set (differential evolution):
gains TOML per controller, evaluations.csv, convergence plot.

Equal-effort tuning (sumo_bridge/studies/tune.py): for each controller of the spec's [tune] table, minimise
the training cost subject to the budget of one effort measure ([[tune.measure]]) and the law's discrete-time
bound. A spec with several seeds ([tune] seeds), budgets ([[tune.measure]] budgets) or a polish
([tune] polish_maxfev) tunes every controller x budget x seed (sumo_bridge/studies/replicates.py):
endpoints.csv, a gains TOML per end point.
"""

from __future__ import annotations

from pathlib import Path

from ..package_data import check_out_dir, resolve_toml
from .common import add_out, add_pool, out_path


def add_arguments(p) -> None:
    p.add_argument("spec", type=Path, help="spec TOML with [scenario] and [tune], e.g. "
                                            "networks/studies/fair_comparison.toml")
    add_out(p, "tune/<study>", note="the measure's results go to OUT/<measure>/", overwrite=None)
    p.add_argument("--measure", help="the [[tune.measure]] to budget (default: the first)")
    p.add_argument("--controllers", help="comma-separated subset of [tune] controllers")
    p.add_argument("--no-early-stop", dest="early_stop", action="store_false",
                   help="run every candidate's training runs to the end (by default a candidate whose cost "
                        "can no longer beat the one it competes with is stopped: the same tuned gains, "
                        "docs/studies.md)")
    add_pool(p, resume="continue OUT/<measure>/ from its journal")


def command(a) -> int:
    from ..studies.tune import load_tune_spec, run_tune

    spec = load_tune_spec(resolve_toml(a.spec, "studies"))
    ctrls = [c.strip() for c in a.controllers.split(",") if c.strip()] if a.controllers else None
    # run_tune refuses a measure's folder that holds a tune unless --resume (several measures share OUT)
    out = check_out_dir(out_path(a, "tune", spec.name))
    if spec.is_replicated(a.measure):
        return _replicated(a, spec, out, ctrls)
    res = run_tune(spec, out, measure=a.measure, controllers=ctrls, workers=a.workers, resume=a.resume,
                   progress=not a.quiet, early_stop=a.early_stop)
    m = res["measure"]
    offline = all(int({**spec.base, **o}.get("traffic", 20)) == 0 for _n, o in spec.train)
    print(f"tuned {len(res['results'])} controller(s) on {len(spec.train)} training scenario(s), measure "
          f"{m.name}: mean {m.metric} <= {m.budget:g}" + (" (runs offline: no traffic, no SUMO)" if offline else ""))
    for c, r in res["results"].items():
        b = r["best"]
        print(f"  {c:<13} J = {b['cost']:.4g} m (default {r['default_cost']:.4g} m), effort {b['effort']:.4g} "
              f"({b['effort'] / m.budget:.0%} of budget), {r['n_evals']} candidates; gains "
              + ", ".join(f"{k} = {v:.4g}" for k, v in b["gains"].items()))
    print(f"wrote {res['dir']}/gains/*.toml, evaluations.csv, tuned.csv, convergence.png")
    return 0


def _replicated(a, spec, out, ctrls) -> int:
    from ..studies.replicates import run_replicated_tune

    res = run_replicated_tune(spec, out, measure=a.measure, controllers=ctrls, workers=a.workers, resume=a.resume,
                              progress=not a.quiet, early_stop=a.early_stop)
    m = res["measure"]
    print(f"tuned {len({e['controller'] for e in res['endpoints']})} controller(s) x {len(m.front)} budget(s) x "
          f"{len(spec.replicates)} seed(s) on {len(spec.train)} training scenario(s), measure {m.name} "
          f"({m.metric}), each end point polished ({spec.polish_maxfev} evaluations at most)")
    for e in res["endpoints"]:
        if e["kind"] == "polished":
            print(f"  {e['controller']:<13} budget {e['budget']:<8g} seed {e['seed']:<5} J = {e['cost']:.4g} m, "
                  f"effort {e['effort']:.4g} ({e['effort'] / e['budget']:.0%} of budget)")
    print(f"wrote {res['dir']}/endpoints.csv, evaluations.csv, gains/<controller>/*.toml, tuned.csv, convergence.png")
    return 0
