"""``report.md`` of the paper reproduction (second edition), from the saved tables only.

Inputs: ``table.csv``, ``feasibility.csv``, ``sensitivity.csv`` and ``timing.csv`` of the reproduction
folder, and the fair comparison's tables (``--fair``, default the sibling folder ``fair_comparison``)
for the ranking at equal effort. The claims are :mod:`sumo_bridge.paper.claims`; the figures
:mod:`sumo_bridge.paper.figures`. A ``--quick`` table (shortened runs) gets no verdicts: it is a smoke run.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..sim.results import atomic_write_text, markdown_table
from . import figures
from .claims import Table, cell, claims_table, g
from .specs import CONFIG_ORDER, KAPPA_CHECK, L2_DOB_PAIR

#: the independent simulation's figures (1 kHz, rate limit, tau = 5 ms, test 1 on the curvature x 0.65
#: variant, max |y_L| [m]; docs/model.md, corrections E1-E13)
REFERENCE_T1_MAX_YL = {"st-smc": 1.2e-4, "asmc-dob": 1.6e-3, "afsmc-dob": 1.6e-3, "smc-sat": 6.1e-3}


def report(out: Path, fair: Path | None = None) -> dict:
    """Figures and report.md from DIR's CSVs only (no simulation)."""
    out = Path(out)
    if fair is None and (out.parent / "fair_comparison" / "verdicts.csv").exists():
        fair = out.parent / "fair_comparison"
    figs = figures.make_figures(out)
    md = write_report(out, figs, fair)
    return {"figures": figs, "report": md}


def _conditions(t: Table) -> list[str]:
    return [
        "## Conditions\n",
        "- Road: the synthetic paper track (`networks/paper_track`, [docs/model.md](../../docs/model.md) 5.1), "
        "driven in SUMO 1.28 with the pose written back by `moveToXY`; **traffic 0, seed 0**; L_s = 5 m; 90 s.",
        "- `paper` (p): Table-2 gains, delta = clip(delta_cmd, +-0.5 rad), controller and plant at 10 us "
        "(5 us at +30 %), linear mu C tyre. `realistic` (r): 1 kHz, 0.5 rad / 0.7 rad/s behind a 5 ms lag, Dugoff "
        "tyre, the DOB laws' gains rescaled (docs/model.md 3.6). The realistic rescaling favours the DOB laws "
        "(their switching gain 15 m/s^2 against SMC's 3): the ranking at equal effort is the fair comparison's.",
        "- Test 1's friction: the paper track's profile `paper-cos` (per lane the mean of 0.9 + 0.1 cos(2 pi t/30)), "
        "the same values in SUMO and the plant. Test 3: d(t) = sin(2 pi (t - 10)/20) m/s on e_y_dot; the "
        f"DOB/DOB-FS pair is AFSMC-DOB with `observer` = 0 / 1 at l2 = {L2_DOB_PAIR:g}.",
        "- Errors: **y_L** = e_y + L_s sin(e_psi) (controlled) and **e_y** (the CG's); every claim gives both.",
        _tyres(t) + "\n",
    ]


def _tyres(t: Table) -> str:
    """Which tyre each figure used, from the table's ``tyre`` column (a figure shows one configuration's
    runs; docs/model.md 1.3: near the friction limit the tyre decides the result)."""
    parts = []
    for cfg in CONFIG_ORDER:
        d = t.df[t.df.config == cfg]
        if d.empty:
            continue
        tyres = list(dict.fromkeys(d.tyre))
        if len(tyres) == 1:
            parts.append(f"every `{cfg}` ({cfg[0]}) run and figure `{tyres[0]}`")
        else:
            per = "; ".join(f"test {k}: " + ", ".join(f"`{x}`" for x in dict.fromkeys(d[d.test == k].tyre))
                            for k in dict.fromkeys(d.test))
            parts.append(f"`{cfg}` ({cfg[0]}) by test: {per}")
    return "- Tyres (the table's `tyre` column): " + "; ".join(parts) + "."


