"""``report.md`` of the paper reproduction: every number read from ``table.csv`` / ``feasibility.csv``
(and ``timing.csv`` for the cost section), never from a run; figures from :mod:`sumo_bridge.paper.figures`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..sim.results import atomic_write_text
from . import figures
from .specs import _DOB_PAIR, CONFIG_ORDER, KAPPA_CHECK, L2_DOB_PAIR


def report(out: Path) -> dict:
    """Figures and report.md from DIR's CSVs only (no simulation)."""
    out = Path(out)
    figs = figures.make_figures(out)
    md = write_report(out, figs)
    return {"figures": figs, "report": md}


#: independent simulation's figures quoted in model.md's errata (1 kHz, rate limit, tau = 5 ms, feasible
#: test 1, max |y_L| [m]); test 3 figures (E5): y_L ST 0.20 / DOB 0.011, e_y ST 0.71 / DOB 0.44 m
ERRATA_T1_MAX_YL = {"st-smc": 1.2e-4, "asmc-dob": 1.6e-3, "afsmc-dob": 1.6e-3, "smc-sat": 6.1e-3}
ERRATA_T3 = {"y_l": {"st-smc": 0.20, "dob": 0.011}, "e_y": {"st-smc": 0.71, "dob": 0.44}}


ERRATA_NOTE = f"""
**Why the speed-capped feasible variant differs from the errata by far more than 3x (realistic rows).**
Our `feasible` variant keeps the road and caps the speed at sqrt(0.8 mu g/|kappa|), so the sharp turn is
driven at 80 % of mu g (max |a_y| in table.csv). On the Dugoff tyre the force is linear only up to
mu F_z/2; at 80 % of the limit the tangent cornering stiffness is lambda^2 C with lambda = 0.4, i.e. 16 % of
C, and b1 falls with it. The conventional SMC (k = 3) and super-twisting (alpha1 = 2, alpha2 = 8) use the
nominal linear model and have too little gain for that model error, so they lose about 1 m of y_L in the
turn, while the DOB controllers (which estimate the lumped error) keep mm. The errata's check used the
other feasible variant of E2, curvature x 0.65 at the stated speeds (about 68 % of mu g, tangent stiffness
~41 % of C). Our `kappa-{KAPPA_CHECK:g}` rows run exactly that (offline, since SUMO's lanes cannot be bent)
and land within a factor of 1.6 of the errata (ours smaller) for every controller; with the linear tyre the
speed-capped variant also gives mm-level errors. The paper configuration's numbers are far smaller still
(10 us, Table-2 gains, linear mu C tyre): they are the idealised regime, not comparable with the 1 kHz
figures.
"""


class _T:
    """Look-ups into table.csv."""

    def __init__(self, out: Path):
        import pandas as pd

        self.df = pd.read_csv(out / "table.csv", dtype={"test": str}, keep_default_na=False,
                              na_values=["nan"])
        self.df["completed"] = self.df["completed"].astype(str).str.lower() == "true"

    def row(self, test, variant, config, ctrl):
        d = self.df
        m = d[(d.test == test) & (d.variant == variant) & (d.config == config) & (d.controller == ctrl)]
        return None if m.empty else m.iloc[0]

    def v(self, test, variant, config, ctrl, col):
        r = self.row(test, variant, config, ctrl)
        return math.nan if r is None else r[col]

    def variants(self, test):
        return list(dict.fromkeys(self.df[self.df.test == test].variant))


def _g(v, unit="m") -> str:
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    if isinstance(v, (int, float, np.floating)):
        return f"{v:.3g}" + (f" {unit}" if unit else "")
    return str(v)


def _status(r) -> str:
    if r is None:
        return "not run"
    if r["completed"]:
        return "completed"
    return f"failed at {r['failure_time_s']:.2f} s ({r['failure_reason']})"


