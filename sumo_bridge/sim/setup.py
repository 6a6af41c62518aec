"""Scenario -> RunSetup: everything a run needs, resolved before the loop starts (no SUMO running).

The road comes in as a :class:`Road` (the reference path with its lane speed limits, friction and half
widths, plus what SUMO needs to put the ego on it); :func:`prepare` adds the speed profile, the plant and
the controller. ``sumo_bridge.sumo.network.road_of`` builds the Road of a SUMO network; an offline run
uses :meth:`Road.offline` on any :class:`~vehiclemodel.path.ReferencePath`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from controllers import registry
from controllers.base import ControllerSpec, Nom, gains_to_array, nominal_array, replace_gains
from controllers.blocks import input_gain_b1
from vehiclemodel.dynamics import plant_array
from vehiclemodel.params import G_MPS2, VehicleParams
from vehiclemodel.path import PathCol, ReferencePath
from vehiclemodel.profile import (
    SteerLimits, binding_limits, speed_caps, speed_profile, steer_angle_demand_rad, steer_rate_demand_radps,
    steering_infeasible,
)

from ..errors import UserError
from .scenario import Scenario


@dataclass(frozen=True)
class Road:
    """The road a run drives: its reference path and, for a SUMO run, the route in SUMO's terms.

    ``path`` carries the lane speed limits (``PathCol.VREF_MPS``, before the speed profile), friction
    and half widths per grid point; ``lane_idx`` gives, per grid point, the index of its SUMO lane in
    ``lane_ids``; ``route_edges`` is the edge list SUMO gets (a circuit repeated for its laps);
    ``lane_friction`` the per-lane friction the run sets in SUMO (a network's named friction profile);
    ``lap_edges``: on a closed circuit the number of edges of one lap (``route_edges`` repeats them), 0 on
    an open route; ``warnings``: what the road's import had to say (e.g. the OSM import's one-line
    summary), carried into the run's warnings. ``net_file`` None: an offline road (no SUMO).

    The user's own SUMO scenario (``sumo_bridge.sumo.demand``): ``sumo_config`` the ``.sumocfg`` SUMO also
    reads (None: none), ``route_files`` / ``additional_files`` the demand it loads, ``begin_s`` the
    simulation's begin time [s].
    """

    path: ReferencePath
    start_s_m: float = 10.0
    net_file: Path | None = None
    route_edges: tuple[str, ...] = ()
    lane_ids: tuple[str, ...] = ()
    lane_idx: np.ndarray | None = None
    lane_friction: Mapping[str, float] = field(default_factory=dict)
    lap_edges: int = 0
    warnings: tuple[str, ...] = ()
    sumo_config: Path | None = None
    route_files: tuple[Path, ...] = ()
    additional_files: tuple[Path, ...] = ()
    begin_s: float = 0.0

    @property
    def has_demand(self) -> bool:
        """Whether SUMO loads the user's own demand (route or additional files)."""
        return bool(self.route_files or self.additional_files)

    @classmethod
    def offline(cls, path: ReferencePath, start_s_m: float = 10.0) -> "Road":
        """A road with no SUMO network behind it (the loop then runs with the NullBackend)."""
        return cls(path=path, start_s_m=start_s_m)


