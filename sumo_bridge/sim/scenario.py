"""Scenarios: frozen dataclasses (from the command line or TOML), validated at the boundary.

Two named configurations (docs/model.md 3.6 and errata E3, E4, E6):

- ``paper``: Table-2 gains as printed; no actuator dynamics, delta = clip(delta_cmd, +-0.5 rad); controller
  and plant at 10 microseconds (5 microseconds when the plant uncertainty is >= 30 %, E4); linear tyre
  with mu scaling the cornering stiffness.
- ``realistic``: 1 kHz control, plant RK4 at 0.1 ms; steering limited to 0.5 rad and 0.7 rad/s behind a
  5 ms lag (E6); Dugoff tyre; the scaled gains of docs/model.md 3.6 (ii).
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass
from pathlib import Path

from vehiclemodel.dynamics import DIST_KINDS
from vehiclemodel.params import TYRE_MODELS, ActuatorParams, VehicleParams
from vehiclemodel.profile import SPEED_PROFILES

from ..errors import UserError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


@dataclass(frozen=True)
class RunConfig:
    name: str
    dt_control_s: float
    dt_control_high_uncertainty_s: float
    n_sub: int  # RK4 sub-steps of the plant per control period
    actuator: ActuatorParams
    tyre: str
    summary: str


CONFIGS: dict[str, RunConfig] = {
    "paper": RunConfig(
        "paper", 1e-5, 5e-6, 1, ActuatorParams(mode="direct", delta_max_rad=0.5), "linear-mu",
        "Table-2 gains, 10 us (5 us at >=30 % uncertainty), steering clipped at 0.5 rad, linear mu*C tyre",
    ),
    "realistic": RunConfig(
        "realistic", 1e-3, 1e-3, 10,
        ActuatorParams(mode="rate", delta_max_rad=0.5, rate_max_radps=0.7, tau_s=0.005), "dugoff",
        "1 kHz control, 0.5 rad / 0.7 rad/s steering with 5 ms lag, Dugoff tyre, scaled gains",
    ),
}


NOISE_FIELDS = ("noise_e_y_m", "noise_e_psi_rad", "noise_r_radps", "noise_v_y_mps", "noise_v_x_mps")
"""Scenario fields of the sensor-noise standard deviations, in the kernel's channel order."""

SEED_MAX = 2**31 - 1  # SUMO's --seed is a 32-bit integer
SUMO_TIME_RES_S = 0.001  # SUMO's default time resolution: step lengths are whole milliseconds
MAX_SUMO_STEPS = 2_000_000  # one run's time series is held in memory (26 float64 per SUMO step)
MIN_DT_CONTROL_S = 1e-6  # the paper's finest control period is 5 us