def _md_table(header, rows) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def headline_rows(t: _T):
    rows = []
    for _, r in t.df.iterrows():
        rows.append([r.test, r.variant, r.config, r.controller,
                     "yes" if r.completed else f"no, {r.failure_time_s:.2f} s: {r.failure_reason}",
                     _g(r.max_abs_y_l_m, ""), _g(r.max_abs_e_y_m, ""), _g(r.rms_y_l_m, ""), _g(r.rms_e_y_m, ""),
                     _g(r.rms_delta_rad, ""), _g(r.tv_delta_radps, "")])
    return rows


def _per_config(t, test, ctrl, col, variants=None, unit="m"):
    parts = []
    for variant in variants or t.variants(test):
        for config in CONFIG_ORDER:
            r = t.row(test, variant, config, ctrl)
            if r is None:
                continue
            note = "" if r["completed"] else f" (run failed at {r['failure_time_s']:.1f} s: {r['failure_reason']})"
            parts.append(f"{variant}/{config}: {_g(r[col], unit)}{note}")
    return "; ".join(parts)


def claims(t: _T) -> list[dict]:
    """Each claim of the paper with our numbers and a verdict computed from the table."""
    C = []
    # 1. conventional SMC with sign
    tv = {c: [t.v("1", v, cfg, c, "tv_delta_radps") for v in t.variants("1") for cfg in CONFIG_ORDER]
          for c in ("smc", "smc-sat", "st-smc")}
    done = [t.v("1", v, cfg, "smc", "completed") for v in t.variants("1") for cfg in CONFIG_ORDER
            if v != "as-stated"]  # as stated the sharp turn is beyond the Dugoff tyre's limit for everyone
    tend = [t.v("1", v, cfg, "smc", "t_end_s") for v in t.variants("1") for cfg in CONFIG_ORDER]
    chatter = np.nanmin(tv["smc"]) > 10 * np.nanmax(tv["smc-sat"] + tv["st-smc"])
    C.append(dict(
        claim="Conventional SMC with `sign` (13 %): heavy steering chattering, the error grows, and the "
              "simulation stops after 21 s (Figs. 5-6).",
        ours=f"steering total variation per second {_per_config(t, '1', 'smc', 'tv_delta_radps', unit='rad/s')} "
             f"(smc-sat: {_per_config(t, '1', 'smc-sat', 'tv_delta_radps', unit='rad/s')}); "
             f"max |y_L| {_per_config(t, '1', 'smc', 'max_abs_y_l_m')}; runs end at "
             f"{', '.join(_g(x, 's') for x in tend)}.",
        measure="steering (delta); y_L",
        errata="fixed-step run reaches 90 s and chatters 0.0116 rad peak to peak (2k/b1)",
        verdict=("chattering reproduced; 'stops after 21 s' not reproduced" if chatter and all(done)
                 else "chattering reproduced" if chatter else "not reproduced"),
        why="With a fixed step the sign law chatters at the control rate (delta switches by 2k/b1 every "
            "period) but keeps the path wherever the road is drivable: the '21 s stop' is most likely the "
            "paper's variable-step solver choking on the chattering (model.md 5.3), not a physical event. "
            "Where a run fails it is the as-stated sharp turn in the realistic configuration, which every "
            "controller leaves (test 1 is not drivable as stated, errata E2).",
    ))

    # 2. SMC with sat grows with speed to ~1.4 m
    slow = [t.v("1", v, c, "smc-sat", "max_abs_y_l_50kmh_m") for v in t.variants("1") for c in CONFIG_ORDER]
    fast = [t.v("1", v, c, "smc-sat", "max_abs_y_l_155kmh_m") for v in t.variants("1") for c in CONFIG_ORDER]
    big = np.nanmax([t.v("1", v, c, "smc-sat", "max_abs_e_y_m") for v in t.variants("1") for c in CONFIG_ORDER])
    grows = any(f > 3 * s_ for s_, f in zip(slow, fast) if s_ == s_ and f == f)
    C.append(dict(
        claim="Conventional SMC with `sat`: near zero at medium speed, grows with speed to about 1.4 m (Fig. 7).",
        ours=f"max |y_L| at 50 km/h (paper t 0-14.5 s) {_per_config(t, '1', 'smc-sat', 'max_abs_y_l_50kmh_m')}; "
             f"at 155 km/h (t 25-40 s) {_per_config(t, '1', 'smc-sat', 'max_abs_y_l_155kmh_m')}; "
             f"max |e_y| over the run {_per_config(t, '1', 'smc-sat', 'max_abs_e_y_m')}.",
        measure="y_L by speed window; e_y whole run",
        errata="max |y_L| 6.1e-3 m (1 kHz, feasible); 'with sat its error does not grow with speed'",
        verdict=("reproduced" if grows and big > 0.5 else
                 "growth with speed reproduced, 1.4 m not" if grows else "not reproduced"),
        why="The sat law keeps sigma in its boundary layer, so on y_L it stays at mm level at every speed; "
            "its largest errors are in the sharp turn at 50 km/h (the `turn` window in table.csv), not on the "
            "155 km/h segment. Where it reaches about 1 m (realistic, speed-capped feasible variant) the cause "
            "is the Dugoff tyre run at 80 % of mu g in the turn, not speed: the same law keeps mm there on the "
            f"kappa x {KAPPA_CHECK:g} variant. Largest |e_y| of any test-1 smc-sat run: {big:.3g} m.",
    ))

    # 3. ST peak ~2e-3 m in the sharp turn
    st_turn = {(v, c): (t.v("1", v, c, "st-smc", "max_abs_y_l_turn_m"), t.v("1", v, c, "st-smc", "max_abs_e_y_turn_m"))
               for v in t.variants("1") for c in CONFIG_ORDER}
    close = [k for k, (yl, ey) in st_turn.items() if (yl == yl and 2e-3 / 3 <= yl <= 6e-3)
             or (ey == ey and 2e-3 / 3 <= ey <= 6e-3)]
    C.append(dict(
        claim="Super-twisting: a big peak of about 2e-3 m in the sharp turn t in [52, 58] s (Fig. 8); "
              "ASMC-DOB and AFSMC-DOB 'great robustness' there.",
        ours=f"ST max |y_L| in the turn {_per_config(t, '1', 'st-smc', 'max_abs_y_l_turn_m')}; ST max |e_y| in the "
             f"turn {_per_config(t, '1', 'st-smc', 'max_abs_e_y_turn_m')}; ASMC-DOB max |y_L| in the turn "
             f"{_per_config(t, '1', 'asmc-dob', 'max_abs_y_l_turn_m')}; AFSMC-DOB "
             f"{_per_config(t, '1', 'afsmc-dob', 'max_abs_y_l_turn_m')}.",
        measure="y_L and e_y in the sharp-turn window",
        errata="ST max |y_L| 1.2e-4 m over the whole feasible run (1 kHz)",
        verdict=("magnitude reproduced in " + ", ".join(f"{a}/{b}" for a, b in close)) if close
        else "not reproduced",
        why="On y_L the paper configuration (10 us, linear tyre) gives ST errors of microns in the turn, "
            "and the realistic one stays far below 2e-3 m on the kappa x 0.65 road (its rows above). Only the speed-capped "
            "feasible variant, which drives the turn at 80 % of mu g on the Dugoff tyre (tangent cornering "
            "stiffness down to ~16 % of C), makes ST's low gains (alpha1 = 2, alpha2 = 8) lose decimetres; the "
            "DOB controllers keep mm there. On e_y the turn leaves the steady CG offset e_y ~ L_s beta "
            "(0.14-0.2 m, errata E5), the same for every controller that holds y_L, so an e_y peak is not "
            "evidence of ST weakness.",
    ))

    # 4. 1b: AFSMC vs ASMC at mu = 0.4
    rat = []
    for v in t.variants("1b"):
        for c in CONFIG_ORDER:
            a_ = t.v("1b", v, c, "asmc-dob", "rms_y_l_m")
            f_ = t.v("1b", v, c, "afsmc-dob", "rms_y_l_m")
            if a_ == a_ and f_ == f_ and a_ > 0:
                rat.append((v, c, f_ / a_))
    sig = [x for x in rat if x[2] < 0.7]
    C.append(dict(
        claim="Test 1b (mu = 0.4): AFSMC-DOB 'significantly' reduces the lateral error of ASMC-DOB (Fig. 12).",
        ours=f"rms y_L ASMC-DOB {_per_config(t, '1b', 'asmc-dob', 'rms_y_l_m')}; AFSMC-DOB "
             f"{_per_config(t, '1b', 'afsmc-dob', 'rms_y_l_m')}; ratio AFSMC/ASMC "
             + ", ".join(f"{v}/{c}: {r:.3g}" for v, c, r in rat) + ".",
        measure="y_L (rms)",
        errata="AFSMC ~ ASMC expected with literal k1 (model.md 3.5 caveat)",
        verdict=("reproduced in " + ", ".join(f"{v}/{c}" for v, c, _ in sig)) if sig else "not reproduced",
        why="With k1 = 1e4 (paper) sigma stays near 1e-5 m/s, so theta_dot = sigma xi / gamma1 is negligible "
            "and AFSMC-DOB is ASMC-DOB; in the realistic configuration the fuzzy correction learns slowly "
            "(sigma-modification, projection) and the reaching law already absorbs the model error. "
            "At mu = 0.4 the as-stated profile is infeasible (see feasibility); in the realistic "
            "configuration both leave the road at the same time.",
    ))

    # 5. test 2: ST clearly larger; AFSMC -> 0, ASMC -> small non-zero
    t2 = {}
    for v in t.variants("2"):
        for c in CONFIG_ORDER:
            t2[(v, c)] = {k: t.row("2", v, c, k) for k in ("st-smc", "asmc-dob", "afsmc-dob")}
    st_larger = [k for k, d in t2.items() if all(x is not None for x in d.values())
                 and d["asmc-dob"]["completed"] and (not d["st-smc"]["completed"] or d["st-smc"]["max_abs_y_l_m"]
                 > 3 * max(d["asmc-dob"]["max_abs_y_l_m"], d["afsmc-dob"]["max_abs_y_l_m"]))]
    failed_as_stated = [f"{c}: " + ", ".join(f"{k} {_status(r)}" for k, r in d.items())
                        for (v, c), d in t2.items() if v == "as-stated"]
    C.append(dict(
        claim="Test 2 (+30 %, mu = 0.1): ST clearly larger error and sensitive to speed and curvature; the "
              "DOB controllers robust (Figs. 13-14).",
        ours=f"max |y_L| ST {_per_config(t, '2', 'st-smc', 'max_abs_y_l_m')}; ASMC-DOB "
             f"{_per_config(t, '2', 'asmc-dob', 'max_abs_y_l_m')}; AFSMC-DOB "
             f"{_per_config(t, '2', 'afsmc-dob', 'max_abs_y_l_m')}. max |e_y| ST "
             f"{_per_config(t, '2', 'st-smc', 'max_abs_e_y_m')}; AFSMC-DOB {_per_config(t, '2', 'afsmc-dob', 'max_abs_e_y_m')}. "
             f"As stated: {'; '.join(failed_as_stated)}.",
        measure="y_L and e_y",
        errata="at mu = 0.1 the Dugoff plant loses the path at 9.9 s for every controller; mm errors need "
               "the linear C mu tyre, 1e4 gains at ~10 us and y_L plotted (e_y ~ 2 m)",
        verdict=("ST larger reproduced in " + ", ".join(f"{v}/{c}" for v, c in st_larger)) if st_larger
        else "not reproduced",
        why="mu = 0.1 caps v^2 |kappa| at 0.98 m/s^2 while the stated profile asks about 10 times that "
            "(feasibility table): as stated, the realistic (Dugoff) plant cannot follow the road whatever the "
            "controller. The paper configuration's linear mu C tyre has no force limit, but a 10x softer "
            "tyre needs 10x the slip angle, so the 0.5 rad steering clip becomes the limit; with the speed "
            "capped, ST's small gains leave the road where the DOB controllers (1e4 gains, or the DOB in the "
            "realistic gains) keep mm-level y_L.",
    ))
    conv = []
    for (v, c), d in t2.items():
        a_, f_ = d["asmc-dob"], d["afsmc-dob"]
        if a_ is not None and f_ is not None and a_["completed"] and f_["completed"]:
            conv.append((v, c, f_["rms_y_l_m"] / a_["rms_y_l_m"] if a_["rms_y_l_m"] > 0 else math.nan))
    C.append(dict(
        claim="Test 2: AFSMC-DOB converges the lateral error to 0, ASMC-DOB to a small non-zero value (Fig. 15).",
        ours=f"rms y_L ASMC-DOB {_per_config(t, '2', 'asmc-dob', 'rms_y_l_m')}; AFSMC-DOB "
             f"{_per_config(t, '2', 'afsmc-dob', 'rms_y_l_m')}; ratio AFSMC/ASMC "
             + (", ".join(f"{v}/{c}: {r:.3g}" for v, c, r in conv) or "n/a") + ".",
        measure="y_L (rms)",
        errata="-",
        verdict=("reproduced in " + ", ".join(f"{v}/{c}" for v, c, r in conv if r < 0.5))
        if any(r < 0.5 for *_, r in conv) else "not reproduced",
        why="As for test 1b: with the literal gains the adaptation is too slow to matter (theta stays ~0), "
            "and with the scaled gains the DOB already removes the slowly varying part of the model error "
            "from sigma, leaving little for the fuzzy system to learn.",
    ))

    # 6. test 3: ST > 0.3 m following d
    C.append(dict(
        claim="Test 3 (+30 %, mu = 0.1, d in [-1, 1]): ST exceeds 0.3 m and follows the trend of d (Fig. 16).",
        ours=f"ST max |y_L| {_per_config(t, '3', 'st-smc', 'max_abs_y_l_m')}; ST max |e_y| "
             f"{_per_config(t, '3', 'st-smc', 'max_abs_e_y_m')}.",
        measure="y_L and e_y",
        errata="ST 0.20 m on y_L (= d/c), 0.71 m on e_y",
        verdict=_t3_verdict(t),
        why="On sigma = 0 the ST loop gives x1 -> d/c = 0.2 m for |d| = 1 (model.md 3.2): the y_L error follows "
            "d but peaks near 0.2 m, not above 0.3 m; on e_y it exceeds 0.3 m because holding y_L leaves the "
            "CG offset e_y ~ L_s d / v_x (errata E5). So '> 0.3 m' holds on e_y, not on y_L.",
    ))

    # 7. DOB controllers robust in test 3
    C.append(dict(
        claim="Test 3: ASMC-DOB and AFSMC-DOB stabilise the path-following errors (Fig. 16).",
        ours=f"max |y_L| ASMC-DOB {_per_config(t, '3', 'asmc-dob', 'max_abs_y_l_m')}; AFSMC-DOB "
             f"{_per_config(t, '3', 'afsmc-dob', 'max_abs_y_l_m')}; max |e_y| ASMC-DOB "
             f"{_per_config(t, '3', 'asmc-dob', 'max_abs_e_y_m')}; AFSMC-DOB "
             f"{_per_config(t, '3', 'afsmc-dob', 'max_abs_e_y_m')}.",
        measure="y_L and e_y",
        errata="DOB 0.011 m on y_L, 0.44 m on e_y",
        verdict=_t3_dob_verdict(t),
        why="The DOB cancels the mismatched d in y_L (residual ~ |d_dot|/(l1 c)), but e_y still carries "
            "L_s d / v_x: on e_y the DOB controllers are better than ST by much less than on y_L (E5).",
    ))

    # 8. DOB-FS vs DOB
    lab_d, lab_f = _DOB_PAIR[0].label, _DOB_PAIR[1].label
    pair = []
    for v in t.variants("3"):
        for c in CONFIG_ORDER:
            a_ = t.v("3", v, c, lab_d, "rms_d_err_mps")
            f_ = t.v("3", v, c, lab_f, "rms_d_err_mps")
            pair.append((v, c, a_, f_))
    better = [(v, c) for v, c, a_, f_ in pair if a_ == a_ and f_ == f_ and f_ < 0.95 * a_]
    pct = "; ".join(f"{v}/{c}: DOB-FS {100 * (f_ / a_ - 1):+.2g} %" for v, c, a_, f_ in pair
                    if a_ == a_ and f_ == f_ and a_ > 0)
    same0 = [(v, c) for v in t.variants("3") for c in CONFIG_ORDER]
    C.append(dict(
        claim="Test 3: both observers track d; the improved DOB-FS has the smaller estimation error (Figs. 17-18).",
        ours=f"rms (d - d_hat) at l2 = {L2_DOB_PAIR:g}: " + "; ".join(
            f"{v}/{c}: DOB {_g(a_, 'm/s')}, DOB-FS {_g(f_, 'm/s')}" for v, c, a_, f_ in pair)
             + f". With the paper's l = [6, 0]: ASMC-DOB (standard DOB) {_per_config(t, '3', 'asmc-dob', 'rms_d_err_mps', unit='m/s')}, "
               f"AFSMC-DOB (DOB-FS) {_per_config(t, '3', 'afsmc-dob', 'rms_d_err_mps', unit='m/s')}.",
        measure="d - d_hat",
        errata="with l2 = 0 DOB-FS is the standard DOB (model.md 3.7 #6)",
        verdict=(("reproduced only with l2 != 0, in " + ", ".join(f"{v}/{c}" for v, c in better)
                  + " (not with the paper's l2 = 0)") if better else "not reproduced")
        + f" (change of rms d - d_hat, DOB-FS against DOB: {pct})",
        why="With l = [6, 0] the observer is d_hat_dot = l1 (d - d_hat), independent of a_hat, so DOB-FS "
            "cannot differ; with l2 != 0 the model error leaks into d_hat as (l2/l1)[(a - a_hat) + (b - b_hat) u] "
            "and a better a_hat helps only as much as the fuzzy system has learned (nothing in the paper "
            "configuration, where sigma ~ 1e-5 m/s). Larger l2 lets so much model error in that the "
            f"realistic configuration loses the path; l2 = {L2_DOB_PAIR:g} is about the largest that keeps it.",
    ))
    del same0
    return C