@dataclass(frozen=True)
class RunSetup:
    """Everything resolved from a Scenario before the loop starts (no SUMO running yet)."""

    scenario: Scenario
    road: Road
    path: ReferencePath  # the road's path with the friction override and the speed profile filled in
    vehicle: VehicleParams  # nominal (what the controller believes)
    plant_vehicle: VehicleParams  # perturbed (what the plant is)
    plant: np.ndarray  # vehiclemodel.dynamics.P layout
    nom: np.ndarray  # controllers.base.Nom layout
    spec: ControllerSpec
    gains: Any  # the law's frozen gains dataclass
    gains_arr: np.ndarray
    max_lateral_demand_mps2: float
    feasible: bool  # the profile within the friction and every reachable corner steerable (steering_warning)
    warnings: tuple[str, ...] = ()

    # the road's SUMO side, for the backend
    @property
    def net_file(self) -> Path | None:
        return self.road.net_file

    @property
    def route_edges(self) -> tuple[str, ...]:
        return self.road.route_edges

    @property
    def lane_ids(self) -> tuple[str, ...]:
        return self.road.lane_ids

    @property
    def lane_idx(self) -> np.ndarray | None:
        return self.road.lane_idx

    @property
    def start_s_m(self) -> float:
        return self.road.start_s_m

    def gains_dict(self) -> dict[str, float]:
        return {f.name: getattr(self.gains, f.name) for f in dataclasses.fields(self.gains)}


def controller_gains(sc: Scenario):
    """(spec, gains): the law of the scenario and its gains (configuration defaults + overrides)."""
    spec = registry.CONTROLLERS[sc.controller]
    try:
        gains = replace_gains(spec.default_gains(sc.config), sc.gains_dict())
    except (KeyError, ValueError, TypeError) as exc:
        raise UserError(str(exc).strip("'\"")) from None
    return spec, gains


_MEMO_MAX = 8
_PROFILE_MEMO: dict = {}


def _memo_key(v):
    if isinstance(v, np.ndarray):
        import hashlib

        return ("ndarray", v.dtype.str, v.shape, hashlib.sha1(np.ascontiguousarray(v).tobytes()).hexdigest())
    return (type(v).__name__, repr(v))


def _speed_profile(*args, **kwargs) -> np.ndarray:
    """:func:`vehiclemodel.profile.speed_profile`, memoised by the content of its arguments in this
    process (it is pure; a batch worker runs many scenarios on one road, ~50 ms each); a copy is returned."""
    key = (tuple(_memo_key(a) for a in args), tuple(sorted((k, _memo_key(v)) for k, v in kwargs.items())))
    if key not in _PROFILE_MEMO:
        if len(_PROFILE_MEMO) >= _MEMO_MAX:
            _PROFILE_MEMO.pop(next(iter(_PROFILE_MEMO)))
        _PROFILE_MEMO[key] = np.array(speed_profile(*args, **kwargs))
    return _PROFILE_MEMO[key].copy()


def steer_limits(sc: Scenario, vehicle: VehicleParams) -> SteerLimits:
    """The steering limits the feasible profile respects: the configuration's actuator (no rate limit in
    ``direct`` mode), the nominal vehicle's wheelbase and understeer gradient, ``steering_margin``."""
    return SteerLimits.of(vehicle, sc.actuator, sc.steering_margin)


def _profile_inputs(path: ReferencePath, sc: Scenario, vehicle: VehicleParams | None):
    g = path.grid.copy()
    if sc.mu is not None:
        g[PathCol.MU] = sc.mu
    return g, steer_limits(sc, vehicle if vehicle is not None else VehicleParams())


def finish_path(path: ReferencePath, sc: Scenario, vehicle: VehicleParams | None = None) -> ReferencePath:
    """Fill friction (scenario override) and the speed profile (lane limits -> feasible/as-stated; the
    feasible one within the friction and steering margins of the nominal ``vehicle``, default
    :class:`VehicleParams`, and the configuration's actuator, :mod:`vehiclemodel.profile`)."""
    g, lim = _profile_inputs(path, sc, vehicle)
    v = _speed_profile(path.ds_m, g[PathCol.VREF_MPS], g[PathCol.KAPPA_1PM], g[PathCol.MU],
                       sc.speed_profile, sc.a_acc_mps2, sc.a_dec_mps2, ay_frac=sc.friction_margin, closed=path.closed,
                       dkappa_ds_1pm2=g[PathCol.DKAPPA_DS_1PM2], steer=lim)
    g[PathCol.VREF_MPS] = v
    g[PathCol.DVREF_DS_1PS] = np.gradient(v, path.ds_m)
    return ReferencePath(path.ds_m, g, path.closed, dict(path.info))


