"""The one co-simulation loop.

Per SUMO step (``sumo_step_s``): the compiled kernel advances plant + controller over the step's control
periods; the ego's true pose is written into SUMO (``moveToXY`` at the front bumper, keepRoute 3) with its
true speed; SUMO steps; the pose SUMO reports is read back and compared with the model's; the leader's
gap gives SUMO's car-following speed, which caps the ego's speed target for the next step.

The loop is SUMO-agnostic: a :class:`TrafficBackend` (``SumoBackend`` or the offline ``NullBackend``)
does the talking.
"""

from __future__ import annotations

import math
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from controllers import registry
from controllers.base import N_DIAG, N_NOM, N_OBS, Nom, gains_to_array, replace_gains
from vehiclemodel.dynamics import N_X, X, plant_array
from vehiclemodel.params import VehicleParams
from vehiclemodel.path import PathCol, ReferencePath, path_pose
from vehiclemodel.profile import max_lateral_demand, speed_profile

from .errors import UserError
from .kernel import FAILURE_REASONS, N_LIM, St, Status, make_advance, new_stats, record_row
from .results import TIMESERIES_COLUMNS
from .scenario import Scenario

COL = {c: i for i, c in enumerate(TIMESERIES_COLUMNS)}


@dataclass
class RunSetup:
    """Everything resolved from a Scenario before the loop starts (no SUMO running yet)."""

    scenario: Scenario
    path: ReferencePath
    net_file: Path | None
    route_edges: tuple[str, ...]
    lane_ids: list[str]
    lane_idx: np.ndarray | None
    start_s_m: float
    vehicle: VehicleParams
    plant: np.ndarray
    nom: np.ndarray
    spec: object
    gains: object
    gains_arr: np.ndarray
    max_lateral_demand_mps2: float
    feasible: bool
    info: dict = field(default_factory=dict)


def lane_frictions(net_file: Path) -> dict[str, float]:
    """Lane ``friction`` attributes of a .net.xml (sumolib does not read them); default 1."""
    out: dict[str, float] = {}
    try:
        import gzip

        opener = gzip.open if str(net_file).endswith(".gz") else open
        with opener(net_file, "rb") as fh:
            for _ev, el in ET.iterparse(fh):
                if el.tag == "lane" and "friction" in el.attrib:
                    out[el.attrib["id"]] = float(el.attrib["friction"])
                el.clear()
    except (ET.ParseError, OSError, ValueError) as exc:
        raise UserError(f"network file {net_file} is malformed: {exc}") from None
    return out


MU_PROFILE_PAPER_COS = (0.9, 0.1, 30.0)
"""model.md 5.2 test 1: mu(t) = 0.9 + 0.1 cos(2 pi t / 30), t = paper time of the road position."""


def profile_lane_frictions(sc: Scenario, path: ReferencePath, lane_idx: np.ndarray, lanes: list[str],
                           start_s_m: float) -> dict[str, float]:
    """Per-lane friction of ``sc.mu_profile`` (SUMO holds one friction per lane).

    ``paper-cos``: each route lane gets the mean over its path grid points of
    ``0.9 + 0.1 cos(2 pi t(s) / 30)``, where ``t(s)`` is the paper time at which the paper's reference
    reaches the road position ``s`` (:func:`sumo_bridge.paper_track.t_of_s_ref_s`); a lane without grid
    points (a short junction lane) takes the previous lane's value. The same values go into the SUMO
    lanes (``lane.setFriction``) and the path's ``MU`` row, so the plant sees the network's friction.
    """
    if sc.mu_profile != "paper-cos":
        raise UserError(f"unknown mu_profile {sc.mu_profile!r}")
    if sc.network != "paper_track":
        raise UserError("mu_profile 'paper-cos' is defined in paper time; it needs network 'paper_track'")
    from .paper_track import t_of_s_ref_s

    m0, m1, per = MU_PROFILE_PAPER_COS
    mu_s = m0 + m1 * np.cos(2.0 * math.pi * t_of_s_ref_s(path.s_m - start_s_m) / per)
    out: dict[str, float] = {}
    prev = float(mu_s[0])
    for k, lid in enumerate(lanes):
        sel = lane_idx == k
        val = round(float(mu_s[sel].mean()), 4) if np.any(sel) else prev
        out[lid] = val
        prev = val
    return out


