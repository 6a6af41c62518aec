"""Scenarios: frozen dataclasses (from the command line or TOML), validated at the boundary.

Two named configurations (docs/model.md 3.6 and errata E3, E4, E6):

- ``paper``: Table-2 gains as printed; no actuator dynamics, delta = clip(delta_cmd, +-0.5 rad); controller
  and plant at 10 microseconds (5 microseconds when the plant uncertainty is >= 30 %, E4); linear tyre
  with mu scaling the cornering stiffness.
- ``realistic``: 1 kHz control, plant RK4 at 0.25 ms with the steering lag in closed form over each step
  (docs/model.md, plant step); steering limited to 0.5 rad and 0.7 rad/s behind a 5 ms lag (E6); Dugoff
  tyre; the scaled gains of docs/model.md 3.6 (ii).
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass
from pathlib import Path

from vehiclemodel.dynamics import DIST_KINDS
from vehiclemodel.params import TYRE_MODELS, ActuatorParams, VehicleParams
from vehiclemodel.profile import SPEED_PROFILES

from ..errors import UserError, did_you_mean, did_you_mean_all
from .fields import FieldSpec, check, check_number, coerce, declare, resolve

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


PLANT_INTEGRATORS = ("rk4", "rk4-exact-lag")
"""How the plant is integrated: every state by classical RK4, or RK4 with the rate-limited steering lag in
closed form over each step (:mod:`vehiclemodel.stepping`; a rate-limited actuator only)."""


@dataclass(frozen=True)
class RunConfig:
    name: str
    dt_control_s: float
    dt_control_high_uncertainty_s: float
    n_sub: int  # RK4 sub-steps of the plant per control period
    actuator: ActuatorParams
    tyre: str
    summary: str
    integrator: str = "rk4"  # one of PLANT_INTEGRATORS


CONFIGS: dict[str, RunConfig] = {
    "paper": RunConfig(
        "paper", 1e-5, 5e-6, 1, ActuatorParams(mode="direct", delta_max_rad=0.5), "linear-mu",
        "Table-2 gains, 10 us (5 us at >=30 % uncertainty), steering clipped at 0.5 rad, linear mu*C tyre",
    ),
    # the plant step: 4 RK4 steps per period with the lag exact keep the step-doubling estimate of the e_y
    # error below 1e-6 m on every catalogue network and smooth closed loop (docs/model.md, plant step)
    "realistic": RunConfig(
        "realistic", 1e-3, 1e-3, 4,
        ActuatorParams(mode="rate", delta_max_rad=0.5, rate_max_radps=0.7, tau_s=0.005), "dugoff",
        "1 kHz control, 0.5 rad / 0.7 rad/s steering with 5 ms lag, Dugoff tyre, scaled gains",
        "rk4-exact-lag",
    ),
}


START_STATES = ("straight", "steady")
"""How a run starts (``start_state``): see vehiclemodel/steady.py for steady cornering."""

NOISE_CHANNELS = {"e_y": ("noise_e_y_m", "m"), "e_psi": ("noise_e_psi_rad", "rad"), "r": ("noise_r_radps", "rad/s"),
                  "v_y": ("noise_v_y_mps", "m/s"), "v_x": ("noise_v_x_mps", "m/s")}
"""The measured channels that take sensor noise (``--noise CHANNEL=STD``): channel -> (field, unit), in the
kernel's channel order."""

NOISE_FIELDS = tuple(f for f, _unit in NOISE_CHANNELS.values())
"""Scenario fields of the sensor-noise standard deviations, in the kernel's channel order."""

TRAFFIC_SPEEDS = ("lane", "feasible")
"""``traffic_speed``: the traffic drives the lane limits, or limits capped where the curvature allows less
(``sumo_bridge.sumo.curvespeed``)."""
SEED_MAX = 2**31 - 1  # SUMO's --seed is a 32-bit integer
SUMO_TIME_RES_S = 0.001  # SUMO's default time resolution: step lengths are whole milliseconds
MAX_SUMO_STEPS = 2_000_000  # one run's time series is held in memory (26 float64 per SUMO step)
MIN_DT_CONTROL_S = 1e-6  # the paper's finest control period is 5 us
MAX_DELAY_PERIODS = 10_000


def _controller_names() -> tuple[str, ...]:
    from controllers.registry import CONTROLLERS  # read when needed: the registry imports every law

    return tuple(CONTROLLERS)


