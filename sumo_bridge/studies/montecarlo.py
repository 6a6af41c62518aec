"""Monte Carlo draws of scenario parameters: N draws from one seed, the same draws for every controller
(a paired design).

A ``[monte_carlo]`` table::

    [monte_carlo]
    n = 30          # draws
    seed = 7        # numpy.random.default_rng(seed): the draws depend on nothing else
    [monte_carlo.sample]
    "plant.mass_kg" = { normal = [1.0, 0.05] }      # a factor of the plant's mass (the controller keeps
    "plant.cf_n_per_rad" = { uniform = [0.8, 1.2] } # the nominal model)
    mu = { uniform = [0.6, 1.0] }
    noise_e_y_m = { uniform = [0.0, 0.03] }

Keys are Scenario fields or ``table.name`` entries of its number tables (``plant.``, ``vehicle.``,
``gains.``); values are drawn in the order the keys are written, draw after draw. A normal draw of a
field that must be positive is redrawn until it is (at most 100 times).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import UserError
from ..sim.flat import check_flat
from ..sim.scenario import SCENARIO_FIELDS, SCENARIO_TABLES

DISTRIBUTIONS = ("normal", "uniform")
DRAW = "draw"
"""The parameter that numbers a run's draw (0 .. n-1): the pairing key of a Monte Carlo study."""


def check_sample(where: str, sample) -> dict:
    """The ``[monte_carlo.sample]`` table validated: key -> (distribution, a, b)."""
    if not isinstance(sample, dict) or not sample:
        raise UserError(f"{where}: [monte_carlo.sample] must give at least one key = {{normal = [mean, std]}} "
                        "or {uniform = [low, high]}")
    out = {}
    for k, v in sample.items():
        head = k.split(".", 1)[0]
        if k not in SCENARIO_FIELDS and not ("." in k and head in SCENARIO_TABLES):
            raise UserError(f"{where}: [monte_carlo.sample]: {k!r} is neither a Scenario field nor "
                            f"{'/'.join(SCENARIO_TABLES)}.<name>")
        check_flat(k, f"{where}: [monte_carlo.sample]")
        if not (isinstance(v, dict) and len(v) == 1 and next(iter(v)) in DISTRIBUTIONS):
            raise UserError(f"{where}: [monte_carlo.sample]: {k} must be {{normal = [mean, std]}} or "
                            f"{{uniform = [low, high]}}, got {v!r}")
        dist, ab = next(iter(v.items()))
        if not (isinstance(ab, list) and len(ab) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                              and math.isfinite(x) for x in ab)):
            raise UserError(f"{where}: [monte_carlo.sample]: {k}: {dist} needs two numbers, got {ab!r}")
        a, b = float(ab[0]), float(ab[1])
        if (dist == "normal" and b < 0) or (dist == "uniform" and b < a):
            raise UserError(f"{where}: [monte_carlo.sample]: {k}: {dist} {ab} is not a distribution")
        out[k] = (dist, a, b)
    return out


POSITIVE = ("plant.", "vehicle.", "mu", "noise_")


def draws(sample: dict, n: int, seed: int) -> list[dict]:
    """``n`` draws of the validated ``sample`` table: a list of {key: value}."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        d = {}
        for k, (dist, a, b) in sample.items():
            if dist == "uniform":
                v = float(rng.uniform(a, b))
            else:
                v = float(rng.normal(a, b))
                positive = k.startswith(POSITIVE)
                for _try in range(100):
                    if not positive or v > 0:
                        break
                    v = float(rng.normal(a, b))
            d[k] = v
        out.append(d)
    return out


def parse_section(where: str, mc) -> dict:
    """The ``[monte_carlo]`` table of a study spec: ``{"n", "seed", "sample"}`` validated."""
    if not isinstance(mc, dict):
        raise UserError(f"{where} must be a table with n, seed and [monte_carlo.sample]")
    bad = sorted(set(mc) - {"n", "seed", "sample"})
    if bad:
        raise UserError(f"{where}: unknown key(s) {bad}; allowed: n, seed, sample")
    n, seed = mc.get("n"), mc.get("seed", 0)
    for k, v in (("n", n), ("seed", seed)):
        if isinstance(v, bool) or not isinstance(v, int) or v < (1 if k == "n" else 0):
            raise UserError(f"{where}: {k} must be an integer {'>= 1' if k == 'n' else '>= 0'}, got {v!r}")
    return {"n": n, "seed": seed, "sample": check_sample(where, mc.get("sample"))}


def cross(combos: list[tuple[str, dict]], mc: dict) -> list[tuple[str, dict]]:
    """Every (label, parameters) of a study crossed with the draws: the same draws for every combination,
    each draw's parameters the sampled values and ``draw`` = its number."""
    ds = draws(mc["sample"], mc["n"], mc["seed"])
    return [(f"{label}, draw {i}", {**p, **d, DRAW: i}) for label, p in combos for i, d in enumerate(ds)]


__all__ = ["draws", "check_sample", "parse_section", "cross", "DRAW", "DISTRIBUTIONS"]
