"""Lower bounds of a run's summary metrics while it runs, and the cost bound a caller can stop it with.

The kernel keeps running statistics (:class:`~sumo_bridge.sim.kernel.St`) of which the summary's metrics
are functions: sums of squares (rms), running maxima (max), counts (fractions, rates). Each sum, maximum
and count only grows as the run goes on, and the run has at most ``N = n_steps x n_ctrl`` control periods
and lasts at most its duration T, so at any moment

    rms_final  = sqrt(SUM / n_final)           >= sqrt(SUM_now / N)         (n_final <= N)
    rate rms   = sqrt(SUM / max(n_final-1, 1)) >= sqrt(SUM_now / max(N-1, 1))
    max_final  >= max_now
    fraction   = COUNT / n_final               >= COUNT_now / N
    per second = COUNT / t_end                 >= COUNT_now / T              (t_end <= T)

whatever the run does later, if it completes, fails or reaches the end of an open route: these are the
values :func:`running_lower_bounds` returns (:data:`BOUNDED_METRICS`). (A run whose state turns
non-finite stops in the same control period, before its statistics take that state in, so they stay
finite.) A mean such as ``mean_cmd_p2p_rad`` has no such bound and is not listed.

A **cost bound** (:class:`CostBound`) is what a caller (the tuner) gives a run that only matters if its
cost can beat a known value: the loop hands it these lower bounds every :data:`CHECK_EVERY_STEPS` SUMO
steps, and when ``bound.hopeless(lower)`` says the run can no longer matter it ends with ``end_reason =
"stopped"``; the stopped run's summary holds the lower bounds at that moment in place of the metrics
they bound (docs/studies.md, early stopping).
"""

from __future__ import annotations

import math
from typing import Mapping, Protocol

import numpy as np

from .kernel import St

CHECK_EVERY_STEPS = 100
"""SUMO steps between two checks of a run's cost bound (1 s simulated at the default 0.01 s step)."""

BOUNDED_METRICS: tuple[str, ...] = (
    "rms_e_y_m", "max_abs_e_y_m", "rms_y_l_m", "max_abs_y_l_m", "rms_e_psi_rad", "rms_delta_rad",
    "max_abs_delta_rad", "rms_delta_rate_radps", "tv_delta_radps", "saturated_fraction", "rms_delta_fb_rad",
    "rms_delta_fb_rate_radps", "cmd_reversals_per_s", "max_abs_ay_mps2", "max_abs_beta_rad",
)
"""The summary metrics with a running lower bound (every other metric of a stopped run is NaN)."""


class CostBound(Protocol):
    """What a run may be stopped by: ``hopeless(lower)`` is True once no continuation of the run can give
    a result its caller would use, given ``lower`` (a lower bound of each of :data:`BOUNDED_METRICS`)."""

    def hopeless(self, lower: Mapping[str, float]) -> bool:
        ...


def running_lower_bounds(stats: np.ndarray, n_periods_max: int, duration_s: float) -> dict[str, float]:
    """A lower bound of each of :data:`BOUNDED_METRICS` from the kernel's running statistics ``stats`` (layout
    St), for a run of at most ``n_periods_max`` control periods and ``duration_s`` seconds."""
    n = max(float(n_periods_max), 1.0)
    n1 = max(n - 1.0, 1.0)
    t = max(duration_s * (1.0 + 1e-9), 1e-9)  # t_end can exceed the duration by rounding
    return {
        "rms_e_y_m": math.sqrt(stats[St.SUM_EY2] / n),
        "max_abs_e_y_m": float(stats[St.MAX_EY]),
        "rms_y_l_m": math.sqrt(stats[St.SUM_YL2] / n),
        "max_abs_y_l_m": float(stats[St.MAX_YL]),
        "rms_e_psi_rad": math.sqrt(stats[St.SUM_EPSI2] / n),
        "rms_delta_rad": math.sqrt(stats[St.SUM_D2] / n),
        "max_abs_delta_rad": float(stats[St.MAX_D]),
        "rms_delta_rate_radps": math.sqrt(stats[St.SUM_DR2] / n1),
        "tv_delta_radps": float(stats[St.TV_D]) / t,
        "saturated_fraction": float(stats[St.N_SAT]) / n,
        "rms_delta_fb_rad": math.sqrt(stats[St.SUM_FB2] / n),
        "rms_delta_fb_rate_radps": math.sqrt(stats[St.SUM_FBR2] / n1),
        "cmd_reversals_per_s": float(stats[St.N_REV]) / t,
        "max_abs_ay_mps2": float(stats[St.MAX_AY]),
        "max_abs_beta_rad": math.atan(stats[St.MAX_BETA]),
    }


__all__ = ["CostBound", "BOUNDED_METRICS", "CHECK_EVERY_STEPS", "running_lower_bounds"]