@dataclass(frozen=True, kw_only=True)
class Scenario:
    """Everything that defines one run. SI units; ``None`` means "from the network / configuration"."""

    network: str = "paper_track"
    route: str = ""  # catalogue route name or edge list; "" = the network's default route
    controller: str = "st-smc"
    config: str = "realistic"
    duration_s: float = 90.0
    traffic: int = 20  # background vehicles on the route's roads
    # a background vehicle that reaches the route's end is replaced by one entering at its start, so an
    # open route keeps its traffic (False: the traffic thins out as vehicles leave)
    traffic_refill: bool = True
    # mean of the background vehicles' SUMO speed factor (desired speed = factor x lane limit, spread 0.1):
    # below 1 the traffic is slower than the ego's profile, so leaders make the ego brake and follow
    traffic_speed_factor: float = 1.0
    seed: int = 0
    speed_profile: str = "feasible"
    # the feasible profile's lateral-acceleration margin: curves driven at most at sqrt(margin mu g/|kappa|)
    friction_margin: float = 0.8
    # ... and its steering margin: the profile asks at most this fraction of the configuration's steering
    # angle and rate limits for the path's steady-state steering (the rest is the controller's)
    steering_margin: float = 0.8
    mu: float | None = None  # constant friction for all route lanes; None = the lanes' friction
    # "none", or the name of a friction profile the network ships (one value per lane; the paper track's
    # "paper-cos" is test 1's mu in [0.8, 1]); SUMO's lanes and the plant get the same values
    mu_profile: str = "none"
    uncertainty: float = 0.0  # plant m, C_f, C_r scaled by (1 + uncertainty)
    tyre: str | None = None  # None = the configuration's tyre
    disturbance: str = "none"  # mismatched disturbance on e_y_dot: none | sine | steps
    d_amp_mps: float = 1.0
    d_t0_s: float = 10.0
    d_period_s: float = 20.0
    lookahead_m: float = 5.0  # L_s of y_L (docs/model.md 1.2)
    # sensor noise (standard deviation, white, seeded by ``seed``) on the measured channels; 0 = exact
    noise_e_y_m: float = 0.0
    noise_e_psi_rad: float = 0.0
    noise_r_radps: float = 0.0
    noise_v_y_mps: float = 0.0
    noise_v_x_mps: float = 0.0
    delay_periods: int = 0  # measurement delay in control periods (the law sees the state this many ago)
    # a control-rate trace of the steering command over [trace_start_s, + trace_duration_s) (0: none),
    # written beside the time series: chattering at its true frequency (the time series is per SUMO step)
    trace_start_s: float = 0.0
    trace_duration_s: float = 0.0
    dt_control_s: float | None = None  # None = the configuration's
    sumo_step_s: float = 0.01
    # SUMO's sublane model (--lateral-resolution) [m]; 0 = off. On, traffic sees the ego's lateral position
    # (a partial intrusion into the next lane, lateral collisions); off, SUMO steps 2.5-6x faster
    # (lateral-study bench, 50-500 vehicles) but neighbours ignore the ego until its centre changes lane.
    sumo_lateral_resolution_m: float = 0.8
    e_y0_m: float = 0.0  # initial lateral offset
    max_e_y_m: float | None = None  # "left the road" bound; None = half the lane width
    beta_max_rad: float = 0.5  # "spin" bound on |side-slip|
    a_acc_mps2: float = 3.0  # speed-profile limits
    a_dec_mps2: float = 3.0
    path_tol_m: float | None = None  # smoothing tolerance to SUMO's lane centre; None = the network's
    use_bracket: bool = True  # include the known term of (C1) in the nominal model
    gains: tuple = ()  # ((name, value), ...) overrides of the controller's gains
    on_sumo_fault: str = "continue"  # collision: stop | continue (ego removed/teleported always stops)
    vehicle: tuple = ()  # ((name, value), ...) overrides of VehicleParams (plant and nominal model alike)
    # ((name, factor), ...) the plant only: VehicleParams fields scaled by these factors after
    # ``uncertainty`` (the controller keeps the nominal model; Monte Carlo draws live here)
    plant: tuple = ()
    actuator_tau_s: float | None = None  # steering lag tau of the rate-limited actuator; None = the configuration's
    # your own SUMO scenario: a .sumocfg (its net, demand and options; or the name of a catalogue network
    # that ships one) and/or comma-separated route and additional (vType, calibrator, ...) files beside
    # ``network``, which replace the configuration's lists. The demand runs as written; ``traffic`` adds
    # synthetic vehicles on top (0 when a demand is given and traffic is not, see scenario_from_mapping).
    # Relative paths are relative to the current folder; inside the .sumocfg, to its folder (as in SUMO).
    sumocfg: str = ""
    routes: str = ""
    additional: str = ""
    # SUMO time at which the ego is inserted on its route [s] (the run's t_s = 0 from then on; the demand
    # runs from SUMO's begin, so the road has filled by then); None: at SUMO's begin
    ego_depart_s: float | None = None

    def __post_init__(self) -> None:
        validate(self)

    @property
    def run_config(self) -> RunConfig:
        return CONFIGS[self.config]

    @property
    def resolved_dt_control_s(self) -> float:
        if self.dt_control_s is not None:
            return self.dt_control_s
        c = self.run_config
        return c.dt_control_high_uncertainty_s if self.uncertainty >= 0.3 - 1e-12 else c.dt_control_s

    @property
    def resolved_tyre(self) -> str:
        return self.tyre or self.run_config.tyre

    @property
    def noise_std(self) -> tuple[float, ...]:
        """Sensor-noise standard deviations in the kernel's channel order (e_y, e_psi, r, v_y, v_x)."""
        return tuple(getattr(self, n) for n in NOISE_FIELDS)

    def gains_dict(self) -> dict[str, float]:
        return dict(self.gains)

    def vehicle_dict(self) -> dict[str, float]:
        return dict(self.vehicle)

    def asdict(self) -> dict:
        d = dataclasses.asdict(self)
        d["gains"] = dict(self.gains)
        for table in ("vehicle", "plant"):
            if getattr(self, table):
                d[table] = dict(getattr(self, table))
            else:  # omitted when unused, so the run ids of studies written before the field existed stay valid
                del d[table]
        return d

    def plant_dict(self) -> dict[str, float]:
        return dict(self.plant)

    @property
    def actuator(self) -> ActuatorParams:
        """The steering actuator: the configuration's, with ``actuator_tau_s`` if given."""
        act = self.run_config.actuator
        if self.actuator_tau_s is None:
            return act
        return dataclasses.replace(act, tau_s=self.actuator_tau_s)