def nominal_array(vehicle: VehicleParams, lookahead_m: float, delta_max_rad: float, use_bracket: bool) -> np.ndarray:
    nom = np.zeros(N_NOM)
    nom[Nom.MASS_KG] = vehicle.mass_kg
    nom[Nom.IZ_KGM2] = vehicle.yaw_inertia_kgm2
    nom[Nom.LF_M] = vehicle.lf_m
    nom[Nom.LR_M] = vehicle.lr_m
    nom[Nom.CF_N_PER_RAD] = vehicle.cf_n_per_rad
    nom[Nom.CR_N_PER_RAD] = vehicle.cr_n_per_rad
    nom[Nom.LOOKAHEAD_M] = lookahead_m
    nom[Nom.DELTA_MAX_RAD] = delta_max_rad
    nom[Nom.USE_BRACKET] = 1.0 if use_bracket else 0.0
    return nom


def controller_gains(sc: Scenario):
    spec = registry.CONTROLLERS[sc.controller]
    base = spec.gains.get(sc.config) or spec.gains["realistic"]
    try:
        gains = replace_gains(base, sc.gains_dict())
    except (KeyError, ValueError, TypeError) as exc:
        raise UserError(str(exc).strip("'\"")) from None
    return spec, gains


def finish_path(path: ReferencePath, sc: Scenario) -> ReferencePath:
    """Fill friction (scenario override) and the speed profile (lane limits -> feasible/as-stated)."""
    g = path.grid.copy()
    if sc.mu is not None:
        g[PathCol.MU] = sc.mu
    v = speed_profile(path.ds_m, g[PathCol.VREF_MPS], g[PathCol.KAPPA_1PM], g[PathCol.MU],
                      sc.speed_profile, sc.a_acc_mps2, sc.a_dec_mps2, closed=path.closed)
    g[PathCol.VREF_MPS] = v
    g[PathCol.DVREF_DS_1PS] = np.gradient(v, path.ds_m)
    return ReferencePath(path.ds_m, g, path.closed, dict(path.info))


def feasibility(path: ReferencePath, start_s_m: float, duration_s: float) -> tuple[float, bool]:
    """Largest v_ref^2 |kappa| over the part of the path reachable in the run, against mu g."""
    s = path.s_m
    v = path.col(PathCol.VREF_MPS)
    reach = start_s_m + duration_s * float(np.max(v)) + 50.0
    m = (s >= start_s_m - 1.0) & (s <= reach)
    ay = v[m] ** 2 * np.abs(path.col(PathCol.KAPPA_1PM)[m])
    mu = path.col(PathCol.MU)[m]
    demand = float(ay.max()) if ay.size else 0.0
    return demand, bool(np.all(ay <= mu * 9.81 + 1e-9))