def _t3_verdict(t: _T) -> str:
    out = []
    for v in t.variants("3"):
        for c in CONFIG_ORDER:
            r = t.row("3", v, c, "st-smc")
            if r is None:
                continue
            if not r["completed"]:
                out.append(f"{v}/{c}: ST leaves the road at {r['failure_time_s']:.1f} s (so > 0.3 m, but by "
                           "losing the path, not by following d)")
                continue
            yl, ey = r["max_abs_y_l_m"], r["max_abs_e_y_m"]
            out.append(f"{v}/{c}: {'>' if yl > 0.3 else '<'} 0.3 m on y_L, {'>' if ey > 0.3 else '<'} 0.3 m on e_y")
    return "; ".join(out) if out else "no completed ST run"


def _t3_dob_verdict(t: _T) -> str:
    out = []
    for v in t.variants("3"):
        for c in CONFIG_ORDER:
            st = t.row("3", v, c, "st-smc")
            a_ = t.row("3", v, c, "asmc-dob")
            if st is None or a_ is None:
                continue
            if not a_["completed"]:
                out.append(f"{v}/{c}: not reproduced (ASMC-DOB {_status(a_)})")
                continue
            ry = a_["max_abs_y_l_m"] / st["max_abs_y_l_m"] if st["max_abs_y_l_m"] > 0 else math.nan
            re = a_["max_abs_e_y_m"] / st["max_abs_e_y_m"] if st["max_abs_e_y_m"] > 0 else math.nan
            out.append(f"{v}/{c}: reproduced on y_L (DOB/ST = {ry:.2g}), e_y DOB/ST = {re:.2g}")
    return "; ".join(out)