def _finite(name, v, *, positive=False, nonneg=False, lo=None, hi=None):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise UserError(f"{name} must be a number, got {v!r}")
    if not math.isfinite(v):
        raise UserError(f"{name} must be finite, got {v!r}")
    if positive and v <= 0:
        raise UserError(f"{name} must be > 0, got {v!r}")
    if nonneg and v < 0:
        raise UserError(f"{name} must be >= 0, got {v!r}")
    if lo is not None and v < lo:
        raise UserError(f"{name} must be >= {lo}, got {v!r}")
    if hi is not None and v > hi:
        raise UserError(f"{name} must be <= {hi}, got {v!r}")


def validate(sc: Scenario) -> None:
    """Raise UserError naming the field and the allowed values."""
    from controllers.registry import CONTROLLERS

    if sc.controller not in CONTROLLERS:
        raise UserError(f"unknown controller {sc.controller!r}; known: {', '.join(CONTROLLERS)}")
    if sc.config not in CONFIGS:
        raise UserError(f"unknown configuration {sc.config!r}; known: {', '.join(CONFIGS)}")
    if sc.speed_profile not in SPEED_PROFILES:
        raise UserError(f"speed_profile must be one of {', '.join(SPEED_PROFILES)}, got {sc.speed_profile!r}")
    if sc.tyre is not None and sc.tyre not in TYRE_MODELS:
        raise UserError(f"tyre must be one of {', '.join(TYRE_MODELS)}, got {sc.tyre!r}")
    if sc.disturbance not in DIST_KINDS:
        raise UserError(f"disturbance must be one of {', '.join(DIST_KINDS)}, got {sc.disturbance!r}")
    if sc.on_sumo_fault not in ("stop", "continue"):
        raise UserError(f"on_sumo_fault must be 'stop' or 'continue', got {sc.on_sumo_fault!r}")
    if isinstance(sc.traffic, bool) or not isinstance(sc.traffic, int) or sc.traffic < 0:
        raise UserError(f"traffic must be an integer >= 0, got {sc.traffic!r}")
    if not isinstance(sc.traffic_refill, bool):
        raise UserError(f"traffic_refill must be true or false, got {sc.traffic_refill!r}")
    if isinstance(sc.seed, bool) or not isinstance(sc.seed, int) or not 0 <= sc.seed <= SEED_MAX:
        raise UserError(f"seed must be an integer in 0..{SEED_MAX}, got {sc.seed!r}")
    _finite("duration_s", sc.duration_s, positive=True)
    _finite("sumo_step_s", sc.sumo_step_s, positive=True)
    ms = sc.sumo_step_s / SUMO_TIME_RES_S
    if sc.sumo_step_s < SUMO_TIME_RES_S or abs(ms - round(ms)) > 1e-6 * ms:
        raise UserError(f"sumo_step_s must be a positive multiple of SUMO's time resolution "
                        f"{SUMO_TIME_RES_S:g} s, got {sc.sumo_step_s!r}")
    _finite("sumo_lateral_resolution_m", sc.sumo_lateral_resolution_m, nonneg=True)
    _finite("traffic_speed_factor", sc.traffic_speed_factor, positive=True, hi=2.0)
    _finite("friction_margin", sc.friction_margin, positive=True, hi=1.0)
    _finite("steering_margin", sc.steering_margin, positive=True, hi=1.0)
    if sc.duration_s < sc.sumo_step_s:
        raise UserError(f"duration_s {sc.duration_s:g} s is shorter than one SUMO step {sc.sumo_step_s:g} s")
    if sc.duration_s / sc.sumo_step_s > MAX_SUMO_STEPS:
        raise UserError(f"duration_s / sumo_step_s = {sc.duration_s / sc.sumo_step_s:.3g} SUMO steps; at most "
                        f"{MAX_SUMO_STEPS:,} are allowed in one run (one time-series row each)")
    if sc.mu is not None:
        _finite("mu", sc.mu, positive=True, hi=2.0)
    if not isinstance(sc.mu_profile, str) or not sc.mu_profile.strip():
        raise UserError(f"mu_profile must be 'none' or the name of a network's friction profile, "
                        f"got {sc.mu_profile!r}")
    if sc.mu_profile != "none" and sc.mu is not None:
        raise UserError("give either mu (constant friction) or mu_profile, not both")
    _finite("uncertainty", sc.uncertainty, lo=-0.9, hi=5.0)
    for name in ("d_amp_mps", "d_t0_s", "e_y0_m", "a_acc_mps2", "a_dec_mps2"):
        _finite(name, getattr(sc, name))
    if sc.path_tol_m is not None:
        _finite("path_tol_m", sc.path_tol_m, positive=True)
    _finite("beta_max_rad", sc.beta_max_rad, positive=True, hi=1.5)
    for name in ("d_period_s", "lookahead_m", "a_acc_mps2", "a_dec_mps2"):
        _finite(name, getattr(sc, name), positive=True)
    for name in NOISE_FIELDS:
        _finite(name, getattr(sc, name), nonneg=True)
    _finite("trace_start_s", sc.trace_start_s, nonneg=True)
    _finite("trace_duration_s", sc.trace_duration_s, nonneg=True, hi=10.0)
    if isinstance(sc.delay_periods, bool) or not isinstance(sc.delay_periods, int) or not 0 <= sc.delay_periods <= 10_000:
        raise UserError(f"delay_periods must be an integer in 0..10000 (control periods), got {sc.delay_periods!r}")
    if sc.max_e_y_m is not None:
        _finite("max_e_y_m", sc.max_e_y_m, positive=True)
    if sc.dt_control_s is not None:
        _finite("dt_control_s", sc.dt_control_s, lo=MIN_DT_CONTROL_S)
    dt = sc.resolved_dt_control_s
    ratio = sc.sumo_step_s / dt
    if abs(ratio - round(ratio)) > 1e-6 * ratio or round(ratio) < 1:
        raise UserError(f"the control step {dt:g} s must divide the SUMO step {sc.sumo_step_s:g} s")
    for k, v in sc.gains:
        _finite(f"gain {k}", v)
    known = [f.name for f in dataclasses.fields(VehicleParams)]
    for k, v in sc.vehicle:
        if k not in known:
            raise UserError(f"unknown vehicle parameter {k!r}; known: {', '.join(known)}")
        _finite(f"vehicle {k}", v, positive=True)
    for k, v in sc.plant:
        if k not in known:
            raise UserError(f"unknown plant parameter {k!r}; known: {', '.join(known)}")
        _finite(f"plant {k} (a factor)", v, positive=True, hi=10.0)
    for name in ("sumocfg", "routes", "additional"):
        if not isinstance(getattr(sc, name), str):
            raise UserError(f"{name} must be a string (a file path; routes and additional: comma-separated), "
                            f"got {getattr(sc, name)!r}")
    if sc.ego_depart_s is not None:
        _finite("ego_depart_s", sc.ego_depart_s, nonneg=True)
    if sc.actuator_tau_s is not None:
        _finite("actuator_tau_s", sc.actuator_tau_s, positive=True, hi=1.0)
        if sc.run_config.actuator.mode != "rate":
            raise UserError(f"actuator_tau_s needs a rate-limited actuator; configuration {sc.config!r} "
                            "applies the command directly")


