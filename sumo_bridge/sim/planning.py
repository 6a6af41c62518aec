"""The loop's side of a law that plans in Python between kernel calls (``ControllerSpec.planner``: the MPC,
whose solver OSQP cannot run inside the compiled kernel; docs/model.md 3.8).

:class:`RunPlanner` holds the law's planner for one run. The loop (``sumo_bridge.sim.loop``, its
episode's ``segment``) asks it before each kernel call how many control periods may run before the next plan
(:meth:`RunPlanner.periods_until_plan`), splits the SUMO step's kernel call there, and lets it plan at the
period it is due (:meth:`RunPlanner.plan_if_due`): every ``period_s`` rounded to whole control periods,
from the first period on. The planner sees what the compiled law would see at that period:
:func:`observation_seen` computes it as the kernel does (the same observation function, the period's
sensor-noise draw, the measurement delay's ring buffer). A failed plan is counted by the planner and the
run goes on. A law without a planner never comes here: its SUMO step stays one kernel call.
"""

from __future__ import annotations

import math

import numpy as np

from controllers.base import N_OBS, Nom, Obs, PlannerActuator
from controllers.mpc_qp import RoadTable
from vehiclemodel.path import PathCol

from .kernel import St, fill_obs, fill_preview


def road_preview(path) -> RoadTable:
    """``road(s) -> (kappa, v_ref)``: the path's curvature [1/m] and speed profile [m/s] at the arc lengths
    ``s`` [m] (linear between grid points; a closed circuit wraps, an open path holds its ends), as the
    table the MPC samples in compiled code."""
    g = path.grid
    return RoadTable.of(path.s_m, g[PathCol.KAPPA_1PM], g[PathCol.VREF_MPS], path.closed, path.length_m)


def actuator_of(scenario) -> PlannerActuator:
    """The steering actuator as a planner knows it: the configuration's limits (no rate limit in ``direct``
    mode, which has none) and the lag of the ``rate`` mode."""
    act = scenario.actuator
    rate = act.mode == "rate"
    return PlannerActuator(act.delta_max_rad, act.rate_max_radps if rate else math.inf,
                           act.tau_s if rate else 0.0)


def observation_seen(ep, t: float, v_cap: float, noise: np.ndarray, k: int) -> np.ndarray:
    """What the law sees at the control period starting at ``t``, the k-th of its kernel call: the kernel's
    observation of the state (``fill_obs``), plus row k of the step's sensor noise, with the preview if the
    law has one; with a measurement delay, the ring buffer's oldest entry instead (the one the kernel
    hands the law at that period)."""
    su = ep.setup
    n_hist = ep.hist.shape[0]
    if n_hist > 1:
        return ep.hist[(int(ep.stats[St.HIST_POS]) + 1) % n_hist].copy()
    obs = np.zeros(N_OBS)
    fill_obs(obs, ep.x, t, ep.dt, su.plant, ep.grid, ep.ds, ep.closed, v_cap)
    if noise.shape[0]:  # the kernel's _measure
        obs[Obs.E_Y_M] += noise[k, 0]
        obs[Obs.E_PSI_RAD] += noise[k, 1]
        obs[Obs.R_RADPS] += noise[k, 2]
        obs[Obs.VY_MPS] += noise[k, 3]
        obs[Obs.VX_MPS] += noise[k, 4]
    nom = su.nom
    if nom[Nom.PREVIEW_BASE_M] > 0.0 or nom[Nom.PREVIEW_TIME_S] > 0.0:
        fill_preview(obs, ep.grid, ep.ds, ep.closed, nom[Nom.PREVIEW_BASE_M], nom[Nom.PREVIEW_TIME_S])
    return obs


class RunPlanner:
    """A planning law's planner over one run: when it plans, and its counts for the summary."""

    def __init__(self, setup, dt_s: float):
        spec = setup.spec
        self.planner = spec.planner(setup.gains_arr, setup.nom, actuator_of(setup.scenario),
                                    road_preview(setup.path))
        self.every = max(1, int(round(self.planner.period_s / dt_s)))  # control periods between plans
        # plans fall on SUMO steps' first periods: offline, the loop may run the steps between in one
        # compiled stretch (sim/loop.compiled_path)
        self.on_step_boundaries = self.every % int(round(setup.scenario.sumo_step_s / dt_s)) == 0
        self.done = 0  # control periods run so far

    def periods_until_plan(self) -> int:
        """Control periods from now to the next plan (a whole interval when one is due now)."""
        return self.every - self.done % self.every

    def plan_if_due(self, ep, t: float, v_cap: float, noise: np.ndarray, k: int) -> None:
        """Plan now if a plan is due at this period (the k-th of the SUMO step, starting at ``t``)."""
        if self.done % self.every == 0:
            self.planner.plan(observation_seen(ep, t, v_cap, noise, k), ep.mem)

    def advanced(self, periods: int) -> None:
        self.done += periods

    def summary(self) -> dict:
        """``mpc_solves``, ``mpc_failures``, ``mpc_solve_median_s``, ``mpc_solve_p99_s`` of the run."""
        return self.planner.stats.summary()


__all__ = ["RunPlanner", "road_preview", "actuator_of", "observation_seen"]