def _noise(channel: str) -> dataclasses.Field:
    field, unit = NOISE_CHANNELS[channel]
    return declare(0.0, f"sensor noise on the measured {channel} (standard deviation, white, seeded by seed); "
                        "0 = exact", unit=unit, ge=0.0, flag=f"--noise {channel}=STD")


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """Everything that defines one run. SI units; ``None`` means "from the network / configuration".

    Each field is declared once, with its meaning, unit, range or choices and command-line option
    (:mod:`sumo_bridge.sim.fields`; ``docs/scenario.md`` is the table generated from it). The field order
    is that of ``scenario.json`` and of the ``runs.csv`` columns, which committed results hold: append new
    fields, do not reorder.
    """

    network: str = declare("paper_track", "catalogue name or path to a .net.xml, .net.xml.gz or .osm",
                           flag="--network")
    route: str = declare("", "route name from the catalogue, 'auto' (sharpest drivable curves), 'FROM..TO' or "
                             "'FROM..VIA..TO' (edges; routed by SUMO's duarouter for a passenger car) or an edge "
                             "list 'e1,e2,...' (a closing list is a circuit; '@N' = N laps; ids may start with '-', "
                             "as OSM ids do)", default_text="the network's default route", flag="--route")
    controller: str = declare("st-smc", "the control law", choices=_controller_names, noun="controller",
                              allowed="a law of `lateral-study controllers`", flag="--controller", metavar="NAME")
    config: str = declare("realistic", "the configuration: control period, actuator, tyre and gains (docs/model.md 3.6)",
                          choices=tuple(CONFIGS), noun="configuration", flag="--config", metavar="NAME")
    duration_s: float = declare(90.0, "simulated time", unit="s", gt=0.0, flag="--duration", metavar="S")
    traffic: int = declare(20, "synthetic background vehicles on the route's roads", ge=0,
                           default_text="20; 0 with sumocfg or routes, whose demand is the traffic",
                           flag="--traffic", metavar="N")
    # an open route keeps its traffic; False: it thins out as vehicles leave
    traffic_refill: bool = declare(True, "replace a background vehicle that reaches the route's end by one "
                                         "entering at its start; false: the traffic thins out",
                                   flag="--no-traffic-refill")
    traffic_speed_factor: float = declare(
        1.0, "mean desired speed of the traffic over the lane limit (SUMO's speed factor, spread 0.1); below 1 "
             "the ego catches up, follows and brakes", gt=0.0, le=2.0, flag="--traffic-speed-factor", metavar="F")
    traffic_speed: str = declare(
        "lane", "lane: the traffic drives SUMO's lane limits (SUMO does not slow for curves inside an edge); "
                "feasible: every lane of the route's edges is limited to what its curvature allows, "
                "sqrt(friction_margin mu g/|kappa|) over the traffic's largest speed factor, so it slows in "
                "the curves as the ego does", choices=TRAFFIC_SPEEDS, flag="--traffic-speed", metavar="NAME")
    seed: int = declare(0, "random seed of the traffic, SUMO and the sensor noise", ge=0, le=SEED_MAX,
                        flag="--seed")
    speed_profile: str = declare("feasible", "feasible: lane limits capped by sqrt(friction_margin mu g/|kappa|) "
                                             "and the steering limits; as-stated: lane limits only",
                                 choices=SPEED_PROFILES, flag="--speed-profile", metavar="NAME")
    friction_margin: float = declare(0.8, "feasible profile: curves driven at most at sqrt(margin mu g/|kappa|)",
                                     gt=0.0, le=1.0, flag="--friction-margin", metavar="F")
    # the rest of the steering limits is the controller's
    steering_margin: float = declare(0.8, "feasible profile: the path's steady-state steering at most this "
                                          "fraction of the configuration's steering angle and rate limits",
                                     gt=0.0, le=1.0, flag="--steering-margin", metavar="F")
    mu: float | None = declare(None, "constant tyre-road friction on every route lane", gt=0.0, le=2.0,
                               default_text="the lanes' friction", flag="--mu")
    # SUMO's lanes and the plant get the same values
    mu_profile: str = declare("none", "'none', or a friction profile the network ships (one value per lane; "
                                      "paper_track's 'paper-cos' is test 1's mu in [0.8, 1])",
                              allowed="none or a profile of the network")
    uncertainty: float = declare(0.0, "plant m, C_f, C_r scaled by (1 + uncertainty), e.g. 0.15", ge=-0.9, le=5.0,
                                 flag="--uncertainty", metavar="X")
    tyre: str | None = declare(None, "plant tyre model", choices=TYRE_MODELS,
                               default_text="the configuration's", flag="--tyre", metavar="NAME")
    disturbance: str = declare("none", "mismatched disturbance on e_y_dot", choices=DIST_KINDS,
                               flag="--disturbance", metavar="NAME")
    d_amp_mps: float = declare(1.0, "disturbance amplitude", unit="m/s")
    d_t0_s: float = declare(10.0, "disturbance start", unit="s")
    d_period_s: float = declare(20.0, "disturbance period", unit="s", gt=0.0)
    lookahead_m: float = declare(5.0, "look-ahead distance L_s of y_L (docs/model.md 1.2)", unit="m", gt=0.0,
                                 flag="--lookahead", metavar="M")
    noise_e_y_m: float = _noise("e_y")
    noise_e_psi_rad: float = _noise("e_psi")
    noise_r_radps: float = _noise("r")
    noise_v_y_mps: float = _noise("v_y")
    noise_v_x_mps: float = _noise("v_x")
    delay_periods: int = declare(0, "measurement delay: the law sees the state of this many periods ago",
                                 unit="control periods", ge=0, le=MAX_DELAY_PERIODS, flag="--delay", metavar="N")
    # the time series is per SUMO step, so it aliases chattering; the trace shows it at its true frequency
    trace_start_s: float = declare(0.0, "start of the control-rate trace of the steering command (trace.csv)",
                                   unit="s", ge=0.0, flag="--trace START,DURATION")
    trace_duration_s: float = declare(0.0, "length of the trace; 0 = none", unit="s", ge=0.0, le=10.0,
                                      flag="--trace START,DURATION")
    dt_control_s: float | None = declare(None, "control period", unit="s", ge=MIN_DT_CONTROL_S,
                                         default_text="the configuration's", flag="--dt-control",
                                         metavar="S")
    sumo_step_s: float = declare(0.01, "SUMO step length (a whole number of milliseconds)", unit="s", gt=0.0,
                                 flag="--sumo-step", metavar="S")
    # on, traffic sees the ego's lateral position (a partial intrusion into the next lane, lateral collisions);
    # off, SUMO steps 2.5-6x faster (lateral-study bench, 50-500 vehicles)
    sumo_lateral_resolution_m: float = declare(
        0.8, "SUMO's sublane resolution (--lateral-resolution); 0 = sublane model off: SUMO steps 2.5-6x faster, "
             "but neighbours no longer see a partial lane intrusion", unit="m", ge=0.0,
        flag="--sumo-lateral-resolution", metavar="M")
    e_y0_m: float = declare(0.0, "initial lateral offset", unit="m", flag="--e-y0", metavar="M")
    start_state: str = declare("straight", "the plant at t = 0: straight (lateral velocity, yaw rate and steering "
                                           "0), or steady (the plant's steady cornering at the start's curvature "
                                           "and speed, heading along the path's velocity: what tune and fair "
                                           "studies start in)", choices=START_STATES, flag="--start",
                               metavar="NAME")
    max_e_y_m: float | None = declare(None, "'left the road' bound on |e_y|", unit="m", gt=0.0,
                                      default_text="half the lane width")
    beta_max_rad: float = declare(0.5, "'spin' bound on |side-slip|", unit="rad", gt=0.0, le=1.5)
    a_acc_mps2: float = declare(3.0, "speed profile's acceleration limit", unit="m/s^2", gt=0.0)
    a_dec_mps2: float = declare(3.0, "speed profile's braking limit", unit="m/s^2", gt=0.0)
    path_tol_m: float | None = declare(None, "smoothing tolerance to SUMO's lane centre", unit="m", gt=0.0,
                                       default_text="the network's")
    use_bracket: bool = declare(True, "include the known term of (C1) in the nominal model")
    gains: tuple = declare((), "overrides of the controller's gains (name = value; `lateral-study controllers` "
                               "lists them)", flag="--gain NAME=VALUE")
    on_sumo_fault: str = declare("continue", "at a SUMO fault (a collision, the ego off its route): stop the "
                                             "run, or count it and continue (a fatal one, the ego removed or "
                                             "teleported, always stops it)", choices=("stop", "continue"))
    vehicle: tuple = declare((), "overrides of VehicleParams fields (name = value; plant and nominal model alike)")
    # Monte Carlo draws live here
    plant: tuple = declare((), "the plant only: VehicleParams fields scaled by these factors after uncertainty "
                               "(name = factor; the controller keeps the nominal model)")
    actuator_tau_s: float | None = declare(None, "steering lag of the rate-limited actuator", unit="s", gt=0.0,
                                           le=1.0, default_text="the configuration's")
    # your own SUMO scenario. The demand runs as written; ``traffic`` adds synthetic vehicles on top (0 when a
    # demand is given and traffic is not, see scenario_from_mapping). Relative paths are relative to the
    # current folder; inside the .sumocfg, to its folder (as in SUMO).
    sumocfg: str = declare("", "your own SUMO scenario: a .sumocfg (its net, demand and options), or a catalogue "
                               "network that ships one (a10kw_exit); its demand is the traffic",
                           default_text="none", flag="--sumocfg")
    routes: str = declare("", "SUMO route files (vehicles, flows, trips; comma-separated), beside network or "
                              "replacing the .sumocfg's", default_text="none", flag="--routes",
                          metavar="FILE[,FILE]")
    additional: str = declare("", "SUMO additional files (vTypes, calibrators, ...; comma-separated), beside "
                                  "network or replacing the .sumocfg's", default_text="none", flag="--additional",
                              metavar="FILE[,FILE]")
    # the run's t_s = 0 from then on; the demand runs from SUMO's begin, so the road has filled by then
    ego_depart_s: float | None = declare(None, "SUMO time at which the ego enters its route", unit="s", ge=0.0,
                                         default_text="SUMO's begin", flag="--ego-depart", metavar="S")
    # the plant step (docs/model.md, plant step); left unset (None), the run id is that of a scenario without them
    plant_substeps: int | None = declare(None, "plant steps per control period (the plant step is the control "
                                               "period over this)", ge=1, le=10_000,
                                         default_text="the configuration's: 4 (realistic), 1 (paper)",
                                         flag="--plant-substeps", metavar="N")
    plant_integrator: str | None = declare(None, "rk4: every plant state by RK4; rk4-exact-lag: RK4 with the "
                                                 "steering lag in closed form over each step (rate-limited "
                                                 "actuator)", choices=PLANT_INTEGRATORS,
                                           default_text="the configuration's: rk4-exact-lag (realistic), rk4 "
                                                        "(paper)", flag="--plant-integrator", metavar="NAME")
    # the demand before ego_depart_s runs at this step and is handed over as SUMO's saved state (sumo/warmup.py)
    warmup_step_s: float | None = declare(None, "SUMO step of the warm-up before the ego departs (ego_depart_s), "
                                                "handed over to the run as SUMO's saved state and cached; "
                                                "sumo_step_s: the run's own SUMO at its step (slow, exact)",
                                          unit="s", gt=0.0, default_text="the configuration's step-length, "
                                          "else SUMO's 1 s", flag="--warmup-step", metavar="S")
    # closed tracks: the ego drives its speed profile whatever the signals; the violations are still counted
    ignore_traffic_rules: bool = declare(False, "the ego ignores traffic signals and right of way (studies on "
                                                "closed tracks); the red-light and right-of-way violations are "
                                                "still checked every SUMO step and reported",
                                         flag="--ignore-traffic-rules")

    def __post_init__(self) -> None:
        for name, spec in SCENARIO_SPECS.items():  # values, not spellings: mu = 1 is mu = 1.0
            v = getattr(self, name)
            c = coerce(spec, v)
            if c is not v:
                object.__setattr__(self, name, c)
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
    def resolved_plant_substeps(self) -> int:
        """Plant steps per control period: ``plant_substeps``, else the configuration's."""
        return self.plant_substeps if self.plant_substeps is not None else self.run_config.n_sub

    @property
    def resolved_plant_integrator(self) -> str:
        """One of :data:`PLANT_INTEGRATORS`: ``plant_integrator``, else the configuration's."""
        return self.plant_integrator or self.run_config.integrator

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