def _feasibility(out: Path) -> list[str]:
    import pandas as pd

    feas = pd.read_csv(out / "feasibility.csv", dtype={"test": str})
    rows = [[r.test, r.mu, g(r.max_v2_kappa_as_stated_mps2), g(r.mu_g_there_mps2), g(r.demand_over_mu_g),
             "yes" if str(r.feasible_as_stated).lower() == "true" else "no", g(r.max_v2_kappa_feasible_mps2),
             r.variants] for r in feas.itertuples()]
    return ["## Feasibility (largest v^2 |kappa| against mu g, as-stated profile)\n",
            markdown_table(["test", "mu", "max v^2 kappa [m/s^2]", "mu g there", "ratio", "drivable as stated",
                      "feasible variant", "variants run"], rows),
            "\nInfeasible tests run `as-stated` (lane limits) and `feasible` (speed capped at "
            "sqrt(0.8 mu g/|kappa|)); the claims use `feasible`.\n"]


def _claims(t: Table, fair: Path | None) -> list[str]:
    rows = []
    for k, c in enumerate(claims_table(t, fair), 1):
        where = f"Section {c['sec']}, " if c.get("sec") else ""
        said = f"\"{c['quote']}\" ({where}Fig. {c['fig']})" if c.get("quote") else f"(Fig. {c['fig']})"
        rows.append([k, c["claim"], said, c["y_l"], c["e_y"], f"**{c['verdict']}**", c["why"]])
    return ["## Claims\n",
            "p / r: the paper / realistic configuration, feasible variant. Each verdict is computed from the tables; "
            "beside it, the paper's sentence, verbatim (\"[...]\" marks a cut).\n",
            markdown_table(["#", "claim", "the paper says (verbatim)", "ours (y_L)", "ours (e_y, or more)", "verdict",
                            "why"], rows), ""]


def _mechanism(t: Table, fair: Path | None) -> list[str]:
    import numpy as np

    dh = {test: float(np.nanmax([t.v(test, c, k, "max_abs_d_hat_mps") for c in CONFIG_ORDER
                                 for k in ("asmc-dob", "afsmc-dob")])) for test in ("1", "1b", "2", "3")}
    L = ["## What makes the DOB laws hold the road\n",
         "With the paper's l = [6, 0] the observer is d_hat_dot = l1 (d - d_hat): it sees only a mismatched "
         "disturbance on e_y_dot, never the matched model error (a - a_hat) + (b - b_hat) u (docs/model.md 3.3). "
         "The largest |d_hat| of the DOB laws, feasible variant:\n",
         markdown_table(["test", "1", "1b", "2", "3 (d up to 1 m/s)"], [["max |d_hat| [m/s]", *(g(dh[x]) for x in
                                                                                          ("1", "1b", "2", "3"))]]),
         "\nWithout a mismatched disturbance (tests 1, 1b, 2) d_hat stays near zero: the observer does not "
         "estimate the lumped model error, and what separates ASMC-DOB from the conventional SMC and ST is its "
         "switching gain (1e4 against 3, and 2 / 8, in p; 15 against 3 in r). Only in test 3 does the DOB have "
         "something to estimate, and there it does (claim 17)."]
    if fair is not None and (fair / "ablations" / "outcomes.csv").exists():
        from ..studies.fair_report import MC_TEST_PREFIX, read_outcomes

        a = read_outcomes(fair / "ablations")
        a = a[~a.test.astype(str).str.startswith(MC_TEST_PREFIX) & a.completed]  # the named scenarios only
        piv = a.pivot_table(index="variant", columns="test", values="rms_y_l_m", sort=False, aggfunc="median")
        rows = [[v, *(g(float(piv.loc[v, c])) for c in piv.columns)] for v in piv.index]
        L += [f"\nThe fair comparison's ablations (results/{fair.name}, tuned gains, median over the tunings of "
              "the runs that completed, rms y_L [m]):\n",
              markdown_table(["variant", *piv.columns], rows),
              "\nSwitching the DOB off (l1 = 0) changes nothing where d = 0 and matters under the disturbance."]
    return L + [""]


