"""Figures, drawn only from saved CSVs (never from inside a run).

Every figure of the package is a :class:`matplotlib.figure.Figure` made by :func:`subplots` and written with
``Figure.savefig``: matplotlib's object API, so no backend is chosen and no pyplot state is touched
(a caller's own pyplot session and backend are left as they are).
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
from matplotlib.figure import Figure


def subplots(nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float], constrained_layout: bool = False,
             **kw):
    """A new figure and its grid of axes, as ``pyplot.subplots`` gives them but without pyplot.

    Parameters
    ----------
    nrows, ncols : int
        The grid of axes.
    figsize : (float, float)
        Width and height [inch].
    constrained_layout : bool
        Lay the axes out with matplotlib's constrained layout.
    **kw
        ``sharex``, ``squeeze``, ``gridspec_kw``, ... of :meth:`matplotlib.figure.Figure.subplots`.

    Returns
    -------
    (Figure, Axes or array of Axes)
    """
    fig = Figure(figsize=figsize, constrained_layout=constrained_layout)
    return fig, fig.subplots(nrows, ncols, **kw)


def plot_run(run_dir: Path, name: str = "lateral_error.png") -> Path:
    """Lateral errors (e_y and y_L), steering and curvature against time for one run."""
    run_dir = Path(run_dir)
    df = pd.read_csv(run_dir / "timeseries.csv")
    summ = json.loads((run_dir / "summary.json").read_text()) if (run_dir / "summary.json").exists() else {}
    fig, ax = subplots(3, 1, figsize=(9, 7.5), sharex=True)
    ax[0].plot(df.t_s, df.e_y_m, label="e_y (CG)", lw=1)
    ax[0].plot(df.t_s, df.y_l_m, label="y_L (look-ahead)", lw=1)
    ax[0].set_ylabel("lateral error [m]")
    ax[0].legend(loc="upper right")
    ax[0].grid(alpha=0.3)
    ax[1].plot(df.t_s, df.delta_rad, lw=1, label="delta")
    ax[1].set_ylabel("road-wheel angle [rad]")
    ax[1].grid(alpha=0.3)
    ax[2].plot(df.t_s, df.kappa_1pm, lw=1, color="k")
    ax[2].set_ylabel("curvature [1/m]")
    ax2 = ax[2].twinx()
    ax2.plot(df.t_s, df.vx_mps * 3.6, lw=1, color="tab:red")
    ax2.set_ylabel("speed [km/h]", color="tab:red")
    ax[2].set_xlabel("t [s]")
    ax[2].grid(alpha=0.3)
    title = f"{summ.get('controller', '')} [{summ.get('config', '')}] on {summ.get('network', '')}"
    if summ and not summ.get("completed", True):
        title += f" - FAILED at {summ.get('failure_time_s')} s: {summ.get('failure_reason')}"
    fig.suptitle(title)
    fig.tight_layout()
    out = run_dir / name
    fig.savefig(out, dpi=110)
    return out
