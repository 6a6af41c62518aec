"""Nonlinear single-track plant in path (Frenet) coordinates, docs/model.md section 1.2.

State ``x`` (layout :class:`X`): s, e_y, e_psi, v_y, r, v_x, delta.

    alpha_f = delta - atan2(v_y + l_f r, v_x),   alpha_r = -atan2(v_y - l_r r, v_x)
    v_y_dot = (F_yf cos(delta) + F_yr) / m - v_x r                                    (P1)
    r_dot   = (l_f F_yf cos(delta) - l_r F_yr) / I_z                                  (P2)
    s_dot   = (v_x cos(e_psi) - v_y sin(e_psi)) / (1 - rho(s) e_y)                    (P3)
    e_y_dot = v_x sin(e_psi) + v_y cos(e_psi) + d(t)                                   (P4)
    e_psi_dot = r - rho(s) s_dot                                                       (P5)

Speed is prescribed (the paper takes it from CarSim): v_x tracks v_target = min(v_ref(s), v_cap), where
v_ref is the path's speed profile and v_cap a cap set from outside (SUMO's car-following speed behind a
leader). On the profile: the feed-forward d v_ref/ds s_dot and a proportional term, clipped to the
profile's accel/decel limits; below the cap: gain 1/(SUMO step), braking up to the emergency limit.

Low speed (stops and starts at signals and junctions): below 3 m/s (P1)-(P2) blend smoothly into the
kinematic single-track model, r = v_x tan(delta) / L and v_y = l_r r, which holds alone below 1 m/s
(:data:`V_KIN_LO_MPS`, :func:`low_speed_weight`), so a standing car does not move whatever its steering; a
cap of 0 brings v_x to rest in finite time and holds it there (:func:`speed_rate`); v_x never goes negative.

Steering: in ``direct`` actuator mode delta is a held state set by the loop each control period; in
``rate`` mode delta_dot = clip((delta_cmd - delta)/tau, +-rate_max) (docs/model.md 4.1, errata E6).

The global pose is not integrated: it follows from the path, X = x_p(s) - e_y sin psi_p(s), ...
(:func:`vehiclemodel.path.path_pose`), so the pose written to SUMO and the errors can never disagree.
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np
from numba import njit

from .params import G_MPS2, TYRE_MODELS, ActuatorParams, VehicleParams, put_single_track, single_track_layout
from .path import PathCol, interp_index
from .tires import tyre_force_n


class X(IntEnum):
    """Plant state layout, shared by the RHS, the kernel, the tests and the CSV writer."""

    S_M = 0
    E_Y_M = 1
    E_PSI_RAD = 2
    VY_MPS = 3
    R_RADPS = 4
    VX_MPS = 5
    DELTA_RAD = 6


N_X = len(X)


P = single_track_layout("P", (
    "FZF_N", "FZR_N",  # static axle loads [N]
    "TYRE",  # tires.LINEAR / LINEAR_MU / DUGOFF
    "ACT_RATE",  # 0: direct (held) steering, 1: rate-limited lag
    "DELTA_MAX_RAD", "RATE_MAX_RADPS", "TAU_S",
    "MU_OVERRIDE",  # > 0: use this friction instead of the path's
    "KV_1PS",  # speed-tracking gain
    "A_ACC_MPS2", "A_DEC_MPS2",
    "D_KIND",  # disturbance: 0 none, 1 sine, 2 smoothed steps
    "D_AMP_MPS", "D_T0_S", "D_PERIOD_S",
    "V_FLOOR_MPS",
    "KV_CAP_1PS",  # gain towards a car-following cap (1 / SUMO step: reach SUMO's next-step speed)
    "A_EMERG_MPS2",  # braking limit while following (SUMO's emergency deceleration of a car)
    "ACT_EXACT",  # 1: the rate-limited lag integrated exactly over each RK4 step (vehiclemodel.stepping)
))
"""Plant parameter-array layout (float64), built by :func:`plant_array`: the vehicle's
:data:`~vehiclemodel.params.SINGLE_TRACK_LAYOUT` first (``P.MASS_KG`` ... ``P.CR_N_PER_RAD``), then the rest."""

N_P = len(P)

DIST_KINDS = ("none", "sine", "steps")

V_KIN_LO_MPS = 1.0
V_KIN_HI_MPS = 3.0
"""Low speed: below V_KIN_HI_MPS the lateral dynamics (P1)-(P2) blend into the kinematic single-track model
(no tyre slip: r = v_x tan(delta) / L, v_y = l_r r) with the weight :func:`low_speed_weight`, fully kinematic
below V_KIN_LO_MPS [m/s]. The slip angles of (P1)-(P2) are 0/0 at standstill (they divide by v_x; the
``V_FLOOR_MPS`` floor makes a standing car with the wheels turned slide and yaw as if it rolled at 1 m/s,
measured with pure pursuit: 0.12 m and 0.06 rad during a 24 s stop in a 40 m curve), while a rolling car's
tyres do not slip
at walking pace. Above V_KIN_HI_MPS nothing changes (the weight is exactly 1)."""
TAU_KIN_S = 0.02
"""Time constant with which v_y and r relax to their kinematic values inside the blend band [s]."""

V_HOLD_MPS = 0.01
"""Below this speed a stop (cap 0) brakes at the constant KV_CAP_1PS V_HOLD_MPS (1 m/s^2 at a 0.01 s SUMO
step) and so reaches standstill within a step, where the brake holds the car (:func:`speed_rate`) [m/s]."""


def plant_array(
    vehicle: VehicleParams,
    actuator: ActuatorParams,
    tyre: str = "dugoff",
    mu_override: float = 0.0,
    kv_1ps: float = 2.0,
    a_acc_mps2: float = 3.0,
    a_dec_mps2: float = 6.0,
    disturbance: str = "none",
    d_amp_mps: float = 1.0,
    d_t0_s: float = 10.0,
    d_period_s: float = 20.0,
    kv_cap_1ps: float = 100.0,
    a_emerg_mps2: float = 9.0,
    actuator_exact: bool = False,
) -> np.ndarray:
    """Pack the plant's parameters into the float64 array the compiled RHS reads (layout :class:`P`).

    ``actuator_exact``: the kernel integrates the rate-limited steering lag exactly over each plant step
    (:func:`vehiclemodel.stepping.rk4_step_exact_actuator`) instead of by RK4 (``rate`` actuator only)."""
    if tyre not in TYRE_MODELS:
        raise ValueError(f"tyre must be one of {TYRE_MODELS}, got {tyre!r}")
    if disturbance not in DIST_KINDS:
        raise ValueError(f"disturbance must be one of {DIST_KINDS}, got {disturbance!r}")
    p = np.zeros(N_P)
    fzf, fzr = vehicle.axle_loads_n()
    put_single_track(p, vehicle)
    p[P.FZF_N] = fzf
    p[P.FZR_N] = fzr
    p[P.TYRE] = TYRE_MODELS.index(tyre)
    p[P.ACT_RATE] = 1.0 if actuator.mode == "rate" else 0.0
    p[P.DELTA_MAX_RAD] = actuator.delta_max_rad
    p[P.RATE_MAX_RADPS] = actuator.rate_max_radps
    p[P.TAU_S] = actuator.tau_s
    p[P.MU_OVERRIDE] = mu_override
    p[P.KV_1PS] = kv_1ps
    p[P.A_ACC_MPS2] = a_acc_mps2
    p[P.A_DEC_MPS2] = a_dec_mps2
    p[P.D_KIND] = DIST_KINDS.index(disturbance)
    p[P.D_AMP_MPS] = d_amp_mps
    p[P.D_T0_S] = d_t0_s
    p[P.D_PERIOD_S] = d_period_s
    p[P.V_FLOOR_MPS] = 1.0
    p[P.KV_CAP_1PS] = kv_cap_1ps
    p[P.A_EMERG_MPS2] = a_emerg_mps2
    p[P.ACT_EXACT] = 1.0 if (actuator_exact and actuator.mode == "rate") else 0.0
    return p


@njit(cache=True, inline="always", error_model="numpy")
def disturbance_mps(t, p):
    """Mismatched disturbance d(t) entering e_y_dot (docs/model.md 4.2) [m/s].

    sine: d = A sin(2 pi (t - t0)/T) for t >= t0; steps: +-A switching every T/2 after t0 with 1 s
    raised-cosine ramps.
    """
    kind = p[P.D_KIND]
    if kind == 0.0:
        return 0.0
    t0 = p[P.D_T0_S]
    if t < t0:
        return 0.0
    a = p[P.D_AMP_MPS]
    per = p[P.D_PERIOD_S]
    if kind == 1.0:
        return a * math.sin(2.0 * math.pi * (t - t0) / per)
    half = 0.5 * per
    k = math.floor((t - t0) / half)
    tau = (t - t0) - k * half
    level = 1.0 if (k % 2) == 0 else -1.0
    if k == 0:
        prev = 0.0
    else:
        prev = -level
    if tau < 1.0:
        w = 0.5 - 0.5 * math.cos(math.pi * tau)
        return a * (prev + (level - prev) * w)
    return a * level


@njit(cache=True, inline="always", error_model="numpy")
def low_speed_weight(vx):
    """w(v_x) in [0, 1]: 0 below V_KIN_LO_MPS (kinematic), 1 from V_KIN_HI_MPS on (dynamic), a smoothstep
    3u^2 - 2u^3, u = (v_x - V_KIN_LO_MPS) / (V_KIN_HI_MPS - V_KIN_LO_MPS), in between (C1: no jump in the
    derivatives it weighs)."""
    if vx >= V_KIN_HI_MPS:
        return 1.0
    if vx <= V_KIN_LO_MPS:
        return 0.0
    u = (vx - V_KIN_LO_MPS) / (V_KIN_HI_MPS - V_KIN_LO_MPS)
    return u * u * (3.0 - 2.0 * u)


@njit(cache=True, inline="always", error_model="numpy")
def lateral_forces(x, p, mu):
    """Axle lateral forces (F_yf, F_yr) [N] of the plant at state x."""
    vx = max(x[X.VX_MPS], p[P.V_FLOOR_MPS])
    vy = x[X.VY_MPS]
    r = x[X.R_RADPS]
    delta = x[X.DELTA_RAD]
    alpha_f = delta - math.atan2(vy + p[P.LF_M] * r, vx)
    alpha_r = -math.atan2(vy - p[P.LR_M] * r, vx)
    model = int(p[P.TYRE])
    fyf = tyre_force_n(model, alpha_f, p[P.CF_N_PER_RAD], p[P.FZF_N], mu)
    fyr = tyre_force_n(model, alpha_r, p[P.CR_N_PER_RAD], p[P.FZR_N], mu)
    return fyf, fyr


@njit(cache=True, inline="always", error_model="numpy")
def actuator_rate(delta_cmd, delta, p):
    """d delta/dt: 0 in direct mode, else clip((delta_cmd - delta)/tau, +-rate_max) [rad/s]."""
    if p[P.ACT_RATE] > 0.5:
        rate = (delta_cmd - delta) / p[P.TAU_S]
        rmax = p[P.RATE_MAX_RADPS]
        return min(max(rate, -rmax), rmax)
    return 0.0


@njit(cache=True, inline="always", error_model="numpy")
def speed_rate(vx, s_dot, v_cap, p, grid, i, j, f):
    """d v_x/dt: track v_target = min(v_ref(s), v_cap).

    On the profile: its feed-forward d v_ref/ds s_dot plus a proportional term, clipped to the profile's
    accel/decel limits. Below a car-following cap: the cap is SUMO's speed for the end of the current
    SUMO step, so the gain is 1 / SUMO step and braking may reach the emergency limit (a gentle
    profile-rate approach ran into slower leaders). A cap of 0 (a stop: at a red light, behind a stopped
    leader) is reached in finite time, the deceleration at least KV_CAP_1PS V_HOLD_MPS below V_HOLD_MPS, and
    then held: v_x stays exactly 0 (the exponential approach would decay for ever, into subnormal numbers
    that made the kernel 40 % slower during a long stop, measured). (i, j, f) is the path interpolation at
    s."""
    vref = grid[PathCol.VREF_MPS, i] + f * (grid[PathCol.VREF_MPS, j] - grid[PathCol.VREF_MPS, i])
    if vref <= v_cap:
        dv_ds = grid[PathCol.DVREF_DS_1PS, i] + f * (grid[PathCol.DVREF_DS_1PS, j] - grid[PathCol.DVREF_DS_1PS, i])
        ax = dv_ds * s_dot + p[P.KV_1PS] * (vref - vx)
        return min(max(ax, -p[P.A_DEC_MPS2]), p[P.A_ACC_MPS2])
    if v_cap <= 0.0:  # a stop (SUMO's stop speed 0): the car comes to rest in finite time, then the brake holds it
        if vx <= 0.0:
            return 0.0
        return max(-p[P.KV_CAP_1PS] * max(vx, V_HOLD_MPS), -p[P.A_EMERG_MPS2])
    ax = p[P.KV_CAP_1PS] * (v_cap - vx)
    return min(max(ax, -p[P.A_EMERG_MPS2]), p[P.A_ACC_MPS2])


@njit(cache=True, inline="always", error_model="numpy")
def rhs_scalars(s, ey, epsi, vy, r, vx, delta, t, delta_cmd, v_cap, p, grid, ds, closed):
    """dx/dt of the plant as a 7-tuple of scalars (the state as scalars too): the form the hot loop
    uses, so LLVM keeps the RK4 stages in registers. Equations (P1)-(P5), see the module docstring."""
    i, j, f = interp_index(ds, grid.shape[1], closed, s)
    rho = grid[PathCol.KAPPA_1PM, i] + f * (grid[PathCol.KAPPA_1PM, j] - grid[PathCol.KAPPA_1PM, i])
    mu = p[P.MU_OVERRIDE] if p[P.MU_OVERRIDE] > 0.0 else (
        grid[PathCol.MU, i] + f * (grid[PathCol.MU, j] - grid[PathCol.MU, i]))
    # v >= v_floor > 0, so atan(y/v) equals atan2(y, v) and is cheaper on the hot path
    iv = 1.0 / max(vx, p[P.V_FLOOR_MPS])
    alpha_f = delta - math.atan((vy + p[P.LF_M] * r) * iv)
    alpha_r = -math.atan((vy - p[P.LR_M] * r) * iv)
    model = int(p[P.TYRE])
    fyf = tyre_force_n(model, alpha_f, p[P.CF_N_PER_RAD], p[P.FZF_N], mu)
    fyr = tyre_force_n(model, alpha_r, p[P.CR_N_PER_RAD], p[P.FZR_N], mu)
    cd = math.cos(delta)
    m = p[P.MASS_KG]
    dvy = (fyf * cd + fyr) / m - vx * r  # (P1)
    dr = (p[P.LF_M] * fyf * cd - p[P.LR_M] * fyr) / p[P.IZ_KGM2]  # (P2)
    if vx < V_KIN_HI_MPS:  # low speed: towards the kinematic single-track model (V_KIN_LO_MPS)
        w = low_speed_weight(vx)
        r_kin = vx * math.tan(delta) / (p[P.LF_M] + p[P.LR_M])
        dvy = w * dvy + (1.0 - w) * (p[P.LR_M] * r_kin - vy) / TAU_KIN_S
        dr = w * dr + (1.0 - w) * (r_kin - r) / TAU_KIN_S
    ce = math.cos(epsi)
    se = math.sin(epsi)
    s_dot = (vx * ce - vy * se) / (1.0 - rho * ey)  # (P3)
    dey = vx * se + vy * ce + disturbance_mps(t, p)  # (P4)
    depsi = r - rho * s_dot  # (P5)
    dvx = speed_rate(vx, s_dot, v_cap, p, grid, i, j, f)
    ddelta = actuator_rate(delta_cmd, delta, p)
    return s_dot, dey, depsi, dvy, dr, dvx, ddelta


@njit(cache=True, inline="always", error_model="numpy")
def plant_rhs(x, t, delta_cmd, v_cap, p, grid, ds, closed, dx):
    """dx/dt of the plant into ``dx`` (no allocation). ``delta_cmd`` is the clipped steering command."""
    d = rhs_scalars(x[X.S_M], x[X.E_Y_M], x[X.E_PSI_RAD], x[X.VY_MPS], x[X.R_RADPS], x[X.VX_MPS],
                    x[X.DELTA_RAD], t, delta_cmd, v_cap, p, grid, ds, closed)
    for k in range(N_X):
        dx[k] = d[k]


@njit(cache=True, error_model="numpy")
def rk4_step(x, t, h, delta_cmd, v_cap, p, grid, ds, closed, k1):
    """One classical RK4 step of the plant, in place on x, with the command held (zero-order hold).

    The stages are scalar tuples (registers, no memory traffic); ``k1`` (length N_X) receives f(x) at the
    start of the step (the kernel reads the lateral acceleration from it).
    """
    s, ey, ep, vy, r, vx, dl = (x[X.S_M], x[X.E_Y_M], x[X.E_PSI_RAD], x[X.VY_MPS], x[X.R_RADPS],
                                x[X.VX_MPS], x[X.DELTA_RAD])
    a = rhs_scalars(s, ey, ep, vy, r, vx, dl, t, delta_cmd, v_cap, p, grid, ds, closed)
    hh = 0.5 * h
    b = rhs_scalars(s + hh * a[0], ey + hh * a[1], ep + hh * a[2], vy + hh * a[3], r + hh * a[4],
                    vx + hh * a[5], dl + hh * a[6], t + hh, delta_cmd, v_cap, p, grid, ds, closed)
    c = rhs_scalars(s + hh * b[0], ey + hh * b[1], ep + hh * b[2], vy + hh * b[3], r + hh * b[4],
                    vx + hh * b[5], dl + hh * b[6], t + hh, delta_cmd, v_cap, p, grid, ds, closed)
    e = rhs_scalars(s + h * c[0], ey + h * c[1], ep + h * c[2], vy + h * c[3], r + h * c[4],
                    vx + h * c[5], dl + h * c[6], t + h, delta_cmd, v_cap, p, grid, ds, closed)
    w = h / 6.0
    for k in range(N_X):
        k1[k] = a[k]
    # the stage tuples are in X order (rhs_scalars returns d/dt of the X layout)
    x[X.S_M] = s + w * (a[0] + 2.0 * b[0] + 2.0 * c[0] + e[0])
    x[X.E_Y_M] = ey + w * (a[1] + 2.0 * b[1] + 2.0 * c[1] + e[1])
    x[X.E_PSI_RAD] = ep + w * (a[2] + 2.0 * b[2] + 2.0 * c[2] + e[2])
    x[X.VY_MPS] = vy + w * (a[3] + 2.0 * b[3] + 2.0 * c[3] + e[3])
    x[X.R_RADPS] = r + w * (a[4] + 2.0 * b[4] + 2.0 * c[4] + e[4])
    x[X.VX_MPS] = vx + w * (a[5] + 2.0 * b[5] + 2.0 * c[5] + e[5])
    x[X.DELTA_RAD] = dl + w * (a[6] + 2.0 * b[6] + 2.0 * c[6] + e[6])
    settle_low_speed(x, p)


@njit(cache=True, inline="always", error_model="numpy")
def settle_low_speed(x, p):
    """The end of every plant step (every integrator): the plant never reverses (v_x >= 0), and at or
    below V_KIN_LO_MPS v_y and r are the kinematic functions of v_x and delta (docs/model.md 1.2)."""
    if x[X.VX_MPS] < 0.0:
        x[X.VX_MPS] = 0.0
    if x[X.VX_MPS] <= V_KIN_LO_MPS:
        r_kin = x[X.VX_MPS] * math.tan(x[X.DELTA_RAD]) / (p[P.LF_M] + p[P.LR_M])
        x[X.R_RADPS] = r_kin
        x[X.VY_MPS] = p[P.LR_M] * r_kin


def rhs_vector(x: np.ndarray, t: float, delta_cmd: float, v_cap: float, p: np.ndarray, path) -> np.ndarray:
    """Allocating convenience wrapper of :func:`plant_rhs` (tests, solve_ivp oracle)."""
    dx = np.zeros(N_X)
    plant_rhs(np.asarray(x, float), t, delta_cmd, v_cap, p, path.grid, path.ds_m, path.closed, dx)
    return dx


__all__ = ["X", "P", "N_X", "N_P", "plant_array", "plant_rhs", "rk4_step", "rhs_vector", "G_MPS2",
           "low_speed_weight", "settle_low_speed", "V_KIN_LO_MPS", "V_KIN_HI_MPS"]
