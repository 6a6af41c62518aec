"""The tables of a fair-comparison folder and the names they share (:mod:`sumo_bridge.studies.fair`): what
the pipeline writes and the report reads.

- ``DIR/tune/<measure>/endpoints.csv``: one row per tuning end point (:mod:`sumo_bridge.studies.replicates`);
- ``DIR/<stage>/outcomes.csv`` (test, monte_carlo, ablations): every run's id, the stage's parameters and the
  metrics the report reads.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import UserError

MC_TEST_PREFIX = "mc-draw-"
"""The ``test`` name of an ablation run on Monte Carlo draw i: ``mc-draw-000``, ... (``[[ablation]]`` with
``monte_carlo = true``: the variant on the same draws as the Monte Carlo stage, so it can be paired)."""

FUZZY_OFF = "afsmc-dob, fuzzy off (asmc-dob with its gains)"
"""The fair comparison's ablation variant that removes the fuzzy term and keeps afsmc-dob's tuned gains."""

AT_BOUND = 0.02
"""A tuned gain within this share of its search range (log10 range for a log-scaled gain) of a bound is
flagged: the optimum may lie outside the range searched."""


def at_bounds(tuned_gains: str, bounds) -> list[str]:
    """The gains of ``tuned_gains`` ("name=value;...") that sit at a search bound, as "name (lo|hi)"."""
    vals = dict(kv.split("=") for kv in tuned_gains.split(";") if kv)
    out = []
    for b in bounds:
        if b.name not in vals:
            continue
        lo, hi = b.search_bounds
        u = b.to_search(float(vals[b.name]))
        if u - lo <= AT_BOUND * (hi - lo):
            out.append(f"{b.name} (lower {b.lo:g})")
        elif hi - u <= AT_BOUND * (hi - lo):
            out.append(f"{b.name} (upper {b.hi:g})")
    return out


def endpoints_table(d: Path, measure: str):
    """``tune/<measure>/endpoints.csv`` as a DataFrame (with a ``measure`` column)."""
    import pandas as pd

    p = Path(d) / "tune" / measure / "endpoints.csv"
    if not p.is_file():
        raise UserError(f"{p} does not exist: run the tune stage first (--stages tune)")
    return pd.read_csv(p).assign(measure=measure)


def read_outcomes(stage_dir: Path):
    """A stage's ``outcomes.csv`` (``completed`` as bool), or None if the stage has not run."""
    import pandas as pd

    p = Path(stage_dir) / "outcomes.csv"
    if not p.is_file():
        return None
    df = pd.read_csv(p, keep_default_na=True)
    df["completed"] = df["completed"].astype(str).str.lower().eq("true")
    return df


__all__ = ["MC_TEST_PREFIX", "FUZZY_OFF", "AT_BOUND", "at_bounds", "endpoints_table", "read_outcomes"]
