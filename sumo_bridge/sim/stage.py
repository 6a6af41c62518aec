"""Python between kernel calls: the loop's stage points, where code outside the compiled kernel steers.

A law that cannot run inside numba (a controller written in Python through the step API, an optimiser)
runs as a *stage*: every ``period`` control periods the loop stops the kernel, hands the stage a
:class:`StagePoint` (the time, the observation the law is about to see, the law's memory) and goes on once
the stage has written into the memory what the compiled part of the law reads (the step API's law,
``controllers.external``, returns ``mem[CMD]``). Everything else is the one loop's: the plant, the
actuator, the statistics at the control rate, SUMO every SUMO step.

:func:`seen_obs` builds the observation exactly as the kernel builds it for the law at the start of a
control period (the measurement, the sensor noise of that period, the preview, the measurement delay), so a
stage sees what a compiled law would see, to the bit (``tests/sim/test_step_api.py`` checks that a Python
re-implementation of a compiled law gives its time series).

Pure numerics: no SUMO.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.base import N_OBS, Nom, Obs

from .kernel import St, fill_obs, fill_preview


NOISE_CHANNELS = (Obs.E_Y_M, Obs.E_PSI_RAD, Obs.R_RADPS, Obs.VY_MPS, Obs.VX_MPS)
"""The measured channels that carry sensor noise, in the order of the kernel's noise rows (N_NOISE)."""


@dataclass
class StagePoint:
    """Where the loop hands over to a stage: ``k`` the control period (from 0), ``t_s`` its start time
    [s], ``obs`` the observation (layout ``controllers.base.Obs``) the law sees in it, ``mem`` the law's
    memory (write what the compiled part reads), ``v_cap_mps`` SUMO's speed cap behind the leader (inf:
    none) and ``traffic`` the last SUMO step's context (``TrafficContext``)."""

    k: int
    t_s: float
    obs: np.ndarray
    mem: np.ndarray
    v_cap_mps: float
    traffic: object = None


def seen_obs(out: np.ndarray, x, t: float, dt: float, plant, grid, ds, closed, v_cap: float, nom,
             noise_row, hist, stats) -> np.ndarray:
    """The observation a law sees at the start of the control period at ``t`` (the kernel's steps before
    its law call, without changing any state): ``fill_obs``, the period's sensor noise (``noise_row``,
    None: none), the path preview if the law asks for one, and with a measurement delay the oldest entry
    of the ring buffer ``hist`` (the one the kernel hands the law after storing this period's)."""
    fill_obs(out, x, t, dt, plant, grid, ds, closed, v_cap)
    if noise_row is not None:
        for q, col in enumerate(NOISE_CHANNELS):  # kernel._measure, in its order
            out[col] += noise_row[q]
    if nom[Nom.PREVIEW_BASE_M] > 0.0 or nom[Nom.PREVIEW_TIME_S] > 0.0:
        fill_preview(out, grid, ds, closed, nom[Nom.PREVIEW_BASE_M], nom[Nom.PREVIEW_TIME_S])
    n_hist = hist.shape[0]
    if n_hist > 1:
        w = int(stats[St.HIST_POS])
        out[:N_OBS] = hist[(w + 1) % n_hist]
    return out


__all__ = ["StagePoint", "seen_obs"]