def prepare(sc: Scenario, path: ReferencePath | None = None) -> RunSetup:
    """Resolve the network, route, path, plant and controller of a scenario (UserError on bad input)."""
    from . import network as netmod  # sumolib lives there

    spec, gains = controller_gains(sc)
    rc = sc.run_config
    try:
        vehicle = VehicleParams(**sc.vehicle_dict())
    except (TypeError, ValueError) as exc:
        raise UserError(f"vehicle: {exc}") from None
    lane_ids: list[str] = []
    lane_idx = None
    net_file = None
    route_edges: tuple[str, ...] = ()
    start_s = 10.0
    info_lane_friction: dict[str, float] = {}
    if path is None:
        entry = netmod.resolve_network(sc.network)
        net_file = entry.net_file
        fr = lane_frictions(net_file)
        net = netmod.read_net(net_file)
        rspec = netmod.resolve_route(entry, sc.route, net)
        # issue 6: the network's tolerance policy, closed circuits (path.info carries laps and vclass)
        geom, path, lane_idx = netmod.route_path(entry, net, rspec, sc.path_tol_m)
        if sc.mu_profile != "none":
            fr = profile_lane_frictions(sc, path, lane_idx, geom.lanes_in_order, rspec.start_s_m)
            info_lane_friction = fr
        mu = np.array([fr.get(geom.lanes_in_order[i], 1.0) for i in lane_idx])
        path = path.with_column(PathCol.MU, mu)
        lane_ids = geom.lanes_in_order
        route_edges = netmod.sumo_route_edges(rspec, path, rspec.start_s_m, sc.duration_s)  # laps repeated
        start_s = rspec.start_s_m
    path = finish_path(path, sc)
    demand, feasible = feasibility(path, start_s, sc.duration_s)
    plant_vehicle = vehicle.perturbed(sc.uncertainty)
    plant = plant_array(plant_vehicle, rc.actuator, tyre=sc.resolved_tyre,
                        a_acc_mps2=max(sc.a_acc_mps2, 0.1), a_dec_mps2=max(sc.a_dec_mps2, 0.1) * 2.0,
                        disturbance=sc.disturbance, d_amp_mps=sc.d_amp_mps, d_t0_s=sc.d_t0_s,
                        d_period_s=sc.d_period_s, kv_cap_1ps=1.0 / sc.sumo_step_s)
    nom = nominal_array(vehicle, sc.lookahead_m, rc.actuator.delta_max_rad, sc.use_bracket)
    if spec.preview is not None:
        nom[Nom.PREVIEW_BASE_M], nom[Nom.PREVIEW_TIME_S] = spec.preview(gains)
    info = {"warnings": stability_warnings(sc, gains, vehicle, plant_vehicle)}
    if info_lane_friction:
        info["lane_friction"] = info_lane_friction
    return RunSetup(sc, path, net_file, route_edges, lane_ids, lane_idx, start_s, vehicle, plant, nom,
                    spec, gains, gains_to_array(gains), demand, feasible, info=info)


def b1_of(v: VehicleParams, lookahead_m: float) -> float:
    """b1 = C_f/m + L_s l_f C_f / I_z of (C1) [(m/s^2)/rad]."""
    return v.cf_n_per_rad / v.mass_kg + lookahead_m * v.lf_m * v.cf_n_per_rad / v.yaw_inertia_kgm2


def stability_warnings(sc: Scenario, gains, nominal: VehicleParams, plant: VehicleParams) -> list[str]:
    """Errata E4: the reaching law's boundary layer is discrete-time stable only if
    k1 alpha Ts (b/b_hat) < 2, with the plant's true b against the nominal b_hat."""
    out = []
    if hasattr(gains, "k1_mps2") and hasattr(gains, "alpha"):
        ratio = b1_of(plant, sc.lookahead_m) / b1_of(nominal, sc.lookahead_m)
        g = gains.k1_mps2 * gains.alpha * sc.resolved_dt_control_s * ratio
        if g >= 2.0:
            out.append(f"discrete stability bound violated: k1 alpha Ts b/b_hat = {g:.3g} >= 2 "
                       f"(k1 = {gains.k1_mps2:g}, alpha = {gains.alpha:g}, Ts = {sc.resolved_dt_control_s:g} s, "
                       f"b/b_hat = {ratio:.3f}); expect a chattering limit cycle (errata E4)")
    return out


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


class NullBackend:
    """No traffic, no SUMO: the same loop offline (tests, pure-numerics studies)."""

    name = "null"

    def start(self, setup: RunSetup, x0_pose) -> None:
        pass

    def step(self, t_s, pose, vx_mps, s_m):
        return {"sumo_time_s": math.nan, "sumo_x_m": math.nan, "sumo_y_m": math.nan,
                "drift_m": math.nan, "v_cap_mps": math.inf, "gap_m": math.nan,
                "collisions": 0, "fault": ""}

    def close(self) -> None:
        pass


