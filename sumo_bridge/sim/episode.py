"""Many SUMO steps of an offline run in one compiled call.

Offline (no traffic, no GUI: the :class:`~sumo_bridge.sim.loop.NullBackend`) nothing outside the kernel
runs between two SUMO steps: the traffic context is the same constant every step, the speed cap is
infinite. :func:`_build_episode` holds the compiled loop over SUMO steps ``i0 .. i1`` that does what the
per-step loop does for each, in the same order with the same arithmetic: the kernel's control periods of
the step (``advance``), then the step's time-series row (:func:`~sumo_bridge.sim.kernel.record_row`),
stopping at the first status that is not OK. So the rows and statistics are bit-identical to the per-step
loop's (a test compares them on every law), and the return to Python per SUMO step (about 7 us, 0.06 s
of a 90 s run, measured) is paid once per call.

:mod:`.kernel_cache` generates the function into the kernel's module next to ``advance`` (the call
``advance_fn(`` becomes ``advance(law,``); a law outside the registry gets the closure of
:func:`_build_episode` around its own closure kernel. The loop calls it one stretch of
:data:`~sumo_bridge.sim.bounds.CHECK_EVERY_STEPS` steps at a time, so that Ctrl-C, a progress bar and a
cost bound are looked at every second of simulated time.

Pure numerics: this module imports neither SUMO nor any package that does.
"""

from __future__ import annotations

import math

from numba import njit

from .kernel import record_row


def _build_episode(advance_fn):
    """The compiled loop over SUMO steps around the kernel ``advance_fn`` (see the module docstring)."""

    @njit(cache=False, error_model="numpy")
    def episode(i0, i1, sumo_step_s, n_ctrl, x, n_sub, dt, p, grid, ds, closed,
                nom, gains, mem, diag, obs, stats, lim, work, noise, hist, rows, ls):
        """SUMO steps ``i0`` .. ``i1`` (inclusive, from t = (i0 - 1) sumo_step_s) offline: v_cap = inf, the
        step's noise rows (``noise``: n_ctrl rows per step from step i0 on, or 0 rows), row i of ``rows``
        written after step i. Returns (status, last step done, time reached) as the per-step loop has them."""
        noisy = noise.shape[0] > 0
        t = (i0 - 1) * sumo_step_s
        code = 0
        for i in range(i0, i1 + 1):
            t0 = (i - 1) * sumo_step_s
            nz = noise
            if noisy:
                k0 = (i - i0) * n_ctrl
                nz = noise[k0:k0 + n_ctrl]
            code, k_done = advance_fn(x, t0, n_ctrl, n_sub, dt, math.inf, p, grid, ds, closed,
                                      nom, gains, mem, diag, obs, stats, lim, work, nz, hist)
            t = t0 + k_done * dt
            record_row(rows[i], x, t, grid, ds, closed, ls, p, diag, stats, nom)
            if code != 0:
                return code, i, t
        return code, i1, t

    return episode


__all__ = ["_build_episode"]