def _stretches(mask: np.ndarray, s: np.ndarray, closed: bool, max_n: int = 3) -> list[tuple[float, float]]:
    """The longest runs of True in ``mask`` as (s0, s1) [m], longest first (at most ``max_n``)."""
    if not mask.any():
        return []
    idx = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    runs = [(int(a), int(b) - 1) for a, b in zip(idx[::2], idx[1::2])]
    if closed and len(runs) > 1 and runs[0][0] == 0 and runs[-1][1] == len(mask) - 1:  # joined over the seam
        runs = [(runs[-1][0], runs[0][1])] + runs[1:-1]
    runs.sort(key=lambda r: -((r[1] - r[0]) % len(mask)))
    return [(float(s[a]), float(s[b])) for a, b in runs[:max_n]]


def profile_report(path: ReferencePath, sc: Scenario, vehicle: VehicleParams | None = None) -> list[str]:
    """The feasibility report of a road's speed profile: which limit binds where (share of the route and
    its longest stretches), the steering the profile asks for against the actuator, and the corners no
    speed makes steerable. ``path``: the road's path before the profile (lane limits in VREF)."""
    g, lim = _profile_inputs(path, sc, vehicle)
    k, dk, mu = g[PathCol.KAPPA_1PM], g[PathCol.DKAPPA_DS_1PM2], g[PathCol.MU]
    caps = speed_caps(g[PathCol.VREF_MPS], k, mu, sc.friction_margin, dk, lim)
    v = finish_path(path, sc, vehicle).col(PathCol.VREF_MPS)
    s = path.s_m
    cfg = sc.run_config
    rate = "no rate limit" if not np.isfinite(lim.rate_max_radps) else f"{lim.rate_max_radps:g} rad/s"
    lines = [f"speed profile {sc.speed_profile} [{cfg.name}]: {sc.friction_margin:g} mu g; steering "
             f"{lim.delta_max_rad:g} rad, {rate}, margin {lim.margin:g}; {sc.a_acc_mps2:g} / {sc.a_dec_mps2:g} m/s^2"]
    if sc.speed_profile == "feasible":
        bind = binding_limits(v, caps)
        parts = []
        for name in [*caps, "braking", "accelerating"]:
            m = bind == name
            if not m.any():
                continue
            where = ""
            if name.startswith("steering") or name == "lateral friction":
                st = _stretches(m, s, path.closed)
                where = " (s = " + ", ".join(f"{a:.0f}-{b:.0f} m" for a, b in st) +                         (", ..." if len(st) == 3 else "") + f"; v >= {v[m].min():.1f} m/s)"
            share = 100.0 * m.mean()
            parts.append(f"{name} {share:.0f} %{where}" if share >= 0.5 else f"{name} <1 %{where}")
        lines.append("  binds: " + ", ".join(parts))
    ang = np.abs(steer_angle_demand_rad(k, v, lim))
    rt = steer_rate_demand_radps(dk, v, lim)
    i, j = int(np.argmax(ang)), int(np.argmax(rt))
    lines.append(f"  steering the profile asks: max |delta_ss| {ang[i]:.3f} rad at s = {s[i]:.0f} m (limit "
                 f"{lim.delta_max_rad:g}), max rate {rt[j]:.3f} rad/s at s = {s[j]:.0f} m ("
                 + (f"limit {rate})" if np.isfinite(lim.rate_max_radps) else "no rate limit)"))
    bad = steering_infeasible(k, lim)
    if bad.any():
        st = _stretches(bad, s, path.closed)
        lines.append(f"  not steerable at any speed (L |kappa| > {lim.margin:g} x {lim.delta_max_rad:g} rad, radius "
                     f"< {lim.wheelbase_m / (lim.margin * lim.delta_max_rad):.1f} m): s = "
                     + ", ".join(f"{a:.0f}-{b:.0f} m" for a, b in st))
    return lines


