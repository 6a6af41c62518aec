"""Figures of the paper reproduction, drawn from the saved CSVs only (``DIR/table.csv``, ``DIR/runs/*.csv``,
``DIR/road.csv``), in the spirit of the paper's Figs. 6-18:

- ``lateral_<test>_<variant>_<config>.png``: y_L and e_y against time for the compared controllers, and
  |y_L| in the sharp turn (paper t in [52, 58] s, road position) on a log scale;
- ``steering_<test>_<variant>_<config>.png``: road-wheel angle against time;
- ``map_<test>_<variant>_<config>.png``: the driven CG path over the road, whole track and the sharp turn;
- ``disturbance_3_<variant>_<config>.png``: d, the estimates d_hat and the estimation error d - d_hat.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .specs import WINDOWS  # noqa: E402
from .track import DEFAULT_SPEC, s_ref_m  # noqa: E402

COLORS = {"smc": "tab:gray", "smc-sat": "tab:brown", "st-smc": "tab:blue", "asmc-dob": "tab:orange",
          "afsmc-dob": "tab:green"}


def _color(label: str, k: int) -> str:
    if label in COLORS:
        return COLORS[label]
    return ["tab:red", "tab:purple", "tab:olive", "tab:cyan"][k % 4]


def _turn_window_s() -> tuple[float, float]:
    s0, s1 = s_ref_m(np.array(WINDOWS["turn"]))
    return float(s0) + DEFAULT_SPEC.start_s_m, float(s1) + DEFAULT_SPEC.start_s_m


def _load(out: Path, group: pd.DataFrame) -> list[tuple[str, pd.DataFrame, dict]]:
    res = []
    for _, r in group.iterrows():
        f = out / "runs" / f"{r['run']}.csv"
        if f.exists():
            res.append((r["controller"], pd.read_csv(f), r.to_dict()))
    return res


def _title(test, variant, config, n=""):
    return f"test {test}, {variant} speed profile, {config} configuration{n}"


def _failed_note(row: dict) -> str:
    if bool(row.get("completed")) and str(row.get("completed")).lower() != "false":
        return ""
    return f" (failed {row.get('failure_time_s', float('nan')):.1f} s)"


def _save(fig, out, kind, title, test, variant, config) -> Path:
    """Title, lay out, write ``figures/<kind>_<test>_<variant>_<config>.png`` and close the figure."""
    fig.suptitle(f"{title} - " + _title(test, variant, config))
    fig.tight_layout()
    p = out / "figures" / f"{kind}_{test}_{variant}_{config}.png"
    fig.savefig(p, dpi=90)
    plt.close(fig)
    return p


def fig_lateral(out, runs, test, variant, config) -> Path:
    s0, s1 = _turn_window_s()
    fig, ax = plt.subplots(3, 1, figsize=(10, 9))
    for k, (lab, df, row) in enumerate(runs):
        c = _color(lab, k)
        ax[0].plot(df.t_s, df.y_l_m, lw=0.9, color=c, label=lab + _failed_note(row))
        ax[1].plot(df.t_s, df.e_y_m, lw=0.9, color=c, label=lab)
        m = (df.s_m >= s0) & (df.s_m <= s1)
        if m.any():
            ax[2].semilogy(df.t_s[m], np.maximum(np.abs(df.y_l_m[m]), 1e-12), lw=0.9, color=c, label=lab)
    ax[0].set_ylabel("y_L (look-ahead) [m]")
    ax[1].set_ylabel("e_y (CG) [m]")
    ax[2].set_ylabel("|y_L| in the sharp turn [m]")
    ax[2].set_xlabel("t [s] (zoom: road of paper t = 52-58 s)")
    ax[1].set_xlabel("t [s]")
    for a in ax:
        a.grid(alpha=0.3)
    ax[0].legend(loc="best", fontsize=8)
    return _save(fig, out, "lateral", "Lateral error", test, variant, config)


def fig_steering(out, runs, test, variant, config) -> Path:
    fig, ax = plt.subplots(2, 1, figsize=(10, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    for k, (lab, df, row) in enumerate(runs):
        ax[0].plot(df.t_s, df.delta_rad, lw=0.8, color=_color(lab, k), label=lab + _failed_note(row))
    if runs:
        df = max((r[1] for r in runs), key=len)
        ax[1].plot(df.t_s, df.kappa_1pm, color="k", lw=1)
        ax1b = ax[1].twinx()
        ax1b.plot(df.t_s, df.vx_mps * 3.6, color="tab:red", lw=1)
        ax1b.set_ylabel("v_x [km/h]", color="tab:red")
    ax[0].set_ylabel("road-wheel angle delta [rad]")
    ax[1].set_ylabel("curvature [1/m]")
    ax[1].set_xlabel("t [s]")
    ax[0].legend(loc="best", fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    return _save(fig, out, "steering", "Steering", test, variant, config)


def fig_map(out, runs, road, test, variant, config) -> Path:
    s0, s1 = _turn_window_s()
    fig, ax = plt.subplots(1, 2, figsize=(12, 5.5))
    nx, ny = -np.sin(road.psi_rad), np.cos(road.psi_rad)
    for a in ax:
        a.plot(road.x_m, road.y_m, "k--", lw=0.8, label="reference (lane-0 centre)")
        for sgn in (1, -1):
            a.plot(road.x_m + sgn * road.half_width_m * nx, road.y_m + sgn * road.half_width_m * ny,
                   color="0.6", lw=0.6)
    for k, (lab, df, row) in enumerate(runs):
        for a in ax:
            a.plot(df.x_m, df.y_m, lw=1.0, color=_color(lab, k), label=lab + _failed_note(row))
    m = (road.s_m >= s0 - 20) & (road.s_m <= s1 + 20)
    if m.any():
        xs, ys = road.x_m[m], road.y_m[m]
        ax[1].set_xlim(xs.min() - 5, xs.max() + 5)
        ax[1].set_ylim(ys.min() - 5, ys.max() + 5)
    ax[0].set_title("whole track")
    ax[1].set_title("sharp turn (paper t = 52-58 s)")
    ax[0].set_aspect("equal", adjustable="datalim")
    ax[1].set_aspect("equal", adjustable="box")
    for a in ax:
        a.set_xlabel("x [m]")
        a.set_ylabel("y [m]")
        a.grid(alpha=0.3)
    ax[0].legend(loc="best", fontsize=7)
    return _save(fig, out, "map", "Driven path (CG)", test, variant, config)


def fig_disturbance(out, runs, test, variant, config) -> Path:
    fig, ax = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    drawn = False
    for k, (lab, df, row) in enumerate(runs):
        if not np.isfinite(df.d_hat).any():
            continue
        if not drawn:
            ax[0].plot(df.t_s, df.d_true, color="k", lw=1.5, label="d (true)")
            drawn = True
        c = _color(lab, k)
        ax[0].plot(df.t_s, df.d_hat, lw=0.9, color=c, label=f"d_hat {lab}" + _failed_note(row))
        ax[1].plot(df.t_s, df.d_true - df.d_hat, lw=0.9, color=c, label=lab)
    ax[0].set_ylabel("d, d_hat [m/s]")
    ax[1].set_ylabel("d - d_hat [m/s]")
    ax[1].set_xlabel("t [s]")
    ax[0].legend(loc="best", fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    return _save(fig, out, "disturbance", "Mismatched disturbance and its estimates", test, variant, config)


def make_figures(out: Path) -> list[Path]:
    out = Path(out)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    table = pd.read_csv(out / "table.csv", dtype={"test": str}, keep_default_na=False,
                        na_values=["nan"])
    road = pd.read_csv(out / "road.csv") if (out / "road.csv").exists() else None
    figs: list[Path] = []
    for (test, variant, config), g in table.groupby(["test", "variant", "config"], sort=False):
        runs = _load(out, g)
        if not runs:
            continue
        figs.append(fig_lateral(out, runs, test, variant, config))
        figs.append(fig_steering(out, runs, test, variant, config))
        if road is not None and test in ("1", "2"):
            figs.append(fig_map(out, runs, road, test, variant, config))
        if test == "3":
            figs.append(fig_disturbance(out, runs, test, variant, config))
    return figs
