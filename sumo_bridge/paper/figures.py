"""Figures of the paper reproduction, drawn from the saved CSVs only (``DIR/table.csv``, ``DIR/runs/*.csv``,
``DIR/sensitivity.csv``, ``DIR/road.csv``), in the spirit of the paper's Figs. 5-18 (``FIGURE_INDEX`` maps
each of the paper's figures to ours). Time axes are **paper time** (the time at which the paper's speed
profile reaches the road position), so a slower variant is shown on the same road; error panels are log
scale (|y_L| and |e_y|), so millimetre and metre-level errors are both readable; every law has its own
colour and line style.

- ``lateral_<test>_<variant>_<config>.png``: |y_L| and |e_y| against paper time, and |y_L| in the sharp turn;
- ``steering_<...>.png``: the road-wheel angle with the envelope of the applied command over each logged
  interval (chattering stays visible) and the road's feed-forward kappa (L + K_v v^2);
- ``map_<...>.png``: the driven CG path over the road (whole track and the sharp turn);
- ``disturbance_3_<...>.png``: d, the DOB estimates and d - d_hat;
- ``chattering.png``: the control-rate command of the sign SMC and AFSMC-DOB (``runs/*.trace.csv``), at
  the true switching frequency, with frequency and amplitude measured from the trace;
- ``sensitivity.png``: the literal Table-2 gains against the control period and the actuator lag.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..sim.plots import subplots
from .specs import TRACED, WINDOWS
from .track.profiles import DEFAULT_SPEC, s_ref_m, t_of_s_ref_s

STYLE = {"smc": ("tab:gray", "-"), "smc-sat": ("tab:brown", "--"), "st-smc": ("tab:blue", "-"),
         "asmc-dob": ("tab:orange", "--"), "afsmc-dob": ("tab:green", ":"), "stanley": ("tab:red", "-."),
         "pure-pursuit": ("tab:purple", "-."), "lqr": ("tab:olive", "-.")}
EXTRA = (("tab:cyan", "--"), ("tab:pink", ":"), ("black", "-."), ("tab:red", ":"))

FIGURE_INDEX = (
    ("5", "sign SMC, steering (the control input)", "steering_1_feasible_*.png (smc), chattering.png"),
    ("6", "sign SMC, lateral error", "lateral_1_feasible_*.png (smc)"),
    ("7", "SMC with sat, lateral error", "lateral_1_*.png (smc-sat)"),
    ("8", "super-twisting, lateral error", "lateral_1_*.png (st-smc; sharp-turn panel)"),
    ("9-10", "steering of ST, ASMC-DOB, AFSMC-DOB", "steering_1_*.png"),
    ("11", "trajectories, test 1", "map_1_*.png"),
    ("12", "test 1b, ASMC-DOB vs AFSMC-DOB", "lateral_1b_*.png"),
    ("13", "trajectories, test 2", "map_2_*.png"),
    ("14-15", "test 2, lateral error and steering", "lateral_2_*.png, steering_2_*.png"),
    ("16", "test 3, lateral error", "lateral_3_*.png"),
    ("17", "test 3, d and the estimates", "disturbance_3_*.png"),
    ("18", "test 3, DOB vs DOB-FS estimation error", "disturbance_3_*.png (lower panel)"),
    ("Table 3", "chattering", "chattering.png, sensitivity.png"),
)
"""(paper figure, what it shows, our figure files)."""


def _style(label: str, k: int) -> tuple[str, str]:
    return STYLE.get(label, EXTRA[k % len(EXTRA)])


def paper_time_s(s_m) -> np.ndarray:
    """Paper time of a road position of the paper track (its reference starts at DEFAULT_SPEC.start_s_m)."""
    return t_of_s_ref_s(np.asarray(s_m, dtype=float) - DEFAULT_SPEC.start_s_m)


def _window_s(name: str) -> tuple[float, float]:
    s0, s1 = s_ref_m(np.array(WINDOWS[name]))
    return float(s0) + DEFAULT_SPEC.start_s_m, float(s1) + DEFAULT_SPEC.start_s_m


def _load(out: Path, group: pd.DataFrame) -> list[tuple[str, pd.DataFrame, dict]]:
    res = []
    for _, r in group.iterrows():
        f = out / "runs" / f"{r['run']}.csv"
        if f.exists():
            df = pd.read_csv(f)
            df["t_paper_s"] = paper_time_s(df.s_m)
            res.append((r["controller"], df, r.to_dict()))
    return res


def _title(test, variant, config):
    return f"test {test}, {variant} speed profile, {config} configuration"


def _failed_note(row: dict) -> str:
    if str(row.get("completed")).lower() == "true":
        return ""
    return f" (failed {row.get('failure_time_s', float('nan')):.1f} s)"


def _save(fig, out, name, title) -> Path:
    fig.suptitle(title)
    fig.tight_layout()
    p = out / "figures" / f"{name}.png"
    fig.savefig(p, dpi=90)
    return p


def _logabs(v) -> np.ndarray:
    return np.maximum(np.abs(np.asarray(v, dtype=float)), 1e-9)


def fig_lateral(out, runs, test, variant, config) -> Path:
    s0, s1 = _window_s("turn")
    fig, ax = subplots(3, 1, figsize=(10, 10))
    for k, (lab, df, row) in enumerate(runs):
        c, ls = _style(lab, k)
        kw = dict(lw=1.0, color=c, ls=ls)
        ax[0].semilogy(df.t_paper_s, _logabs(df.y_l_m), label=lab + _failed_note(row), **kw)
        ax[1].semilogy(df.t_paper_s, _logabs(df.e_y_m), label=lab, **kw)
        m = (df.s_m >= s0) & (df.s_m <= s1)
        if m.any():
            ax[2].semilogy(df.t_paper_s[m], _logabs(df.y_l_m[m]), label=lab, **kw)
    ax[0].set_ylabel("|y_L| (look-ahead) [m]")
    ax[1].set_ylabel("|e_y| (CG) [m]")
    ax[2].set_ylabel("|y_L| in the sharp turn [m]")
    ax[2].set_xlabel("paper time [s] (the road position the paper's profile reaches then); zoom: 52-58 s")
    ax[1].set_xlabel("paper time [s]")
    for a in ax:
        a.grid(alpha=0.3, which="both")
    ax[0].legend(loc="best", fontsize=8, ncol=2)
    return _save(fig, out, f"lateral_{test}_{variant}_{config}", "Lateral error (log scale) - "
                 + _title(test, variant, config))


def fig_steering(out, runs, test, variant, config) -> Path:
    fig, ax = subplots(2, 1, figsize=(10, 6.5), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    for k, (lab, df, row) in enumerate(runs):
        c, ls = _style(lab, k)
        ax[0].plot(df.t_paper_s, df.delta_rad, lw=0.9, color=c, ls=ls, label=lab + _failed_note(row))
        ax[0].fill_between(df.t_paper_s, df.delta_cmd_min_rad, df.delta_cmd_max_rad, color=c, alpha=0.25, lw=0)
    if runs:
        df = max((r[1] for r in runs), key=len)
        ax[0].plot(df.t_paper_s, df.delta_ff_rad, color="k", lw=0.8, ls=(0, (1, 2)),
                   label="road's feed-forward kappa (L + K_v v^2)")
        ax[1].plot(df.t_paper_s, df.kappa_1pm, color="k", lw=1)
        ax1b = ax[1].twinx()
        ax1b.plot(df.t_paper_s, df.vx_mps * 3.6, color="tab:red", lw=1)
        ax1b.set_ylabel("v_x [km/h]", color="tab:red")
    ax[0].set_ylabel("road-wheel angle [rad]\n(band: applied command min-max)")
    ax[1].set_ylabel("curvature [1/m]")
    ax[1].set_xlabel("paper time [s]")
    ax[0].legend(loc="best", fontsize=8, ncol=2)
    for a in ax:
        a.grid(alpha=0.3)
    return _save(fig, out, f"steering_{test}_{variant}_{config}", "Steering - " + _title(test, variant, config))


def fig_map(out, runs, road, test, variant, config) -> Path:
    s0, s1 = _window_s("turn")
    fig, ax = subplots(1, 2, figsize=(12, 5.5))
    nx, ny = -np.sin(road.psi_rad), np.cos(road.psi_rad)
    for a in ax:
        a.plot(road.x_m, road.y_m, "k--", lw=0.8, label="reference (lane-0 centre)")
        for sgn in (1, -1):
            a.plot(road.x_m + sgn * road.half_width_m * nx, road.y_m + sgn * road.half_width_m * ny,
                   color="0.6", lw=0.6)
    for k, (lab, df, row) in enumerate(runs):
        c, ls = _style(lab, k)
        for a in ax:
            a.plot(df.x_m, df.y_m, lw=1.0, color=c, ls=ls, label=lab + _failed_note(row))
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
    return _save(fig, out, f"map_{test}_{variant}_{config}", "Driven path (CG) - " + _title(test, variant, config))


def fig_disturbance(out, runs, test, variant, config) -> Path:
    fig, ax = subplots(2, 1, figsize=(10, 6.5), sharex=True)
    drawn = False
    for k, (lab, df, row) in enumerate(runs):
        if not np.isfinite(df.d_hat).any():
            continue
        if not drawn:
            ax[0].plot(df.t_s, df.d_true, color="k", lw=2.0, label="d (true)")
            drawn = True
        c, ls = _style(lab, k)
        ax[0].plot(df.t_s, df.d_hat, lw=1.0, color=c, ls=ls, label=f"d_hat {lab}" + _failed_note(row))
        ax[1].semilogy(df.t_s, _logabs(df.d_true - df.d_hat), lw=1.0, color=c, ls=ls, label=lab)
    ax[0].set_ylabel("d, d_hat [m/s]")
    ax[1].set_ylabel("|d - d_hat| [m/s]")
    ax[1].set_xlabel("t [s] (the disturbance is defined in time)")
    ax[0].legend(loc="best", fontsize=8)
    for a in ax:
        a.grid(alpha=0.3, which="both")
    return _save(fig, out, f"disturbance_{test}_{variant}_{config}", "Mismatched disturbance and its estimates - "
                 + _title(test, variant, config))


def limit_cycle(trace: pd.DataFrame) -> tuple[float, float]:
    """(frequency [Hz], peak-to-peak [rad]) of the applied command's oscillation in a trace: its
    direction reversals counted over the trace (two per cycle) and the peak-to-peak of the command
    about its quadratic trend (the road's slow part)."""
    t = trace.t_s.to_numpy()
    c = trace.delta_cmd_applied_rad.to_numpy()
    if len(t) < 4:
        return float("nan"), float("nan")
    dc = np.diff(c)
    s = np.sign(dc[np.abs(dc) > 1e-12])
    rev = int(np.sum(s[1:] != s[:-1]))
    span = t[-1] - t[0] + (t[1] - t[0])
    resid = c - np.polyval(np.polyfit(t - t[0], c, 2), t - t[0])
    return rev / 2.0 / span, float(resid.max() - resid.min())


def fig_chattering(out, table: pd.DataFrame) -> Path | None:
    """Control-rate traces of the test-1 feasible runs of TRACED controllers in both configurations."""
    rows = table[(table.test == "1") & (table.variant == "feasible") & table.controller.isin(TRACED)]
    panels = []
    for _, r in rows.iterrows():
        f = out / "runs" / f"{r['run']}.trace.csv"
        if f.exists():
            panels.append((r, pd.read_csv(f)))
    if not panels:
        return None
    fig, ax = subplots(len(panels), 1, figsize=(10, 2.6 * len(panels)), squeeze=False)
    for a, (r, tr) in zip(ax[:, 0], panels):
        hz, p2p = limit_cycle(tr)
        c, ls = _style(r["controller"], 0)
        t0 = float(tr.t_s.iloc[0])
        tms = (tr.t_s - t0) * 1e3
        a.step(tms, tr.delta_cmd_applied_rad * 1e3, where="post", color=c, lw=0.9,
               label="applied command (held each period)")
        a.plot(tms + (tr.t_s.iloc[1] - tr.t_s.iloc[0]) * 1e3, tr.delta_rad * 1e3, color="k", lw=0.8,
               ls=":", label="road-wheel angle")
        a.set_title(f"{r['controller']}, {r['config']} configuration (Ts = {r['dt_control_s']:g} s): "
                    f"{hz:.4g} Hz, {p2p * 1e3:.3g} mrad peak to peak", fontsize=9)
        a.set_ylabel("[mrad]")
        a.grid(alpha=0.3)
        a.legend(loc="upper right", fontsize=7)
    ax[-1, 0].set_xlabel("t - 30 s [ms] (control rate: one step per control period)")
    return _save(fig, out, "chattering", "Steering at the control rate, test 1 feasible, on the 155 km/h straight")


def fig_sensitivity(out) -> Path | None:
    p = out / "sensitivity.csv"
    if not p.exists():
        return None
    d = pd.read_csv(p, keep_default_na=False, na_values=["nan"])
    if d.empty:
        return None
    fig, ax = subplots(1, 2, figsize=(12, 4.5))
    ts = d[d.sweep == "ts"].sort_values("dt_control_s")
    if not ts.empty:
        a = ax[0]
        a.loglog(ts.dt_control_s, _logabs(ts.max_abs_y_l_m), "o-", color="tab:green", label="max |y_L| [m]")
        a.loglog(ts.dt_control_s, _logabs(ts.mean_cmd_p2p_rad), "s--", color="tab:gray",
                 label="mean command peak-to-peak per SUMO step [rad]")
        a.loglog(ts.dt_control_s, np.maximum(ts.saturated_fraction, 1e-6), "^:", color="tab:red",
                 label="saturated fraction")
        bound = ts[ts.loop_gain_e4 >= 2.0]
        if not bound.empty:
            a.axvline(bound.dt_control_s.min(), color="k", lw=0.8, ls=":")
            a.text(bound.dt_control_s.min(), a.get_ylim()[1], " k1 alpha Ts b/b_hat >= 2", fontsize=8, va="top")
        a.set_xlabel("control period Ts [s]")
        a.set_title("afsmc-dob, Table-2 gains, test 1 feasible (paper configuration)", fontsize=9)
        a.legend(fontsize=7)
        a.grid(alpha=0.3, which="both")
    tau = d[d.sweep == "tau"]
    for k, (ctrl, g) in enumerate(tau.groupby("controller", sort=False)):
        g = g.sort_values("actuator_tau_s")
        c, ls = _style(ctrl, k)
        ax[1].loglog(g.actuator_tau_s, _logabs(g.max_abs_y_l_m), "o", color=c, ls=ls, label=f"{ctrl}: max |y_L|")
    ax[1].set_xlabel("actuator lag tau [s] (0.7 rad/s rate limit behind it)")
    ax[1].set_ylabel("max |y_L| [m]")
    ax[1].set_title("Table-2 gains at Ts = 10 us, first 20 s of test 1 feasible (realistic actuator)", fontsize=9)
    ax[1].legend(fontsize=8)
    ax[1].grid(alpha=0.3, which="both")
    return _save(fig, out, "sensitivity", "Literal gains against the control period and the actuator lag")


def make_figures(out: Path) -> list[Path]:
    out = Path(out)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    for old in (out / "figures").glob("*.png"):  # figures of a previous layout are not this report's
        old.unlink()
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
    for f in (fig_chattering(out, table), fig_sensitivity(out)):
        if f is not None:
            figs.append(f)
    return figs