SCENARIO_FIELDS = {f.name: f for f in dataclasses.fields(Scenario)}


def scenario_from_mapping(d: dict, where: str = "scenario") -> Scenario:
    """Build a Scenario from a TOML-like mapping; unknown keys and wrong types are UserErrors."""
    if not isinstance(d, dict):
        raise UserError(f"{where}: the scenario must be a table of key = value, got {type(d).__name__}")
    unknown = sorted(set(d) - set(SCENARIO_FIELDS))
    if unknown:
        raise UserError(f"{where}: unknown key(s) {unknown}; allowed: {', '.join(SCENARIO_FIELDS)}")
    kw = dict(d)
    if has_demand(kw) and "traffic" not in kw:  # the user's demand is the traffic; synthetic only if asked
        kw["traffic"] = 0
    for table in SCENARIO_TABLES:
        if table in kw:
            kw[table] = _number_table(kw[table], table, where)
    for name in ("duration_s", "sumo_step_s", "uncertainty", "d_amp_mps", "d_t0_s", "d_period_s",
                 "lookahead_m", "e_y0_m", "beta_max_rad", "a_acc_mps2", "a_dec_mps2", "path_tol_m",
                 "mu", "dt_control_s", "max_e_y_m", "friction_margin", "steering_margin", "actuator_tau_s",
                 "trace_start_s", "trace_duration_s", "ego_depart_s", *NOISE_FIELDS):
        if name in kw and isinstance(kw[name], int) and not isinstance(kw[name], bool):
            kw[name] = float(kw[name])
    try:
        return Scenario(**kw)
    except UserError as exc:
        raise UserError(f"{where}: {exc}") from None
    except TypeError as exc:
        raise UserError(f"{where}: {exc}") from None