SCENARIO_SPECS: dict[str, FieldSpec] = resolve(Scenario)
"""The declaration of every Scenario field (:mod:`sumo_bridge.sim.fields`), in field order."""

SCENARIO_FIELDS = {f.name: f for f in dataclasses.fields(Scenario)}


def validate(sc: Scenario) -> None:
    """Raise UserError naming the field and the allowed values: each field against its declaration, then
    the rules that tie fields together."""
    for name, spec in SCENARIO_SPECS.items():
        check(spec, getattr(sc, name))
    cross_field_rules(sc)


def cross_field_rules(sc: Scenario) -> None:
    """The checks no single field's declaration can make (each field is valid on its own by now)."""
    ms = sc.sumo_step_s / SUMO_TIME_RES_S
    if sc.sumo_step_s < SUMO_TIME_RES_S or abs(ms - round(ms)) > 1e-6 * ms:
        raise UserError(f"sumo_step_s must be a positive multiple of SUMO's time resolution "
                        f"{SUMO_TIME_RES_S:g} s, got {sc.sumo_step_s!r}")
    if sc.warmup_step_s is not None:
        ws = sc.warmup_step_s / SUMO_TIME_RES_S
        if abs(ws - round(ws)) > 1e-6 * ws or sc.warmup_step_s < sc.sumo_step_s - 1e-12:
            raise UserError(f"warmup_step_s must be a multiple of SUMO's time resolution {SUMO_TIME_RES_S:g} s "
                            f"and at least sumo_step_s {sc.sumo_step_s:g} s, got {sc.warmup_step_s!r}")
    if sc.duration_s < sc.sumo_step_s:
        raise UserError(f"duration_s {sc.duration_s:g} s is shorter than one SUMO step {sc.sumo_step_s:g} s")
    if sc.duration_s / sc.sumo_step_s > MAX_SUMO_STEPS:
        raise UserError(f"duration_s / sumo_step_s = {sc.duration_s / sc.sumo_step_s:.3g} SUMO steps; at most "
                        f"{MAX_SUMO_STEPS:,} are allowed in one run (one time-series row each)")
    if not sc.mu_profile.strip():
        raise UserError(f"mu_profile must be 'none' or the name of a network's friction profile, "
                        f"got {sc.mu_profile!r}")
    if sc.mu_profile != "none" and sc.mu is not None:
        raise UserError("give either mu (constant friction) or mu_profile, not both")
    dt = sc.resolved_dt_control_s
    ratio = sc.sumo_step_s / dt
    if abs(ratio - round(ratio)) > 1e-6 * ratio or round(ratio) < 1:
        raise UserError(f"the control step {dt:g} s must divide the SUMO step {sc.sumo_step_s:g} s")
    if sc.actuator_tau_s is not None and sc.run_config.actuator.mode != "rate":
        raise UserError(f"actuator_tau_s needs a rate-limited actuator; configuration {sc.config!r} "
                        "applies the command directly")
    if sc.plant_integrator == "rk4-exact-lag" and sc.run_config.actuator.mode != "rate":
        raise UserError(f"plant_integrator rk4-exact-lag needs a rate-limited actuator; configuration "
                        f"{sc.config!r} applies the command directly (it has no lag to integrate)")
    _check_tables(sc)


