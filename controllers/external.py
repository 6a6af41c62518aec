"""A law whose command comes from outside the kernel: a controller written in Python.

The step API (``sumo_bridge.env.Env``) computes the road-wheel angle command in Python between kernel calls
and writes it into this law's memory, ``mem[CMD]``; inside the kernel the law returns it, so the command
goes through exactly what a compiled law's does (the steering limit, the actuator, the statistics at the
control rate). It holds the command until the next is written (a zero-order hold at the rate the Python side
runs at). Not a selectable law of the registry: it has no gains and nothing to run on its own.

Diagnostics: the Python side may write ``mem[SIGMA]`` (any value it wants in the time series' ``sigma``
column; NaN leaves it empty).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .base import ControllerSpec, Diag

CMD = 0
"""Index of the held command [rad] in the law's memory."""
SIGMA = 1
"""Index of the diagnostic the Python side reports as ``sigma`` (NaN: none)."""
N_MEM = 2


@dataclass(frozen=True, slots=True)
class ExternalGains:
    """No gains: the controller lives in Python."""


@njit(cache=True, error_model="numpy")
def external_step(obs, nom, gains, mem, diag):
    """The command the Python side wrote into ``mem[CMD]`` [rad]."""
    if mem[SIGMA] == mem[SIGMA]:
        diag[Diag.SIGMA] = mem[SIGMA]
    return mem[CMD]


def external_memory(gains_arr, nom, obs0) -> np.ndarray:
    """Zero steering until the Python side says otherwise; no diagnostic."""
    mem = np.zeros(N_MEM)
    mem[SIGMA] = np.nan
    return mem


SPEC = ControllerSpec(
    name="external",
    summary="a controller written in Python, through the step API (sumo_bridge.Env)",
    step=external_step,
    gains={"realistic": ExternalGains()},
    init_memory=external_memory,
    in_paper=False,
)