def has_demand(mapping) -> bool:
    """Whether a scenario (or a mapping of its fields) brings its own SUMO demand (``sumocfg`` or
    ``routes``); its ``traffic`` then defaults to 0 (the synthetic vehicles are added on top only if asked)."""
    get = mapping.get if isinstance(mapping, dict) else (lambda k, d=None: getattr(mapping, k, d))
    return bool(get("sumocfg", "") or get("routes", ""))


def _number_table(g, table: str, where: str) -> tuple:
    """A ``name = number`` table (or the ``((name, value), ...)`` tuple of a Scenario) as a sorted tuple."""
    items = g.items() if isinstance(g, dict) else g
    try:
        items = [(k, v) for k, v in items]
    except (TypeError, ValueError):
        raise UserError(f"{where}: {table} must be a table of name = number, got {g!r}") from None
    for k, v in items:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise UserError(f"{where}: {table}.{k} must be a number, got {v!r}")
    return tuple(sorted((str(k), float(v)) for k, v in items))


def read_toml(path: Path, what: str) -> tuple[dict, str]:
    """(document, text) of a TOML file; a missing, unreadable or malformed file is one UserError line
    naming ``what`` (e.g. "scenario file", "study spec") and the path."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise UserError(f"{what} {path} does not exist") from None
    except IsADirectoryError:
        raise UserError(f"{what} {path} is a folder, not a TOML file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"{what} {path} cannot be read: {exc}") from None
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{what} {path} is not valid TOML: {exc}") from None


def load_scenario_toml(path: Path) -> Scenario:
    """A scenario TOML: keys at the top level or in ``[scenario]``; the gains, vehicle and plant tables
    as ``[gains]``, ``[vehicle]``, ``[plant]`` (or ``[scenario.gains]``, ...)."""
    path = Path(path)
    doc, _text = read_toml(path, "scenario file")
    if not doc:
        raise UserError(f"scenario file {path} is empty; expected a [scenario] table of key = value")
    mapping = doc.get("scenario", doc)
    if not isinstance(mapping, dict):
        raise UserError(f"{path}: scenario must be a table of key = value, got {mapping!r}")
    if mapping is not doc:
        extra = sorted(set(doc) - {"scenario", *SCENARIO_TABLES})
        if extra:
            raise UserError(f"{path}: unknown top-level table(s) {extra}; expected [scenario] and "
                            f"{', '.join(f'[{t}]' for t in SCENARIO_TABLES)}")
        for table in SCENARIO_TABLES:
            if table in doc:
                if table in mapping:
                    raise UserError(f"{path}: give the {table} table once ([{table}] or [scenario.{table}])")
                mapping = {**mapping, table: doc[table]}
    return scenario_from_mapping(mapping, where=str(path))


SCENARIO_TABLES = ("gains", "vehicle", "plant")
"""The name = number tables of a scenario, at the top level of a scenario TOML or inside [scenario]."""

