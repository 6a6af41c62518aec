"""Speed profiles along a path: lane limits, the friction-feasible curve speed, the steering actuator's
angle and rate limits, accel/decel limits.

    v_cap(s) = v_limit(s)                                            ('as-stated': lane limits only)
    v_cap(s) = min(v_limit(s), sqrt(ay_frac mu(s) g / |kappa(s)|),   ('feasible', docs/model.md E2)
                   v_angle(s), v_rate(s))                           (the steering limits, issue 17)

followed by a forward pass (v_{i+1} <= sqrt(v_i^2 + 2 a_acc ds)) and a backward pass
(v_i <= sqrt(v_{i+1}^2 + 2 a_dec ds)), so the profile brakes *before* a curve and accelerates after it.

Steering demand of the path at speed v (single-track model in steady state, understeer gradient
K_us = (m / L) (l_r / C_f - l_f / C_r) [rad s^2/m] with axle cornering stiffnesses):

    delta_ss(s)  = (L + K_us v^2) kappa(s)                       [rad]   (Ackermann + the side-slip part)
    delta_rate(s) = v (L + K_us v^2) |d kappa/ds|                [rad/s] (the same, driven along s at v)

(the part 2 K_us v^2 kappa dv/ds of the rate is left out: K_us v dv/ds is small against L). With a
margin m in (0, 1] of the actuator's limits delta_max and rate_max, the caps are

    v_angle: (L + K_us v^2) |kappa| <= m delta_max    ->  v^2 <= (m delta_max / |kappa| - L) / K_us
    v_rate:  v (L + K_us v^2) |d kappa/ds| <= m rate_max  (the root of the cubic; v = m rate_max / (L |dk/ds|)
                                                        for K_us = 0)

K_us <= 0 (neutral or oversteer) is taken as 0: the angle then sets no speed cap and the rate cap is the
kinematic one (conservative). A corner with L |kappa| > m delta_max cannot be steered at any speed: no
cap helps, :func:`steering_infeasible` reports it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import G_MPS2

SPEED_PROFILES = ("feasible", "as-stated")


@dataclass(frozen=True)
class SteerLimits:
    """What the feasible profile needs of the vehicle and its steering actuator.

    ``rate_max_radps`` inf: no rate limit (the paper's direct actuator); ``margin``: the fraction of the
    angle and rate limits the profile may ask for (the rest is the controller's)."""

    wheelbase_m: float
    understeer_rad_s2pm: float
    delta_max_rad: float
    rate_max_radps: float = math.inf
    margin: float = 0.8

    @classmethod
    def of(cls, vehicle, actuator, margin: float = 0.8) -> "SteerLimits":
        """From a :class:`~vehiclemodel.params.VehicleParams` and an
        :class:`~vehiclemodel.params.ActuatorParams` (``direct`` mode: no rate limit)."""
        return cls(vehicle.wheelbase_m, understeer_gradient(vehicle), actuator.delta_max_rad,
                   actuator.rate_max_radps if actuator.mode == "rate" else math.inf, margin)


def understeer_gradient(vehicle) -> float:
    """K_us = (m / L) (l_r / C_f - l_f / C_r) [rad s^2/m] (axle cornering stiffnesses)."""
    L = vehicle.wheelbase_m
    return vehicle.mass_kg / L * (vehicle.lr_m / vehicle.cf_n_per_rad - vehicle.lf_m / vehicle.cr_n_per_rad)


def curve_speed_mps(kappa_1pm: np.ndarray, mu: np.ndarray, ay_frac: float = 0.8) -> np.ndarray:
    """Friction-feasible steady curve speed sqrt(ay_frac mu g / |kappa|) [m/s] (inf on straights)."""
    k = np.abs(np.asarray(kappa_1pm, float))
    with np.errstate(divide="ignore"):
        return np.where(k > 1e-9, np.sqrt(ay_frac * np.asarray(mu, float) * G_MPS2 / np.maximum(k, 1e-300)), np.inf)


def steer_angle_demand_rad(kappa_1pm, v_mps, lim: SteerLimits) -> np.ndarray:
    """delta_ss = (L + K_us v^2) kappa [rad] (signed; K_us <= 0 taken as 0)."""
    K = max(lim.understeer_rad_s2pm, 0.0)
    v = np.asarray(v_mps, float)
    return (lim.wheelbase_m + K * v * v) * np.asarray(kappa_1pm, float)


def steer_rate_demand_radps(dkappa_ds_1pm2, v_mps, lim: SteerLimits) -> np.ndarray:
    """|d delta_ss/dt| = v (L + K_us v^2) |d kappa/ds| [rad/s]."""
    K = max(lim.understeer_rad_s2pm, 0.0)
    v = np.asarray(v_mps, float)
    return v * (lim.wheelbase_m + K * v * v) * np.abs(np.asarray(dkappa_ds_1pm2, float))


def steer_speed_caps(kappa_1pm, dkappa_ds_1pm2, lim: SteerLimits) -> tuple[np.ndarray, np.ndarray]:
    """(v_angle, v_rate) [m/s]: the speeds up to which the path's steady-state steering stays within
    ``margin`` of the angle and rate limits (module docstring); inf where a limit sets no cap."""
    L, K = lim.wheelbase_m, max(lim.understeer_rad_s2pm, 0.0)
    k = np.abs(np.asarray(kappa_1pm, float))
    dk = np.abs(np.asarray(dkappa_ds_1pm2, float))
    a_lim, r_lim = lim.margin * lim.delta_max_rad, lim.margin * lim.rate_max_radps
    v_angle = np.full(k.shape, np.inf)
    if K > 0:
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(k > 1e-12, a_lim / np.maximum(k, 1e-300) - L, np.inf)
        v_angle = np.where(room > 0, np.sqrt(np.maximum(room, 0.0) / K), np.inf)  # room <= 0: no speed helps
    v_rate = np.full(k.shape, np.inf)
    m = dk > 1e-12
    if math.isfinite(r_lim) and m.any():
        d = dk[m]
        v = r_lim / (L * d)  # the root for K = 0; with K > 0 the cubic's root lies below it
        if K > 0:  # Newton on f(v) = K d v^3 + L d v - r_lim from above (f convex, increasing): monotone
            for _ in range(40):
                v = v - (d * v * (L + K * v * v) - r_lim) / (d * (L + 3.0 * K * v * v))
        v_rate[m] = v
    return v_angle, v_rate


def steering_infeasible(kappa_1pm, lim: SteerLimits) -> np.ndarray:
    """Mask of the points whose curvature needs more than ``margin`` of the angle limit at any speed
    (L |kappa| > margin delta_max)."""
    return lim.wheelbase_m * np.abs(np.asarray(kappa_1pm, float)) > lim.margin * lim.delta_max_rad


def speed_caps(v_limit_mps, kappa_1pm, mu, ay_frac: float = 0.8, dkappa_ds_1pm2=None,
               steer: SteerLimits | None = None) -> dict[str, np.ndarray]:
    """The feasible profile's pointwise caps [m/s] by name: ``lane limit``, ``lateral friction`` and,
    given ``steer`` and ``dkappa_ds_1pm2``, ``steering angle`` and ``steering rate``."""
    caps = {"lane limit": np.asarray(v_limit_mps, float),
            "lateral friction": curve_speed_mps(kappa_1pm, mu, ay_frac)}
    if steer is not None and dkappa_ds_1pm2 is not None:
        caps["steering angle"], caps["steering rate"] = steer_speed_caps(kappa_1pm, dkappa_ds_1pm2, steer)
    return caps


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
    dkappa_ds_1pm2: np.ndarray | None = None,
    steer: SteerLimits | None = None,
) -> np.ndarray:
    """Speed profile on a uniform grid of spacing ``ds_m``; see the module docstring. Returns v [m/s].

    The steering caps apply in ``feasible`` mode when ``steer`` and ``dkappa_ds_1pm2`` are given."""
    if mode not in SPEED_PROFILES:
        raise ValueError(f"speed profile must be one of {SPEED_PROFILES}, got {mode!r}")
    v = np.asarray(v_limit_mps, float).copy()
    if mode == "feasible":
        for cap in list(speed_caps(v, kappa_1pm, mu, ay_frac, dkappa_ds_1pm2, steer).values())[1:]:
            v = np.minimum(v, cap)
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


def binding_limits(v_mps, caps: dict[str, np.ndarray], rtol: float = 1e-6) -> np.ndarray:
    """Per grid point, the name of the limit that sets the profile ``v_mps``: the lowest of ``caps`` where
    v meets it; below every cap, ``accelerating`` where v rises along s (the forward pass: speeding up
    from a lower speed behind) and ``braking`` where it falls (the backward pass: slowing for a lower
    speed ahead)."""
    v = np.asarray(v_mps, float)
    names = list(caps)
    stack = np.vstack([np.asarray(caps[k], float) for k in names])
    low = np.argmin(stack, axis=0)
    cap = stack[low, np.arange(v.size)]
    out = np.array([names[i] for i in low], dtype=object)
    below = v < cap * (1.0 - rtol) - 1e-9
    dv = np.gradient(v) if v.size > 1 else np.zeros_like(v)
    out[below & (dv > 0)] = "accelerating"
    out[below & (dv <= 0)] = "braking"
    return out


def max_lateral_demand(v_mps: np.ndarray, kappa_1pm: np.ndarray) -> tuple[float, int]:
    """Largest v^2 |kappa| [m/s^2] along the profile and its grid index (the feasibility check)."""
    ay = np.asarray(v_mps) ** 2 * np.abs(np.asarray(kappa_1pm))
    i = int(np.argmax(ay))
    return float(ay[i]), i