def run_episode(setup: RunSetup, backend=None, progress=None) -> tuple[np.ndarray, dict]:
    """Run one scenario; returns (timeseries rows, summary). Never raises on a diverging run."""
    sc = setup.scenario
    backend = backend or NullBackend()
    wall0 = time.perf_counter()
    dt = sc.resolved_dt_control_s
    n_ctrl = int(round(sc.sumo_step_s / dt))
    n_sub = setup.scenario.run_config.n_sub
    n_steps = int(round(sc.duration_s / sc.sumo_step_s))
    path = setup.path
    grid, ds, closed = path.grid, path.ds_m, path.closed
    x = np.zeros(N_X)
    x[X.S_M] = setup.start_s_m
    x[X.E_Y_M] = sc.e_y0_m
    x[X.VX_MPS] = path.at(setup.start_s_m, PathCol.VREF_MPS)
    obs = np.zeros(N_OBS)
    from .kernel import fill_obs, fill_preview

    fill_obs(obs, x, 0.0, dt, setup.plant, grid, ds, closed, math.inf)
    if setup.nom[Nom.PREVIEW_BASE_M] > 0 or setup.nom[Nom.PREVIEW_TIME_S] > 0:
        fill_preview(obs, x, grid, ds, closed, setup.nom[Nom.PREVIEW_BASE_M], setup.nom[Nom.PREVIEW_TIME_S])
    mem = np.asarray(setup.spec.init_memory(setup.gains_arr, setup.nom, obs), dtype=np.float64)
    diag = np.full(N_DIAG, np.nan)
    stats = new_stats()
    lim = np.zeros(N_LIM)
    lim[0] = sc.max_e_y_m or 0.0
    lim[1] = sc.beta_max_rad
    lim[2] = (path.length_m - 1.0) if not closed else 0.0
    work = np.zeros(N_X)
    rows = np.full((n_steps + 1, len(TIMESERIES_COLUMNS)), np.nan)
    ls = sc.lookahead_m

    nan_ctx = np.full(6, np.nan)

    def record_state(i, t):
        """Row i from the model state; the SUMO columns are filled by ``record_sumo`` once SUMO stepped."""
        return record_row(rows[i], x, t, grid, ds, closed, ls, setup.plant, diag, stats, nan_ctx)

    def record_sumo(i, ctx):
        r = rows[i]
        r[COL["sumo_time_s"]] = ctx["sumo_time_s"]
        r[COL["v_cap_mps"]] = ctx["v_cap_mps"] if math.isfinite(ctx["v_cap_mps"]) else math.nan
        r[COL["sumo_x_m"]] = ctx["sumo_x_m"]
        r[COL["sumo_y_m"]] = ctx["sumo_y_m"]
        r[COL["sumo_drift_m"]] = ctx["drift_m"]
        r[COL["gap_front_m"]] = ctx["gap_m"]

    pose0 = path_pose(grid, ds, closed, x[X.S_M], x[X.E_Y_M], x[X.E_PSI_RAD])
    try:
        backend.start(setup, pose0)
    except UserError:
        backend.close()
        raise
    except Exception as exc:  # libsumo/TraCI refused the set-up (route, vehicle type, insertion)
        backend.close()
        raise UserError(f"SUMO could not set up the run on {setup.net_file}: "
                        f"{_one_line(exc)}") from None
    ctx = {"sumo_time_s": math.nan, "sumo_x_m": math.nan, "sumo_y_m": math.nan, "drift_m": math.nan,
           "v_cap_mps": math.inf, "gap_m": math.nan, "collisions": 0, "fault": ""}
    record_state(0, 0.0)
    record_sumo(0, ctx)
    loop0 = time.perf_counter()  # SUMO is up: from here on it is the per-step cost
    status = Status.OK
    t = 0.0
    i_last = 0
    max_drift = 0.0
    n_drift = 0
    collisions = 0
    faults: list[str] = []
    seen_faults: set[str] = set()
    failure_time = math.nan
    reason = ""

    advance = make_advance(setup.spec.step)

    def segment(i, v_cap):
        """Advance the model over SUMO step i (control periods from t = (i-1) sumo_step_s)."""
        return advance(x, (i - 1) * sc.sumo_step_s, n_ctrl, n_sub, dt, v_cap, setup.plant, grid, ds, closed,
                       setup.nom, setup.gains_arr, mem, diag, obs, stats, lim, work)

    # Tried and measured: integrating step i+1 on a second thread (nogil kernel) while SUMO executes step
    # i made runs 1.6-1.7x *slower* here (2 vCPUs), so the loop stays sequential.
    try:
        v_cap = math.inf
        for i in range(1, n_steps + 1):
            code, k_done = segment(i, v_cap)
            t = (i - 1) * sc.sumo_step_s + k_done * dt
            if code != 0:
                status = Status(code)
                record_state(i, t)
                record_sumo(i, ctx)
                i_last = i
                failure_time = t
                reason = FAILURE_REASONS[status]
                break
            px, py, ppsi = record_state(i, t)
            i_last = i
            try:
                ctx = backend.step(t, (px, py, ppsi), x[X.VX_MPS], x[X.S_M])
            except Exception as exc:  # a SUMO-side error mid-run ends the run, it does not lose it
                ctx = {"sumo_time_s": math.nan, "sumo_x_m": math.nan, "sumo_y_m": math.nan,
                       "drift_m": math.nan, "v_cap_mps": math.inf, "gap_m": math.nan, "collisions": 0,
                       "fault": f"SUMO error: {_one_line(exc)}", "fatal": True}
            record_sumo(i, ctx)
            v_cap = ctx["v_cap_mps"]
            d = ctx["drift_m"]
            if d == d:
                max_drift = max(max_drift, d)
                if d > 0.01:
                    n_drift += 1
                    if n_drift == 1:
                        faults.append(f"SUMO pose drifted {d:.3g} m from the model's at t = {t:.2f} s")
            collisions += ctx["collisions"]
            if ctx["fault"]:
                # a lasting overlap reports a collision on every step: keep the first of each kind
                if ctx["fault"] not in seen_faults:
                    seen_faults.add(ctx["fault"])
                    faults.append(f"{ctx['fault']} at t = {t:.2f} s")
                if ctx.get("fatal") or sc.on_sumo_fault == "stop":
                    failure_time = t
                    reason = ctx["fault"]
                    break
            if progress is not None and i % 100 == 0:
                progress(i, n_steps)
    finally:
        backend.close()
    rows = rows[: i_last + 1]
    n = max(stats[St.N], 1.0)
    t_end = float(rows[-1, COL["t_s"]])
    completed = (not reason) and status == Status.OK
    summary = {
        "completed": bool(completed),
        "failure_reason": reason,
        "failure_time_s": failure_time,
        "t_end_s": t_end,
        "rms_e_y_m": math.sqrt(stats[St.SUM_EY2] / n),
        "max_abs_e_y_m": stats[St.MAX_EY],
        "rms_y_l_m": math.sqrt(stats[St.SUM_YL2] / n),
        "max_abs_y_l_m": stats[St.MAX_YL],
        "rms_e_psi_rad": math.sqrt(stats[St.SUM_EPSI2] / n),
        "rms_delta_rad": math.sqrt(stats[St.SUM_D2] / n),
        "max_abs_delta_rad": stats[St.MAX_D],
        "rms_delta_rate_radps": math.sqrt(stats[St.SUM_DR2] / max(n - 1, 1.0)),
        "tv_delta_radps": stats[St.TV_D] / max(t_end, 1e-9),
        "saturated_fraction": stats[St.N_SAT] / n,
        "max_abs_ay_mps2": stats[St.MAX_AY],
        "max_abs_beta_rad": math.atan(stats[St.MAX_BETA]),
        "max_lateral_demand_mps2": setup.max_lateral_demand_mps2,
        "feasible": setup.feasible,
        "max_sumo_drift_m": max_drift if backend.name != "null" else math.nan,
        "n_drift_over_1cm": n_drift,
        "collisions": collisions,
        "sumo_faults": "; ".join(faults),
        "n_control_steps": int(stats[St.N]),
        "warnings": "; ".join(setup.info.get("warnings", [])),
        "wall_s": time.perf_counter() - wall0,
        "wall_loop_s": time.perf_counter() - loop0,
    }
    return rows, summary


__all__ = ["RunSetup", "prepare", "run_episode", "NullBackend", "max_lateral_demand"]