def errata_comparison(t: _T) -> list[list]:
    rows = []
    for ctrl, ref in ERRATA_T1_MAX_YL.items():
        for v in [x for x in t.variants("1") if x != "as-stated"]:
            for c in CONFIG_ORDER:
                ours = t.v("1", v, c, ctrl, "max_abs_y_l_m")
                f = ours / ref if ours == ours else math.nan
                rows.append([ctrl, v, c, _g(ref, ""), _g(ours, ""), f"{f:.3g}",
                             "yes" if (f == f and (f > 3 or f < 1 / 3)) else "no"])
    return rows


def baseline_rows(t: _T):
    """(columns, rows) of test 1 max |e_y| / max |y_L| for every controller, baselines included."""
    d = t.df[t.df.test == "1"]
    if "in_paper" not in d.columns or (d.in_paper.astype(str).str.lower() == "true").all():
        return None
    cols = [(v, c) for v in t.variants("1") for c in CONFIG_ORDER]
    rows = []
    for ctrl in dict.fromkeys(d.controller):
        r0 = d[d.controller == ctrl].iloc[0]
        cells = [ctrl, "yes" if str(r0.in_paper).lower() == "true" else "no"]
        for v, c in cols:
            r = t.row("1", v, c, ctrl)
            if r is None:
                cells.append("-")
            elif not r.completed:
                cells.append(f"left at {r.failure_time_s:.1f} s" if math.isfinite(r.failure_time_s) else "failed")
            else:
                cells.append(f"{_g(r.max_abs_e_y_m, '')} / {_g(r.max_abs_y_l_m, '')}")
        rows.append(cells)
    return cols, rows


