"""The one results schema, and writers that never leave a half-written file (write, then rename)."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import tempfile
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path

import numpy as np

TIMESERIES_COLUMNS: tuple[str, ...] = (
    "t_s", "sumo_time_s", "s_m", "x_m", "y_m", "psi_rad", "vx_mps", "vy_mps", "r_radps",
    "e_y_m", "e_psi_rad", "y_l_m", "kappa_1pm", "delta_rad", "delta_cmd_rad",
    "delta_cmd_min_rad", "delta_cmd_max_rad", "delta_ff_rad",
    "sigma", "d_true", "d_hat", "theta_norm", "mu", "v_ref_mps", "v_cap_mps",
    "sumo_x_m", "sumo_y_m", "sumo_drift_m", "gap_front_m", "leader_gap_m", "ttc_s", "n_vehicles",
    "next_link_m", "next_link_state",
)
"""One row per SUMO step. ``delta_cmd_rad`` is the law's last (unclipped) command of the step;
``delta_cmd_min_rad`` / ``delta_cmd_max_rad`` the envelope of the applied (clipped) command over the step's
control periods, so chattering at the control rate is visible at the SUMO step; ``delta_ff_rad`` the
feed-forward steering kappa (L + K_v v_x^2) of the nominal model (the part of delta the road demands).
``sigma`` [m/s], ``d_true``/``d_hat`` [m/s] (the mismatched disturbance on
e_y_dot and its estimate), ``theta_norm`` [m/s^2]; NaN where a law or an offline run has no such value.
``sumo_x_m, sumo_y_m`` is the CG that SUMO reports back (from its front-bumper position). The leader
(within 200 m ahead on the ego's route): ``gap_front_m`` SUMO's gap (from the ego's front bumper plus its
minGap to the leader's back), ``leader_gap_m`` the bumper-to-bumper gap (gap_front_m + minGap),
``ttc_s`` the time to collision leader_gap_m / (v_ego - v_leader) while the ego closes in (NaN when it
does not, or without a leader); ``n_vehicles`` the vehicles in SUMO's network after the step (the ego
included). The next junction link that may make the ego stop (a signal, a yield or stop sign; within the
look-ahead of ``sumo_bridge.sumo.rules``): ``next_link_m`` the driving distance from the front bumper to its
stop line, ``next_link_state`` its state (``sumo_bridge.sumo.rules.STATE_CODES``: 0 priority or green, 1
yield, 2 stop sign, 3 yellow, 4 red). NaN where a law or an offline run has no such value."""

_SUFFIX_UNITS = (("_radps", "rad/s"), ("_mps2", "m/s^2"), ("_mps", "m/s"), ("_1pm", "1/m"), ("_rad", "rad"),
                 ("_m", "m"), ("_s", "s"))
TIMESERIES_UNITS: dict[str, str] = {
    c: next((u for suf, u in _SUFFIX_UNITS if c.endswith(suf)), "")
    for c in TIMESERIES_COLUMNS
} | {"sigma": "m/s", "d_true": "m/s", "d_hat": "m/s", "theta_norm": "m/s^2", "mu": "-", "n_vehicles": "-",
                                                                    "next_link_state": "-"}
"""The unit of every time-series column (from its name's suffix; the four diagnostics as documented
above; ``mu`` is dimensionless)."""

Col = IntEnum("Col", [(c.upper(), i) for i, c in enumerate(TIMESERIES_COLUMNS)])
"""Index of each time-series column (``Col.E_Y_M``...), generated from :data:`TIMESERIES_COLUMNS`: the
kernel writes a row by column name, so inserting a column cannot shift the others."""

TRAFFIC_COLUMNS: tuple[str, ...] = ("sumo_time_s", "sumo_x_m", "sumo_y_m", "sumo_drift_m", "gap_front_m",
                                    "leader_gap_m", "ttc_s", "n_vehicles", "next_link_m", "next_link_state")
"""The columns filled from a step's :class:`~sumo_bridge.sim.loop.TrafficContext` (same names)."""

@dataclass(slots=True)
class RunSummary:
    """One run's metrics, the one declaration of the summary schema (:data:`SUMMARY_METRICS` is its field
    names, ``summary.json`` and ``runs.csv`` write them in this order). Statistics at the control rate.

    ``tv_delta_radps`` is the steering total variation per second. Effort beyond what the road demands:
    ``rms_delta_fb_rad`` and ``rms_delta_fb_rate_radps`` are the rms of delta - delta_ff and of its rate
    (delta_ff: the nominal model's steady-state steering for the curvature). Chattering:
    ``cmd_reversals_per_s`` counts reversals of the applied command's direction per second (a sign law
    switching every period reverses at the control rate), ``mean_cmd_p2p_rad`` is the mean over SUMO steps of
    the applied command's peak-to-peak within the step. ``end_reason`` is a short code of why the run ended
    (one of :data:`END_REASONS`); ``failure_reason`` says the same in words, with details.

    The coupling health: ``max_sumo_drift_m`` and ``n_drift_over_1cm`` (SUMO's pose against the model's),
    ``n_off_route_steps`` and ``first_off_route_time_s`` (SUMO steps on which SUMO did not hold the ego on
    its route, so the traffic could not see it; NaN if none), ``sumo_coupled`` (true only for a SUMO run
    with neither drift nor off-route steps, nor a fatal SUMO fault).

    Safety (per SUMO step, over the run): ``min_ttc_s`` the least time to collision with the ego's leader
    (NaN/null if the ego never closed in on one), ``min_leader_gap_m`` the least bumper-to-bumper gap to it
    (NaN/null without a leader); the time-series columns ``ttc_s`` and ``leader_gap_m``.

    A law that plans in Python between kernel calls (``ControllerSpec.planner``: the MPC) reports its
    solves: ``mpc_solves``, ``mpc_failures`` (solves the solver did not report as solved; the last feasible
    plan stayed in force, the run went on) and the median and 99th percentile of the wall time per solve
    (``mpc_solve_median_s``, ``mpc_solve_p99_s``; wall times, so not in ``runs.csv``). 0 and NaN for any
    other law.
    Traffic rules (``sumo_bridge.sumo.rules``, checked every SUMO step from SUMO's link states):
    ``traffic_rules`` is ``obeyed`` (the ego stops for signals and yields), ``ignored``
    (``ignore_traffic_rules``: a closed-track study) or ``none`` (an offline run, no SUMO);
    ``red_light_violations`` counts the stop lines the ego crossed at red, ``right_of_way_violations`` the
    links without priority it entered while SUMO reported them closed, each with its first time (NaN if
    none) and ``traffic_violations`` the first of each kind in words.
    """

    completed: bool  # the run drove its duration or its whole open route
    end_reason: str  # a key of END_REASONS
    failure_reason: str  # why it stopped, in words ("" when completed)
    failure_time_s: float  # when it stopped [s] (NaN when completed)
    t_end_s: float  # the last row's time [s]
    rms_e_y_m: float  # rms of the CG lateral error e_y [m]
    max_abs_e_y_m: float  # max |e_y| [m]
    rms_y_l_m: float  # rms of the look-ahead error y_L [m]
    max_abs_y_l_m: float  # max |y_L| [m]
    rms_e_psi_rad: float  # rms of the heading error [rad]
    rms_delta_rad: float  # rms of the road-wheel angle [rad]
    max_abs_delta_rad: float  # max |delta| [rad]
    rms_delta_rate_radps: float  # rms of d delta / dt [rad/s]
    tv_delta_radps: float  # total variation of delta per second [rad/s]
    saturated_fraction: float  # fraction of control periods at the steering limit [-]
    rate_limited_fraction: float  # fraction of control periods with the steering at its rate limit [-]
    rms_delta_fb_rad: float  # rms of delta - delta_ff [rad]
    rms_delta_fb_rate_radps: float  # rms of d (delta - delta_ff) / dt [rad/s]
    cmd_reversals_per_s: float  # reversals of the applied command's direction per second [1/s]
    mean_cmd_p2p_rad: float  # mean over SUMO steps of the applied command's peak-to-peak [rad]
    max_abs_ay_mps2: float  # max |lateral acceleration| [m/s^2]
    max_abs_beta_rad: float  # max |side-slip angle| [rad]
    max_lateral_demand_mps2: float  # max v_ref^2 |kappa| of the speed profile [m/s^2]
    feasible: bool  # the profile's demand within the friction, every reachable corner steerable (RunSetup.feasible)
    max_sumo_drift_m: float  # max distance of SUMO's pose from the model's [m] (NaN offline)
    n_drift_over_1cm: int  # SUMO steps with a drift over 1 cm
    n_off_route_steps: int  # SUMO steps with the ego off its SUMO route
    first_off_route_time_s: float  # the first of them [s] (NaN if none)
    sumo_coupled: bool  # a SUMO run with no drift, no off-route step, no fatal fault
    collisions: int  # collisions of the ego
    sumo_faults: str  # the SUMO-side faults, first of each kind, "; "-separated
    min_ttc_s: float  # least time to collision with the leader [s] (NaN if never closing in)
    min_leader_gap_m: float  # least bumper-to-bumper gap to the leader [m] (NaN without a leader)
    n_control_steps: int  # control periods simulated
    warnings: str  # the set-up's warnings, "; "-separated
    mpc_solves: int = 0  # solves of a planning law (the MPC's QP)
    mpc_failures: int = 0  # of them failed (max iterations, infeasible): the last feasible plan ran on
    mpc_solve_median_s: float = math.nan  # median wall time per solve [s]
    mpc_solve_p99_s: float = math.nan  # 99th percentile of the wall time per solve [s]
    traffic_rules: str = "none"  # obeyed | ignored (ignore_traffic_rules) | none (offline)
    red_light_violations: int = 0  # stop lines crossed at red
    first_red_light_violation_s: float = math.nan  # the first of them [s] (NaN if none)
    right_of_way_violations: int = 0  # links without priority entered while SUMO reported them closed
    first_right_of_way_violation_s: float = math.nan  # the first of them [s] (NaN if none)
    traffic_violations: str = ""  # the first violation of each kind, in words, "; "-separated
    wall_s: float = math.nan  # wall-clock time of the whole run [s]
    wall_loop_s: float = math.nan  # wall-clock time from SUMO's start on [s]

    def as_dict(self) -> dict:
        """The metrics by name, in :data:`SUMMARY_METRICS` order (the values as computed)."""
        return {name: getattr(self, name) for name in SUMMARY_METRICS}


SUMMARY_METRICS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(RunSummary))
"""The summary metrics by name, in order: the fields of :class:`RunSummary`."""