def _check_tables(sc: Scenario) -> None:
    """The entries of the name = number tables: finite gains (their names are checked against the law when
    the run is set up), known and positive vehicle parameters, plant factors in (0, 10]."""
    for k, v in sc.gains:
        check_number(f"gain {k}", v)
    known = [f.name for f in dataclasses.fields(VehicleParams)]
    for table, words, le in (("vehicle", "vehicle {k}", None), ("plant", "plant {k} (a factor)", 10.0)):
        for k, v in getattr(sc, table):
            if k not in known:
                raise UserError(f"unknown {table} parameter {k!r}{did_you_mean(k, known)}; known: {', '.join(known)}")
            check_number(words.format(k=k), v, gt=0.0, le=le)


def scenario_from_mapping(d: dict, where: str = "scenario") -> Scenario:
    """Build a Scenario from a TOML-like mapping; unknown keys and wrong types are UserErrors."""
    if not isinstance(d, dict):
        raise UserError(f"{where}: the scenario must be a table of key = value, got {type(d).__name__}")
    unknown = sorted(set(d) - set(SCENARIO_FIELDS))
    if unknown:
        raise UserError(f"{where}: unknown key(s) {unknown}{did_you_mean_all(unknown, SCENARIO_FIELDS)}; allowed: "
                        f"{', '.join(SCENARIO_FIELDS)}")
    kw = dict(d)
    if has_demand(kw) and "traffic" not in kw:  # the user's demand is the traffic; synthetic only if asked
        kw["traffic"] = 0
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