def _sensitivity(t: Table) -> list[str]:
    if t.sens is None or t.sens.empty:
        return []
    s = t.sens
    ts = s[s.sweep == "ts"].sort_values("dt_control_s")
    tau = s[s.sweep == "tau"].sort_values(["controller", "actuator_tau_s"])
    L = ["## Sensitivity: the literal gains against the control period and the actuator lag\n",
         "AFSMC-DOB with Table-2 gains on test 1 (feasible, paper configuration) at other control periods. "
         "The E4 bound k1 alpha Ts (1 + l2) b/b_hat < 2 holds up to about 12 us:\n",
         markdown_table(["Ts [s]", "k1 alpha Ts b/b_hat", "completed", "max |y_L| [m]", "command p2p per step [rad]",
                   "reversals [1/s]", "saturated"],
                  [[g(r.dt_control_s), g(r.loop_gain_e4), "yes" if str(r.completed).lower() == "true" else
                    f"left at {g(r.failure_time_s, 's')}", g(r.max_abs_y_l_m), g(r.mean_cmd_p2p_rad),
                    g(r.cmd_reversals_per_s), g(r.saturated_fraction)] for r in ts.itertuples()]),
         "\nAbove the bound the 'proposed' law chatters like the conventional SMC (its command jumps by tens "
         "of milliradians each period) and at 1 ms it is bang-bang between the limits: the paper's "
         "chattering-free result needs Ts below about 12 us (E13).\n",
         "Against the actuator lag (realistic actuator, 0.7 rad/s rate limit behind tau, Ts = 10 us, Table-2 "
         "gains, the first 20 s of test 1 feasible):\n",
         markdown_table(["law", "tau [s]", "completed", "max |y_L| [m]", "command p2p per step [rad]"],
                  [[r.controller, g(r.actuator_tau_s), "yes" if str(r.completed).lower() == "true" else
                    f"left at {g(r.failure_time_s, 's')}", g(r.max_abs_y_l_m), g(r.mean_cmd_p2p_rad)]
                   for r in tau.itertuples()]),
         "\n" + _lag_sentence(tau) + "\n",
         "![sensitivity](figures/sensitivity.png)\n"]
    return L


def _lag_sentence(tau) -> str:
    """What the actuator-lag table shows, from its numbers."""
    parts = []
    for ctrl, gr in tau.groupby("controller", sort=False):
        gr = gr.sort_values("actuator_tau_s")
        a, b = float(gr.max_abs_y_l_m.iloc[0]), float(gr.max_abs_y_l_m.iloc[-1])
        parts.append(f"{ctrl}'s max |y_L| goes from {g(a, 'm')} at tau = {g(float(gr.actuator_tau_s.iloc[0]), 's')} to "
                     f"{g(b, 'm')} at {g(float(gr.actuator_tau_s.iloc[-1]), 's')} ({g(b / a if a > 0 else math.nan)}x)")
    return ("A lag raises sigma's relative degree (E6): " + "; ".join(parts) + ". This is why the realistic "
            "configuration uses a pure rate limit with tau = 5 ms.")


def _figures(figs: list[Path]) -> list[str]:
    L = ["## Figures\n", "Where each of the paper's figures is reproduced (every figure redraws from the "
         "committed CSVs: `lateral-study reproduce --report-only`):\n",
         markdown_table(["paper", "shows", "ours"], [list(r) for r in figures.FIGURE_INDEX])]
    names = {Path(f).name for f in figs}
    if "chattering.png" in names:
        L += ["\n![chattering](figures/chattering.png)\n",
              "The sign SMC's limit cycle at its true frequency: at the control rate, from the "
              "`runs/*.trace.csv` traces (the panel titles give the frequency and the peak-to-peak measured "
              "from them); the per-SUMO-step time series would alias it."]
    L.append("\n" + "\n".join(f"- [{n}](figures/{n})" for n in sorted(names)))
    return L + [""]