def reachable(path: ReferencePath, start_s_m: float, duration_s: float) -> np.ndarray:
    """Mask of the grid points a run can reach: from the start to duration x the profile's top speed
    (+ 50 m); on a closed circuit around the lap (all of it once the reach covers a lap)."""
    s = path.s_m
    reach = start_s_m + duration_s * float(np.max(path.col(PathCol.VREF_MPS))) + 50.0
    if path.closed and path.length_m > 0:
        if reach - start_s_m >= path.length_m:
            return np.ones(len(s), bool)
        return (s >= start_s_m - 1.0) | (s <= reach - path.length_m)
    return (s >= start_s_m - 1.0) & (s <= reach)


def steering_warning(path: ReferencePath, sc: Scenario, vehicle: VehicleParams, start_s_m: float) -> str:
    """The stretches of the route a run can reach that no speed makes steerable within the steering
    margin (L |kappa| > margin x delta_max: the curve needs that steering angle even at walking pace), as
    one warning ("" if there are none)."""
    lim = steer_limits(sc, vehicle)
    bad = steering_infeasible(path.col(PathCol.KAPPA_1PM), lim) & reachable(path, start_s_m, sc.duration_s)
    if not bad.any():
        return ""
    st = _stretches(bad, path.s_m, path.closed)
    r = 1.0 / float(np.max(np.abs(path.col(PathCol.KAPPA_1PM)[bad])))
    r_min = lim.wheelbase_m / (lim.margin * lim.delta_max_rad)
    where = ", ".join(f"{a:.0f}-{b:.0f} m" for a, b in st) + (", ..." if len(st) == 3 else "")
    return (f"not steerable at any speed: s = {where} (radius down to {r:.1f} m, under the {r_min:.2f} m that "
            f"{lim.margin:g} x {lim.delta_max_rad:g} rad of steering reaches): the run is not feasible and the ego "
            f"may leave the road there (`lateral-study networks show` says more)")


def feasibility(path: ReferencePath, start_s_m: float, duration_s: float) -> tuple[float, bool]:
    """Largest v_ref^2 |kappa| over the part of the path reachable in the run, against mu g."""
    m = reachable(path, start_s_m, duration_s)
    v = path.col(PathCol.VREF_MPS)
    ay = v[m] ** 2 * np.abs(path.col(PathCol.KAPPA_1PM)[m])
    mu = path.col(PathCol.MU)[m]
    demand = float(ay.max()) if ay.size else 0.0
    return demand, bool(np.all(ay <= mu * G_MPS2 + 1e-9))


def b1_of(v: VehicleParams, lookahead_m: float) -> float:
    """b1 of (C1) for a vehicle parameter set [(m/s^2)/rad] (:func:`controllers.blocks.input_gain_b1`)."""
    return float(input_gain_b1(v.mass_kg, v.yaw_inertia_kgm2, v.lf_m, v.cf_n_per_rad, lookahead_m))


def discrete_loop_gain(sc: Scenario, spec: ControllerSpec, gains, nominal: VehicleParams,
                       plant: VehicleParams) -> float:
    """The law's linearised boundary-layer loop gain over one control period (``spec.loop_gain``), with
    the plant's true b1 against the nominal one; stable below 2 (NaN for a law without such a bound)."""
    if spec.loop_gain is None:
        return float("nan")
    return float(spec.loop_gain(gains, sc.resolved_dt_control_s, b1_of(plant, sc.lookahead_m),
                                b1_of(nominal, sc.lookahead_m)))


def loop_gain_e4(sc: Scenario, gains, nominal: VehicleParams, plant: VehicleParams) -> float:
    """Errata E4: k1 alpha Ts (1 + l2) b/b_hat of a double-hyperbolic reaching-law controller (NaN for
    any other law)."""
    from controllers.smc_dob_fuzzy import reaching_loop_gain

    if not (hasattr(gains, "k1_mps2") and hasattr(gains, "alpha")):
        return float("nan")
    return reaching_loop_gain(gains, sc.resolved_dt_control_s, b1_of(plant, sc.lookahead_m),
                              b1_of(nominal, sc.lookahead_m))