END_REASONS: dict[str, str] = {
    "duration": "the run reached its duration (completed)",
    "route_end": "the ego reached the end of its open route before the duration (completed)",
    "interrupted": "stopped by Ctrl-C or SIGTERM; the rows up to then are kept",
    "left_road": "|e_y| beyond the lane (max_e_y_m)",
    "spin": "|side-slip| beyond beta_max_rad",
    "nonfinite_state": "the plant state became NaN or infinite (numerical divergence)",
    "nonfinite_command": "the controller's output was NaN or infinite",
    "collision": "a collision with traffic, with on_sumo_fault = stop",
    "sumo_fault": "SUMO removed the ego, could not move it, or raised",
    "stopped": "ended by its caller's cost bound (a tuning candidate that can no longer win); each metric "
               "of sumo_bridge.sim.bounds.BOUNDED_METRICS holds its lower bound at the stop, the rest are NaN",
}
"""The values of a summary's ``end_reason``: ``duration`` or ``route_end`` for a completed run (``completed``
true), else the kind of stop (``completed`` false)."""

COMPLETED_END_REASONS: tuple[str, ...] = ("duration", "route_end")
"""The end reasons of a completed run: it drove its duration, or its whole open route."""

RUNS_ID_COLUMNS: tuple[str, ...] = ("run_id", "name", "status")
"""First columns of a batch's ``runs.csv``. ``name``: the run's readable name (controller, other spec
parameters, seed); ``status``: ``ok`` (the run produced its results; see ``completed``), ``crashed`` (its
worker died on both attempts) or ``error`` (it raised)."""

