"""A thin adapter that drives CommonRoad's single-track models (``commonroad-vehicle-models``, the
``vehiclemodels`` package: ST with its linear tyre, STD with Pacejka tyres and wheel dynamics) and this
project's plant (:func:`vehiclemodel.dynamics.rhs_vector`, the compiled right-hand side the kernel
integrates) with the same road-wheel angle delta(t), on a straight road at constant speed.

Mapped parameters: CommonRoad's vehicle 2 (a BMW 320i) with the Table-1 mass, yaw inertia and axle
distances (docs/model.md 1.1), no centre-of-gravity height in ST (it only enters with a longitudinal
acceleration, which is zero here) and its tyre's cornering stiffness per load -p_Ky1 on both axles (ST
uses one value for both, so our plant gets C_f = K F_zf, C_r = K F_zr). delta is prescribed in both models
(CommonRoad's steering-rate input and its constraints are bypassed by setting the steering state before
each evaluation), and both are integrated with one fixed-step RK4 (the step at most 1 ms, a steering
step on a grid point), so the difference is the models' alone.

Compared quantity: the yaw rate r [rad/s] (CommonRoad's state 6; ours ``X.R_RADPS``); its velocity state
is the speed at the centre of gravity, ours the longitudinal speed v_x (both constant: no longitudinal
input).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from vehiclemodel.dynamics import N_X, X, plant_array, rhs_vector
from vehiclemodel.params import ActuatorParams, VehicleParams
from vehiclemodel.path import PathCol, straight_path

G = 9.81  # CommonRoad's gravity (and ours: vehiclemodel.params.G_MPS2)


def commonroad_params(k_per_fz: float | None = None, mu: float | None = None, h_s_m: float = 0.0):
    """CommonRoad's vehicle 2 with the Table-1 mass, yaw inertia and axle distances.

    ``k_per_fz``: -p_Ky1, the tyre's cornering stiffness per load [1/rad] (default: the package's
    21.92); ``mu``: p_Dy1 (ST's friction; default the package's 1.0489); ``h_s_m``: the sprung mass's
    centre-of-gravity height (0: no load transfer; STD's own value is 0.614 m)."""
    from vehiclemodels.parameters_vehicle2 import parameters_vehicle2

    p = parameters_vehicle2()
    v = VehicleParams()
    p.m = v.mass_kg
    p.I_z = v.yaw_inertia_kgm2
    p.a = v.lf_m
    p.b = v.lr_m
    p.h_s = h_s_m
    if k_per_fz is not None:
        p.tire.p_ky1 = -k_per_fz
    if mu is not None:
        p.tire.p_dy1 = mu
    p.steering.min, p.steering.max = -1.5, 1.5
    p.steering.v_min, p.steering.v_max = -100.0, 100.0
    p.longitudinal.v_max = 100.0
    return p


def our_vehicle(k_per_fz: float) -> VehicleParams:
    """Table 1 with both axles at cornering stiffness ``k_per_fz`` x static axle load (ST's mapping)."""
    v = VehicleParams()
    fzf, fzr = v.axle_loads_n()
    return VehicleParams(cf_n_per_rad=k_per_fz * fzf, cr_n_per_rad=k_per_fz * fzr)


@dataclass(frozen=True)
class Manoeuvre:
    """A road-wheel angle delta(t) [rad] at constant speed ``v_mps`` over ``t_end_s``; ``t_step_s`` is a
    discontinuity of delta (a step), or None."""

    name: str
    v_mps: float
    delta: Callable[[float], float]
    t_end_s: float
    t_step_s: float | None = None


def sine(v_mps: float, amp_rad: float, freq_hz: float = 0.5, t_end_s: float = 4.0) -> Manoeuvre:
    return Manoeuvre(f"sine {amp_rad:.4g} rad {freq_hz:g} Hz at {v_mps:g} m/s", v_mps,
                     lambda t: amp_rad * math.sin(2.0 * math.pi * freq_hz * t), t_end_s)


def step(v_mps: float, amp_rad: float, t0_s: float = 0.2, t_end_s: float = 3.0) -> Manoeuvre:
    return Manoeuvre(f"step {amp_rad:.4g} rad at {v_mps:g} m/s", v_mps,
                     lambda t: amp_rad if t >= t0_s else 0.0, t_end_s, t0_s)


def steady_delta_rad(v: VehicleParams, v_mps: float, ay_mps2: float) -> float:
    """The road-wheel angle whose linear steady state is the lateral acceleration ``ay_mps2`` at
    ``v_mps``: a_y / v^2 (L + K_v v^2), K_v the understeer gradient with axle stiffnesses."""
    wb = v.lf_m + v.lr_m
    kv = v.lr_m * v.mass_kg / (v.cf_n_per_rad * wb) - v.lf_m * v.mass_kg / (v.cr_n_per_rad * wb)
    return ay_mps2 / v_mps**2 * (wb + kv * v_mps**2)


def _rk4(f, x0: np.ndarray, man: Manoeuvre, h: float) -> tuple[np.ndarray, np.ndarray]:
    n = int(round(man.t_end_s / h))
    xs = np.zeros((n + 1, len(x0)))
    xs[0] = x0
    x = np.array(x0, float)
    for k in range(n):
        t = k * h
        if man.t_step_s is None:
            d0, dh, d1 = man.delta(t), man.delta(t + 0.5 * h), man.delta(t + h)
        else:  # piecewise constant, the step on a grid point: one value over the whole RK4 step
            d0 = dh = d1 = man.delta(t + 0.5 * h)
        a = f(x, d0)
        b = f(x + 0.5 * h * a, dh)
        c = f(x + 0.5 * h * b, dh)
        e = f(x + h * c, d1)
        x = x + h / 6.0 * (a + 2 * b + 2 * c + e)
        xs[k + 1] = x
    return np.arange(n + 1) * h, xs


def run_commonroad(model: str, man: Manoeuvre, p, h: float = 1e-3,
                   hold_speed: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(t, yaw rate) of CommonRoad's ``st`` or ``std`` model under the manoeuvre. ``hold_speed``: the
    speed state is held (its derivative set to 0), as our plant prescribes its speed; without it STD
    slows down in a turn (the front tyre's force has a component against the motion)."""
    from vehiclemodels.init_std import init_std
    from vehiclemodels.vehicle_dynamics_st import vehicle_dynamics_st
    from vehiclemodels.vehicle_dynamics_std import vehicle_dynamics_std

    dyn = {"st": vehicle_dynamics_st, "std": vehicle_dynamics_std}[model]

    def f(x, delta):
        y = list(x)
        y[2] = delta
        d = np.array(dyn(y, [0.0, 0.0], p), float)
        d[2] = 0.0  # delta is prescribed, not integrated
        if hold_speed:
            d[3] = 0.0
        return d

    x0 = [0.0, 0.0, 0.0, man.v_mps, 0.0, 0.0, 0.0]
    if model == "std":
        x0 = init_std(x0, p)
    t, xs = _rk4(f, np.array(x0, float), man, h)
    return t, xs[:, 5]


def run_ours(tyre: str, man: Manoeuvre, vehicle: VehicleParams, mu: float = 1.0,
             h: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """(t, yaw rate) of this project's plant (the kernel's right-hand side) under the manoeuvre, on a
    straight road at ``mu`` with the speed held at ``man.v_mps``."""
    path = straight_path(man.v_mps * man.t_end_s + 200.0, ds_m=0.5)
    path = path.with_column(PathCol.VREF_MPS, man.v_mps).with_column(PathCol.MU, mu)
    p = plant_array(vehicle, ActuatorParams(mode="direct"), tyre=tyre)

    def f(x, delta):
        y = np.array(x)
        y[X.DELTA_RAD] = delta
        return rhs_vector(y, 0.0, delta, math.inf, p, path)

    x0 = np.zeros(N_X)
    x0[X.S_M] = 10.0
    x0[X.VX_MPS] = man.v_mps
    t, xs = _rk4(f, x0, man, h)
    return t, xs[:, X.R_RADPS]


def peak_lateral_acc_mps2(man: Manoeuvre, r: np.ndarray) -> float:
    """max |v r|: the steady-state part of the lateral acceleration at the yaw-rate peak [m/s^2]."""
    return float(man.v_mps * np.abs(r).max())


def relative_difference(ours: np.ndarray, theirs: np.ndarray) -> float:
    """max |r_ours - r_theirs| / max |r_theirs|: the difference as a fraction of the peak yaw rate."""
    return float(np.abs(ours - theirs).max() / np.abs(theirs).max())


def comparison_table(h: float = 2e-3) -> str:
    """The table of docs/model.md 1.5: per manoeuvre, the peak yaw-rate difference between our plant and
    CommonRoad's models as a fraction of CommonRoad's peak yaw rate
    (``python tests/commonroad_adapter.py``)."""
    from vehiclemodel.pacejka import PACEJKA_KY_PER_FZ, PACEJKA_MU_REF

    k = PACEJKA_KY_PER_FZ
    veh = our_vehicle(k)
    st1, st5, std = commonroad_params(k, 1.0), commonroad_params(0.5 * k, 0.5), commonroad_params()
    lines = ["| manoeuvre | peak a_y [m/s^2] | peak r [rad/s] | linear / ST | linear-mu / ST, mu 0.5 | "
             "pacejka / STD | pacejka / STD, speed held | dugoff / STD |",
             "|---|---|---|---|---|---|---|---|"]
    for v in (15.0, 30.0):
        for ay in (1.0, 4.0, 8.0):
            for man in (sine(v, steady_delta_rad(veh, v, ay)), step(v, steady_delta_rad(veh, v, ay))):
                _t, r_st1 = run_commonroad("st", man, st1, h)
                _t, r_st5 = run_commonroad("st", man, st5, h)
                _t, r_std = run_commonroad("std", man, std, h)
                _t, r_stdh = run_commonroad("std", man, std, h, hold_speed=True)
                lin = relative_difference(run_ours("linear", man, veh, h=h)[1], r_st1)
                lmu = relative_difference(run_ours("linear-mu", man, veh, mu=0.5, h=h)[1], r_st5)
                ours_p = run_ours("pacejka", man, veh, mu=PACEJKA_MU_REF, h=h)[1]
                pac, pach = relative_difference(ours_p, r_std), relative_difference(ours_p, r_stdh)
                dug = relative_difference(run_ours("dugoff", man, veh, mu=PACEJKA_MU_REF, h=h)[1], r_std)
                peak = peak_lateral_acc_mps2(man, r_std)
                lines.append(f"| {man.name} | {peak:.2f} | {np.abs(r_std).max():.4f} | "
                             f"{lin:.2g} | {lmu:.2g} | {pac:.2g} | {pach:.2g} | {dug:.2g} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(comparison_table())