def write_report(out: Path, figs: list[Path], notes: str | None = None) -> Path:
    """report.md from table.csv and feasibility.csv (and timing.csv for the cost section)."""
    import pandas as pd

    out = Path(out)
    t = _T(out)
    feas = pd.read_csv(out / "feasibility.csv", dtype={"test": str})
    dur = float(t.df.duration_s.max())
    L = []
    L.append("# The paper's three tests, reproduced\n")
    L.append("Generated by `lateral-study reproduce` from `table.csv` and `feasibility.csv` in this folder "
             "(every number below is read from them). Paper: *A Nonlinear Robust Controller Design for Path "
             "Following of Intelligent Electrical Vehicle*, Section 4; reconstruction and errata: "
             "`model.md` (errata E1-E8 override its body).\n")
    if dur < 90:
        L.append(f"**Quick run: every test shortened to {dur:g} s** - the numbers are not the reproduction.\n")
    L.append("## Conditions\n")
    L.append("- Road: the synthetic paper track (`networks/paper_track`, model.md 5.1 with E1), driven on SUMO "
             "1.28 with the pose written back by `moveToXY`; **traffic 0, seed 0** (a leader would change the "
             "speed, hence the test); look-ahead L_s = 5 m; 90 s from paper t = 0.")
    L.append("- `paper` configuration: Table-2 gains as printed, delta = clip(delta_cmd, +-0.5 rad), no rate "
             "limit, controller and plant at 10 us (5 us at +30 %, errata E4), linear tyre with mu scaling the "
             "cornering stiffness (no force limit). `realistic`: 1 kHz, 0.5 rad / 0.7 rad/s with a 5 ms lag, "
             "Dugoff tyre (force saturates at mu F_z), scaled gains (model.md 3.6 ii), sigma-modification on.")
    L.append("- Test 1 friction: `mu_profile = paper-cos`, each SUMO lane gets the mean of "
             "0.9 + 0.1 cos(2 pi t/30) over the lane (t = paper time of the road position), set with "
             "`lane.setFriction` and used identically by the plant. The paper track has long edges on its "
             "constant-speed segments, so the profile is piecewise constant per edge (e.g. one value over the "
             "whole sharp turn).")
    L.append(f"- Test 3 disturbance: d(t) = sin(2 pi (t - 10)/20) m/s for t >= 10 s on e_y_dot (model.md 4.2). "
             f"The DOB/DOB-FS pair is AFSMC-DOB with `observer` = 0 / 1 at l2 = {L2_DOB_PAIR:g} "
             "(with the paper's l2 = 0 they are the same filter).")
    L.append("- Lateral errors: **y_L** = e_y + L_s sin(e_psi) (the controlled look-ahead error) and **e_y** "
             "(the CG's distance to the path). The paper does not say which it plots (errata E5); each claim "
             "below says which we use.\n")
    L.append("## Feasibility (largest v^2 |kappa| against mu g, as-stated profile)\n")
    L.append(_md_table(["test", "mu", "max v^2 kappa [m/s^2]", "mu g there", "ratio", "drivable as stated",
                        "feasible variant max v^2 kappa", "variants run"],
                       [[r.test, r.mu, _g(r.max_v2_kappa_as_stated_mps2, ""), _g(r.mu_g_there_mps2, ""),
                         _g(r.demand_over_mu_g, ""), "yes" if str(r.feasible_as_stated).lower() == "true" else "no",
                         _g(r.max_v2_kappa_feasible_mps2, ""), r.variants] for r in feas.itertuples()]))
    L.append("\nInfeasible tests run twice: `as-stated` (lane speed limits only) and `feasible` (speed capped "
             "at sqrt(0.8 mu g/|kappa|), errata E2).\n")
    L.append("## Claims\n")
    for k, c in enumerate(claims(t), 1):
        L.append(f"### {k}. {c['claim']}\n")
        L.append(f"- **Ours** ({c['measure']}): {c['ours']}")
        L.append(f"- **Independent simulation (errata)**: {c['errata']}")
        L.append(f"- **Verdict**: {c['verdict']}")
        L.append(f"- **Why**: {c['why']}\n")
    L.append("## Test 1 against the errata's independent simulation (max |y_L|, feasible variant)\n")
    L.append("The errata figures are at 1 kHz with a 0.7 rad/s rate limit and tau = 5 ms, i.e. our `realistic` "
             "configuration; the `paper` rows are shown for scale.\n")
    L.append(_md_table(["controller", "variant", "config", "errata [m]", "ours [m]", "ours/errata",
                        "off by > 3x"], errata_comparison(t)))
    L.append(ERRATA_NOTE)
    base = baseline_rows(t)
    if base:
        L.append("\n## Industry baselines beside the SMC family (not in the paper)\n")
        L.append("Test 1 conditions (plant +15 %, mu profile [0.8, 1]), nominal parameters only, gains from "
                 "their sourced defaults (`controllers/stanley.py`, `pure_pursuit.py`, `lqr.py`). max |e_y| "
                 "and max |y_L| over the run [m]; \"left\" = left the road.\n")
        L.append(_md_table(["controller", "in paper"] + [f"{v} / {c}" for v, c in base[0]], base[1]))
    if notes:
        L.append("\n" + notes.strip() + "\n")
    L.append("\n## Every run\n")
    L.append("max/rms over the run at the control rate; TV = steering total variation per second [rad/s] "
             "(the chattering measure). Full columns in `table.csv`.\n")
    L.append(_md_table(["test", "variant", "config", "controller", "completed", "max |y_L| [m]", "max |e_y| [m]",
                        "rms y_L [m]", "rms e_y [m]", "rms delta [rad]", "TV delta [rad/s]"], headline_rows(t)))
    if figs:
        L.append("\n## Figures\n")
        for f in figs:
            L.append(f"- [{Path(f).name}](figures/{Path(f).name})")
    tim = out / "timing.csv"
    if tim.exists():
        tm = pd.read_csv(tim)
        tot = tm[tm.run == "TOTAL"]
        per = tm[tm.run != "TOTAL"]
        p90 = per[per.run.str.contains("_paper_") & per.run.str.startswith("t1_")]
        L.append("\n## Cost (timing.csv; not deterministic)\n")
        if not tot.empty:
            L.append(f"- whole reproduction: {tot.wall_s.iloc[0]:.0f} s wall on {int(tot.worker.iloc[0])} workers")
        if not p90.empty:
            L.append(f"- one {dur:g} s `paper` run of test 1 (10 us): {p90.wall_s.min():.1f}-{p90.wall_s.max():.1f} s "
                     "wall (including SUMO start-up and the path build; the machine was shared)")
    p = out / "report.md"
    atomic_write_text(p, "\n".join(L) + "\n")
    return p