def stability_warnings(sc: Scenario, spec: ControllerSpec, gains, nominal: VehicleParams,
                       plant: VehicleParams) -> list[str]:
    """The law's discrete-time bound (errata E4 for the reaching law: k1 alpha Ts (1 + l2) b/b_hat < 2)."""
    g = discrete_loop_gain(sc, spec, gains, nominal, plant)
    if not g >= 2.0:
        return []
    ratio = b1_of(plant, sc.lookahead_m) / b1_of(nominal, sc.lookahead_m)
    if hasattr(gains, "k1_mps2"):
        what = (f"k1 alpha Ts (1 + l2) b/b_hat = {g:.3g} >= 2 (k1 = {gains.k1_mps2:g}, alpha = {gains.alpha:g}, "
                f"l2 = {gains.l2:g}")
    else:
        what = f"(k/phi) Ts b/b_hat = {g:.3g} >= 2 (k = {gains.k_mps2:g}, phi = {gains.phi_mps:g}"
    return [f"discrete stability bound violated: {what}, Ts = {sc.resolved_dt_control_s:g} s, "
            f"b/b_hat = {ratio:.3f}): expect a chattering limit cycle (errata E4)"]


def scaled(v: VehicleParams, factors: dict[str, float]) -> VehicleParams:
    """``v`` with fields multiplied by ``factors`` (a Scenario's ``plant`` table)."""
    if not factors:
        return v
    return dataclasses.replace(v, **{k: getattr(v, k) * f for k, f in factors.items()})


def prepare(sc: Scenario, road: Road) -> RunSetup:
    """Resolve the plant, the controller and the speed profile of a scenario on a road
    (UserError on bad input)."""
    spec, gains = controller_gains(sc)
    rc = sc.run_config
    try:
        vehicle = VehicleParams(**sc.vehicle_dict())
    except (TypeError, ValueError) as exc:
        raise UserError(f"vehicle: {exc}") from None
    path = finish_path(road.path, sc, vehicle)
    demand, feasible = feasibility(path, road.start_s_m, sc.duration_s)
    steer = steering_warning(path, sc, vehicle, road.start_s_m)
    plant_vehicle = scaled(vehicle.perturbed(sc.uncertainty), sc.plant_dict())
    plant = plant_array(plant_vehicle, sc.actuator, tyre=sc.resolved_tyre,
                        a_acc_mps2=max(sc.a_acc_mps2, 0.1), a_dec_mps2=max(sc.a_dec_mps2, 0.1) * 2.0,
                        disturbance=sc.disturbance, d_amp_mps=sc.d_amp_mps, d_t0_s=sc.d_t0_s,
                        d_period_s=sc.d_period_s, kv_cap_1ps=1.0 / sc.sumo_step_s,
                        actuator_exact=sc.resolved_plant_integrator == "rk4-exact-lag")
    nom = nominal_array(vehicle, sc.lookahead_m, rc.actuator.delta_max_rad, sc.use_bracket)
    if spec.preview is not None:
        nom[Nom.PREVIEW_BASE_M], nom[Nom.PREVIEW_TIME_S] = spec.preview(gains)
    return RunSetup(sc, road, path, vehicle, plant_vehicle, plant, nom, spec, gains, gains_to_array(gains),
                    demand, feasible and not steer,
                    tuple(road.warnings) + ((steer,) if steer else ())
                    + tuple(stability_warnings(sc, spec, gains, vehicle, plant_vehicle)))


__all__ = ["Road", "RunSetup", "prepare", "controller_gains", "finish_path", "feasibility", "reachable",
           "profile_report", "steer_limits", "steering_warning",
           "b1_of", "loop_gain_e4", "stability_warnings"]