RUNS_CONTEXT_COLUMNS: tuple[str, ...] = ("route_length_m", "path_smoothing_max_dev_m")
"""Columns of ``runs.csv`` about the route a run drove, after every resolved scenario field (the flat
names of :mod:`sumo_bridge.sim.flat`: ``controller``, ..., ``vehicle.mass_kg``, ``gains.c_1ps``)."""

WALL_METRICS: tuple[str, ...] = ("mpc_solve_median_s", "mpc_solve_p99_s", "wall_s", "wall_loop_s")
"""The summary metrics that are wall-clock times (not deterministic)."""

RUNS_METRICS: tuple[str, ...] = tuple(m for m in SUMMARY_METRICS if m not in WALL_METRICS)
"""The summary metrics of ``runs.csv``: all but wall-clock times, so the table is deterministic."""

TIMING_COLUMNS: tuple[str, ...] = ("run_id", "status", "attempts", "wall_s", "worker")
"""``timing.csv``: the non-deterministic side of a batch (attempts, wall time, worker)."""

CSV_FLOAT_FORMAT = "%.10g"


def file_mode() -> int:
    """The mode a new file gets from the process's umask (0644 under the usual umask 022).

    Read from ``/proc/self/status`` where there is one (no race with other threads); elsewhere by setting
    and restoring the umask."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return 0o666 & ~int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write_bytes(path: Path, data: bytes) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, file_mode())  # mkstemp creates 0600; a result file is as readable as any other
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def format_float(v) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        if math.isnan(v):
            return "nan"
        return CSV_FLOAT_FORMAT % v
    s = "" if v is None else str(v)
    if any(ch in s for ch in ',"\n'):
        s = '"' + s.replace('"', '""') + '"'
    return s


def csv_text(columns, rows) -> str:
    """Deterministic CSV text: fixed float format, '\\n' line ends."""
    out = [",".join(columns)]
    for r in rows:
        out.append(",".join(format_float(v) for v in r))
    return "\n".join(out) + "\n"


def markdown_table(header, rows) -> str:
    """A markdown table, the one writer of every report and table: a header row, the ``|---|`` rule and one
    line per row, cells as ``str(cell)`` with a ``|`` inside a cell (``max |y_L|``) escaped; no final newline.

    Parameters
    ----------
    header : sequence
        The column titles.
    rows : iterable of sequences
        The cells, already formatted as the caller wants them shown (``str`` is applied).
    """
    def esc(c) -> str:
        return str(c).replace("|", "\\|")

    out = ["| " + " | ".join(esc(h) for h in header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(esc(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def write_timeseries(path: Path, data: np.ndarray) -> None:
    """``data``: (n, len(TIMESERIES_COLUMNS)) float array."""
    # one %-format per row (CSV_FLOAT_FORMAT gives "nan" for NaN, as the per-value path): 1.5-2x faster
    fmt = ",".join([CSV_FLOAT_FORMAT] * data.shape[1])
    lines = [",".join(TIMESERIES_COLUMNS), *(fmt % tuple(row) for row in data.tolist())]
    atomic_write_text(path, "\n".join(lines) + "\n")


def _jsonable(v):
    if isinstance(v, (np.floating,)):
        v = float(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.bool_,)):
        return bool(v)
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    return v


def write_json(path: Path, obj) -> None:
    atomic_write_text(path, json.dumps(_jsonable(obj), indent=2, sort_keys=False) + "\n")