def _reference(t: Table) -> list[str]:
    rows = []
    for ctrl, ref in REFERENCE_T1_MAX_YL.items():
        for v in [x for x in t.variants("1") if x != "as-stated"]:
            ours = t.v("1", "realistic", ctrl, "max_abs_y_l_m", variant=v)
            f = ours / ref if ours == ours else math.nan
            rows.append([ctrl, v, g(ref), g(ours), g(f), "yes" if (f == f and (f > 3 or f < 1 / 3)) else "no"])
    return ["## Test 1 against the independent simulation (realistic, max |y_L|)\n",
            markdown_table(["law", "variant", "reference [m]", "ours [m]", "ours / reference", "off by > 3x"], rows),
            f"\nThe reference used curvature x {KAPPA_CHECK:g} at the stated speeds (our `kappa-{KAPPA_CHECK:g}` rows, "
            "offline since SUMO's lanes cannot be bent); our `feasible` variant caps the speed instead and drives the "
            "turn at 80 % of mu g, where the Dugoff tyre keeps 16 % of its cornering stiffness: the low-gain laws "
            "lose decimetres there, the high-gain ones millimetres.\n"]


def _baselines(t: Table) -> list[str]:
    d = t.df[t.df.test == "1"]
    base = [c for c in dict.fromkeys(d.controller) if str(d[d.controller == c].in_paper.iloc[0]).lower() != "true"]
    if not base:
        return []
    rows = [[c, cell(t, "1", c, "max_abs_y_l_m"), cell(t, "1", c, "max_abs_e_y_m")]
            for c in ("smc-sat", "st-smc", "afsmc-dob", *base)]
    return ["## Baselines beside the SMC family (not in the paper; test 1 feasible)\n",
            markdown_table(["law", "max |y_L| [m]", "max |e_y| [m]"], rows),
            "\nThe baselines keep their sourced default gains here; the fair comparison tunes them too.\n"]


def _runs(t: Table) -> list[str]:
    rows = []
    for _, r in t.df.iterrows():
        rows.append([r.test, r.variant, r.config, r.controller, "yes" if r.completed else
                     f"no, {r.failure_time_s:.2f} s", g(r.max_abs_y_l_m), g(r.max_abs_e_y_m), g(r.rms_y_l_m),
                     g(r.mean_cmd_p2p_rad)])
    return ["## Every run\n", "Full columns in `table.csv`.\n",
            markdown_table(["test", "variant", "config", "law", "completed", "max |y_L| [m]", "max |e_y| [m]", "rms y_L [m]",
                      "command p2p [rad]"], rows), ""]


def _cost(out: Path, dur: float) -> list[str]:
    import pandas as pd

    tim = out / "timing.csv"
    if not tim.exists():
        return []
    tm = pd.read_csv(tim)
    tot = tm[tm.run == "TOTAL"]
    L = ["## Cost (timing.csv; not deterministic)\n"]
    if not tot.empty:
        L.append(f"- whole reproduction: {tot.wall_s.iloc[0]:.0f} s wall on {int(tot.worker.iloc[0])} workers")
    return L


def write_report(out: Path, figs: list[Path], fair: Path | None = None) -> Path:
    """report.md from the tables (see the module docstring)."""
    out = Path(out)
    t = Table(out)
    dur = float(t.df.duration_s.max())
    L = ["# The paper's tests, reproduced (second edition)\n",
         "Generated by `lateral-study reproduce` from the tables in this folder; every number below is read "
         "from them. Paper: *A Nonlinear Robust Controller Design for Path Following of Intelligent Electrical "
         "Vehicle* (AFSMC-DOB), Section 4. The model, the paper's corrected equations and the corrections found "
         "by simulation (E1-E13) are in [docs/model.md](../../docs/model.md).\n"]
    if t.quick:
        L += [f"**Smoke run: every test shortened to {dur:g} s; the claims are not evaluated on it.**\n",
              _tyres(t) + "\n"]
        L += _runs(t)
        p = out / "report.md"
        atomic_write_text(p, "\n".join(L) + "\n")
        return p
    L += _conditions(t) + _feasibility(out) + _claims(t, fair) + _mechanism(t, fair) + _sensitivity(t)
    L += _figures(figs) + _reference(t) + _baselines(t) + _runs(t) + _cost(out, dur)
    p = out / "report.md"
    atomic_write_text(p, "\n".join(L) + "\n")
    return p


__all__ = ["report", "write_report"]
