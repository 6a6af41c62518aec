"""Speed profiles along a path: lane limits, the friction-feasible curve speed, accel/decel limits.

    v_cap(s) = v_limit(s)                                       ('as-stated': lane limits only)
    v_cap(s) = min(v_limit(s), sqrt(ay_frac mu(s) g / |kappa(s)|))   ('feasible', docs/model.md errata E2)

followed by a forward pass (v_{i+1} <= sqrt(v_i^2 + 2 a_acc ds)) and a backward pass
(v_i <= sqrt(v_{i+1}^2 + 2 a_dec ds)), so the profile brakes *before* a curve and accelerates after it.
"""

from __future__ import annotations

import numpy as np

from .params import G_MPS2

SPEED_PROFILES = ("feasible", "as-stated")


def curve_speed_mps(kappa_1pm: np.ndarray, mu: np.ndarray, ay_frac: float = 0.8) -> np.ndarray:
    """Friction-feasible steady curve speed sqrt(ay_frac mu g / |kappa|) [m/s] (inf on straights)."""
    k = np.abs(np.asarray(kappa_1pm, float))
    with np.errstate(divide="ignore"):
        return np.where(k > 1e-9, np.sqrt(ay_frac * np.asarray(mu, float) * G_MPS2 / np.maximum(k, 1e-300)), np.inf)


def speed_profile(
    ds_m: float,
    v_limit_mps: np.ndarray,
    kappa_1pm: np.ndarray,
    mu: np.ndarray,
    mode: str = "feasible",
    a_acc_mps2: float = 3.0,
    a_dec_mps2: float = 3.0,
    ay_frac: float = 0.8,
    closed: bool = False,
) -> np.ndarray:
    """Speed profile on a uniform grid of spacing ``ds_m``; see the module docstring. Returns v [m/s]."""
    if mode not in SPEED_PROFILES:
        raise ValueError(f"speed profile must be one of {SPEED_PROFILES}, got {mode!r}")
    v = np.asarray(v_limit_mps, float).copy()
    if mode == "feasible":
        v = np.minimum(v, curve_speed_mps(kappa_1pm, mu, ay_frac))
    n = len(v)
    reps = 2 if closed else 1
    for _ in range(reps):
        for i in range(n - 1 if not closed else n):
            j = (i + 1) % n
            v[j] = min(v[j], np.sqrt(v[i] ** 2 + 2 * a_acc_mps2 * ds_m))
        for i in range(n - 1, 0 if not closed else -1, -1):
            j = (i - 1) % n
            v[j] = min(v[j], np.sqrt(v[i] ** 2 + 2 * a_dec_mps2 * ds_m))
    return v


def max_lateral_demand(v_mps: np.ndarray, kappa_1pm: np.ndarray) -> tuple[float, int]:
    """Largest v^2 |kappa| [m/s^2] along the profile and its grid index (the feasibility check)."""
    ay = np.asarray(v_mps) ** 2 * np.abs(np.asarray(kappa_1pm))
    i = int(np.argmax(ay))
    return float(ay[i]), i
