"""Figures, drawn only from saved CSVs (never from inside a run).

Every figure of the package is a :class:`matplotlib.figure.Figure` made by :func:`subplots` and written with
``Figure.savefig``: matplotlib's object API, so no backend is chosen and no pyplot state is touched
(a caller's own pyplot session and backend are left as they are).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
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


def run_title(summ: dict, width: int = 95) -> str:
    """A run figure's title: ``controller [config] on network``, and for a failed run ``FAILED at t = 12.34
    s: reason`` on a second line (times to 0.01 s; long lines wrapped to ``width`` characters, so the title
    fits a 9-inch figure)."""
    import math
    import textwrap

    head = f"{summ.get('controller', '')} [{summ.get('config', '')}] on {summ.get('network', '')}"
    lines = textwrap.wrap(head, width) or [""]
    if summ and not summ.get("completed", True):
        ft = summ.get("failure_time_s")
        when = f" at t = {ft:.2f} s" if isinstance(ft, (int, float)) and math.isfinite(ft) else ""
        lines += textwrap.wrap(f"FAILED{when}: {summ.get('failure_reason', '')}", width)
    return "\n".join(lines[:3])


LINK_STATE_COLOURS = {0: ("tab:green", "priority / green"), 1: ("tab:orange", "yield"),
                      2: ("tab:purple", "stop sign"), 3: ("gold", "yellow"), 4: ("tab:red", "red")}
"""Colour and label of each ``next_link_state`` code (``sumo_bridge.sumo.rules.STATE_CODES``)."""


def plot_run(run_dir: Path, name: str = "lateral_error.png") -> Path:
    """Lateral errors (e_y and y_L), steering and curvature against time for one run; on a route with
    signals or junctions to yield at (a finite ``next_link_state``), a fourth panel: the speed against time
    over the state of the next such link (:func:`plot_link_states`)."""
    run_dir = Path(run_dir)
    df = pd.read_csv(run_dir / "timeseries.csv")
    summ = json.loads((run_dir / "summary.json").read_text()) if (run_dir / "summary.json").exists() else {}
    links = "next_link_state" in df and df.next_link_state.notna().any()
    fig, ax = subplots(4 if links else 3, 1, figsize=(9, 10 if links else 7.5), sharex=True)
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
    ax[2].grid(alpha=0.3)
    if links:
        plot_link_states(ax[3], df)
    ax[-1].set_xlabel("t [s]")
    fig.suptitle(run_title(summ), fontsize=10)
    fig.tight_layout()
    out = run_dir / name
    fig.savefig(out, dpi=110)
    return out


def plot_link_states(ax, df: pd.DataFrame) -> None:
    """The speed [km/h] against time over bands of the next watched link's state (the time series'
    ``next_link_state``, :data:`LINK_STATE_COLOURS`; white where none is in the look-ahead), and the
    distance to its stop line [m] on the right axis."""
    t = df.t_s.to_numpy()
    key = df.next_link_state.fillna(-1).to_numpy().astype(int)
    cuts = [0, *(np.nonzero(np.diff(key))[0] + 1), len(t)]
    for a, b in zip(cuts[:-1], cuts[1:]):  # one band per run of equal states
        if key[a] >= 0:
            ax.axvspan(t[a], t[min(b, len(t) - 1)], color=LINK_STATE_COLOURS[key[a]][0], alpha=0.25, lw=0)
    ax.plot(df.t_s, df.vx_mps * 3.6, lw=1.2, color="k", label="speed")
    ax.set_ylabel("speed [km/h]")
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    ax2 = ax.twinx()
    ax2.plot(df.t_s, df.next_link_m, lw=1, color="tab:blue", ls="--")
    ax2.set_ylabel("to the stop line [m]", color="tab:blue")
    ax2.set_ylim(bottom=0.0)
    seen = sorted(set(key[key >= 0].tolist()))
    from matplotlib.patches import Patch

    ax.legend(handles=[Patch(color=LINK_STATE_COLOURS[c][0], alpha=0.4, label=LINK_STATE_COLOURS[c][1])
                       for c in seen], loc="upper right", title="next link", fontsize=8)
