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
from ..sim.scenario import SCENARIO_FIELDS, SCENARIO_TABLES

DISTRIBUTIONS = ("normal", "uniform")


def set_flat(mapping: dict, key: str, value) -> dict:
    """``mapping`` with the Scenario field ``key`` (or ``table.name`` entry of a number table) set."""
    if "." in key:
        table, name = key.split(".", 1)
        sub = dict(mapping.get(table) or {})
        sub[name] = value
        return {**mapping, table: sub}
    return {**mapping, key: value}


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


__all__ = ["draws", "check_sample", "set_flat", "DISTRIBUTIONS"]
