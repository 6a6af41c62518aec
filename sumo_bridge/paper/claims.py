"""The paper's claims, one function each: (statement, figure, our number on y_L and on e_y, verdict, reason).

Every number comes from the reproduction's ``table.csv`` (:class:`Table`), its ``sensitivity.csv`` or the
fair comparison's tables; a verdict is computed from them, never written by hand. Cells show the two
configurations as ``p`` (paper: Table-2 gains, 10 us, linear mu C tyre) and ``r`` (realistic: 1 kHz,
rate-limited actuator, Dugoff tyre), on the ``feasible`` variant unless a claim says otherwise (every test
is infeasible as stated; as stated, every controller leaves the road wherever mu g is exceeded).
"""

from __future__ import annotations

import math
from pathlib import Path


from controllers.blocks import input_gain_b1
from vehiclemodel.params import VehicleParams

from .specs import _DOB_PAIR, CONFIG_ORDER

V = "feasible"
SHORT = {"paper": "p", "realistic": "r"}
GAINS_OF = {"paper": "Table-2 gains", "realistic": "scaled gains"}

# the paper's sentences, verbatim (Section 4; "[...]" marks a cut)
Q_SIGN_STEERING = ("It can be observed that the steering angle is not kept within a reasonable range where it provides "
                   "a lot of chattering, and has not a similar varying trend compared with the curvature of the road of "
                   "the reference path (see Fig. 3).")
Q_TURN = ("In the rapid variations of parameters i.e. in the sharp turn ($t \\in [52, 58]$), the SMC Super-twisting "
          "causing a big peak and the lateral error reach about 2×10^{-3} m, however, the AFSMC-DOB and ASMC-DOB showed "
          "great robustness.")
Q_RANKING = ("The results of the two tests demonstrated that the AFSMC-DOB outperforms the SMC Super-Twisting and "
             "ASMC-DOB controllers.")


class Table:
    """Look-ups into ``table.csv`` (and ``sensitivity.csv`` when present)."""

    def __init__(self, out: Path):
        import pandas as pd

        self.df = pd.read_csv(out / "table.csv", dtype={"test": str}, keep_default_na=False, na_values=["nan"])
        self.df["completed"] = self.df["completed"].astype(str).str.lower() == "true"
        p = out / "sensitivity.csv"
        self.sens = pd.read_csv(p, keep_default_na=False, na_values=["nan"]) if p.exists() else None
        self.quick = float(self.df.duration_s.max()) < 90

    def row(self, test, variant, config, ctrl):
        d = self.df
        m = d[(d.test == test) & (d.variant == variant) & (d.config == config) & (d.controller == ctrl)]
        return None if m.empty else m.iloc[0]

    def v(self, test, config, ctrl, col, variant=V) -> float:
        r = self.row(test, variant, config, ctrl)
        return math.nan if r is None else float(r[col])

    def variants(self, test):
        return list(dict.fromkeys(self.df[self.df.test == test].variant))


def g(v, unit="") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:.3g}" + (f" {unit}" if unit else "")


def cell(t: Table, test, ctrl, col, variant=V, unit="m", fail=True) -> str:
    """``p: x; r: y`` for both configurations, with a failure mark."""
    parts = []
    for c in CONFIG_ORDER:
        r = t.row(test, variant, c, ctrl)
        if r is None:
            continue
        note = "" if (r["completed"] or not fail) else f" (left at {r['failure_time_s']:.1f} s)"
        parts.append(f"{SHORT[c]}: {g(float(r[col]), unit)}{note}")
    return "; ".join(parts) or "n/a"


def b1_nominal(ls_m: float = 5.0) -> float:
    v = VehicleParams()
    return float(input_gain_b1(v.mass_kg, v.yaw_inertia_kgm2, v.lf_m, v.cf_n_per_rad, ls_m))


def _done(t, test, ctrl, config, variant=V) -> bool:
    r = t.row(test, variant, config, ctrl)
    return bool(r is not None and r["completed"])


# ------------------------------------------------------------------------------------------- test 1
def _reproduced_in(where, what: str = "reproduced in") -> str:
    """The verdict of a claim that holds in some configurations (or variants) ``where``: ``what`` and
    their names, or ``not reproduced`` for none."""
    return f"{what} {', '.join(where)}" if where else "not reproduced"


def c_sign_chatter(t: Table) -> dict:
    two_k_b1 = 2 * 3.0 / b1_nominal()
    ok = []
    for c in CONFIG_ORDER:
        dt = t.v("1", c, "smc", "dt_control_s")
        rev, p2p = t.v("1", c, "smc", "cmd_reversals_per_s"), t.v("1", c, "smc", "mean_cmd_p2p_rad")
        sat_p2p = t.v("1", c, "smc-sat", "mean_cmd_p2p_rad")
        ok.append(rev > 0.02 / dt and p2p > 10 * sat_p2p)
    return dict(claim="Conventional SMC with sign: heavy chattering of the steering", fig="5", sec="4.1",
                quote=Q_SIGN_STEERING,
                y_l=f"command reversals {cell(t, '1', 'smc', 'cmd_reversals_per_s', unit='/s', fail=False)}",
                e_y=f"command peak-to-peak per SUMO step {cell(t, '1', 'smc', 'mean_cmd_p2p_rad', unit='rad', fail=False)} "
                    f"(smc-sat {cell(t, '1', 'smc-sat', 'mean_cmd_p2p_rad', unit='rad', fail=False)})",
                verdict="reproduced" if all(ok) else "not reproduced",
                why=f"At a fixed step the sign law switches about every control period by up to 2k/b1 = "
                    f"{two_k_b1:.4f} rad (chattering.png: the limit cycle at its true frequency); with sat it does not.")


def c_sign_range(t: Table) -> dict:
    mx = [t.v("1", c, "smc", "max_abs_delta_rad") for c in CONFIG_ORDER]
    ff = [t.v("1", c, "smc-sat", "max_abs_delta_rad") for c in CONFIG_ORDER]
    inside = all(a == a and a < 0.5 and (b != b or a < 1.5 * b) for a, b in zip(mx, ff))
    return dict(claim="Conventional SMC with sign: the steering is not kept within a reasonable range", fig="5",
                sec="4.1", quote=Q_SIGN_STEERING,
                y_l=f"max |delta| {cell(t, '1', 'smc', 'max_abs_delta_rad', unit='rad', fail=False)}",
                e_y=f"smc-sat: {cell(t, '1', 'smc-sat', 'max_abs_delta_rad', unit='rad', fail=False)}",
                verdict="not reproduced" if inside else "reproduced",
                why="The chattering is +-k/b1 = +-6 mrad about the steering the road needs: the largest angle is "
                    "that of the sharp turn, as for the smooth law, and far inside the 0.5 rad limit; the steering "
                    "stays in a reasonable range (within 1.5x the smooth law's largest angle)." if inside else
                    "The sign law's largest angle exceeds the 0.5 rad limit or 1.5x the smooth law's.")


def c_sign_grows(t: Table) -> dict:
    pairs = [(c, t.v("1", c, "smc", "max_abs_y_l_early_m"), t.v("1", c, "smc", "max_abs_y_l_late_m"))
             for c in CONFIG_ORDER]
    grows = [c for c, a, b in pairs if a == a and b == b and b > 3 * a]
    return dict(claim="Conventional SMC with sign: the lateral error grows over time", fig="6", sec="4.1",
                quote="Fig. 6 shows that the lateral error increases over time.",
                y_l="max |y_L| over paper t 0-30 s / 65-90 s: " + "; ".join(
                    f"{SHORT[c]}: {g(a)} / {g(b)}" for c, a, b in pairs),
                e_y=f"max |e_y| {cell(t, '1', 'smc', 'max_abs_e_y_m')}",
                verdict=_reproduced_in(grows),
                why=("The error at the end is more than three times that at the start in " + ", ".join(grows)
                     + ", on roads of similar curvature.") if grows else
                    "With a fixed step the chattering is bounded and the sliding surface holds: the error follows "
                    "the road (largest in the sharp turn at 52-58 s and its recovery), it does not grow with time.")


def c_sign_stops(t: Table) -> dict:
    ends = [t.v("1", c, "smc", "t_end_s") for c in CONFIG_ORDER]
    return dict(claim="Conventional SMC with sign: the simulation stops after 21 s", fig="6", sec="4.1",
                quote="It is noted that the conventional SMC did not complete the simulation and it stops after 21s, "
                      "due to its low performances against the uncertainties, however, the simulation must finish "
                      "at the 90s as shown in the Fig. 7.",
                y_l=f"runs end at {', '.join(g(e, 's') for e in ends)}", e_y="-",
                verdict="not reproduced" if all(e > 25 for e in ends if e == e) else "reproduced",
                why="A fixed-step integration runs to 90 s; the '21 s' is most likely the paper's variable-step "
                    "solver failing on the chattering (docs/model.md 5.3), not a physical event.")


def c_sat_speed(t: Table) -> dict:
    lo = [t.v("1", c, "smc-sat", "max_abs_y_l_50kmh_m") for c in CONFIG_ORDER]
    hi = [t.v("1", c, "smc-sat", "max_abs_y_l_155kmh_m") for c in CONFIG_ORDER]
    grows = any(b > 3 * a for a, b in zip(lo, hi) if a == a and b == b)
    big = max(t.v("1", c, "smc-sat", "max_abs_e_y_m") for c in CONFIG_ORDER)
    return dict(claim="SMC with sat: near zero at medium speed, grows with speed to about 1.4 m", fig="7", sec="4.1",
                quote="One can see that the lateral error given by the conventional SMC is improved compared to the "
                      "Fig. 6, but it converged to zero when the vehicle runs at middle speed, and since the vehicle "
                      "begins to increase the speed the lateral error also increases and reaches about 1.4 m, causing "
                      "a great danger to the vehicle stability.",
                y_l="max |y_L| at 50 / 155 km/h: " + "; ".join(f"{SHORT[c]}: {g(a)} / {g(b)}"
                                                            for c, a, b in zip(CONFIG_ORDER, lo, hi)),
                e_y=f"max |e_y| {cell(t, '1', 'smc-sat', 'max_abs_e_y_m')}",
                verdict=("reproduced" if grows and big > 0.5 else "growth with speed reproduced, 1.4 m not"
                         if grows else "not reproduced"),
                why="The boundary layer keeps sigma small at every speed; where the error reaches decimetres "
                    "(realistic) it is the sharp turn at 50 km/h driven at 80 % of mu g on the Dugoff tyre, not speed.")


def c_st_peak(t: Table) -> dict:
    vals = [t.v("1", c, "st-smc", "max_abs_y_l_turn_m") for c in CONFIG_ORDER]
    close = [c for c, v in zip(CONFIG_ORDER, vals) if v == v and 2e-3 / 3 <= v <= 6e-3]
    return dict(claim="Super-twisting: a peak of about 2e-3 m in the sharp turn (t in [52, 58] s)", fig="8", sec="4.1",
                quote=Q_TURN,
                y_l=f"max |y_L| in the turn {cell(t, '1', 'st-smc', 'max_abs_y_l_turn_m')}",
                e_y=f"max |e_y| in the turn {cell(t, '1', 'st-smc', 'max_abs_e_y_turn_m')}",
                verdict=_reproduced_in(close, "magnitude reproduced in"),
                why="Idealised (p) the turn costs ST microns; realistic, the Dugoff tyre at 80 % of mu g "
                    "leaves ST's small gains decimetres. The e_y peak is the CG offset L_s beta of any law holding y_L (E5).")


def c_dob_turn(t: Table) -> dict:
    ok = []
    for c in CONFIG_ORDER:
        st = t.v("1", c, "st-smc", "max_abs_y_l_turn_m")
        ok.append(all(t.v("1", c, k, "max_abs_y_l_turn_m") <= st for k in ("asmc-dob", "afsmc-dob")))
    return dict(claim="ASMC-DOB and AFSMC-DOB: great robustness in the sharp turn", fig="8", sec="4.1", quote=Q_TURN,
                y_l=f"max |y_L| in the turn: ASMC-DOB {cell(t, '1', 'asmc-dob', 'max_abs_y_l_turn_m')}; "
                    f"AFSMC-DOB {cell(t, '1', 'afsmc-dob', 'max_abs_y_l_turn_m')}",
                e_y=f"AFSMC-DOB {cell(t, '1', 'afsmc-dob', 'max_abs_e_y_turn_m')}",
                verdict=("reproduced with the paper's gains (p) and the scaled gains (r)" if all(ok) else
                         "reproduced in " + ", ".join(f"{SHORT[c]} ({GAINS_OF[c]})" for c, o in zip(CONFIG_ORDER, ok)
                                                      if o) if any(ok) else "not reproduced"),
                why="With their larger switching gains (1e4 in p, 15 in r against ST's 2 and 8) they hold y_L to "
                    "microns / millimetres; at equal effort the ranking is the fair comparison's (claim 21).")


def c_follow_kappa(t: Table) -> dict:
    laws = ("st-smc", "asmc-dob", "afsmc-dob")
    cor = {(k, c): t.v("1", c, k, "corr_delta_kappa") for k in laws for c in CONFIG_ORDER}
    ok = all(v == v and v > 0.9 for v in cor.values())
    return dict(claim="ST, ASMC-DOB, AFSMC-DOB: reasonable steering that follows the curvature", fig="9-10", sec="4.1",
                quote="The steering angles is shown in Fig. 9 and Fig.10 one can see that the steering angles provided "
                      "by the three controllers: Super-twisting, ASMC-DOB and AFSMC-DOB are controlled in reasonable "
                      "region where they have an analogous variation trend compared to the curvature of the reference "
                      "path.",
                y_l="corr(delta, kappa): " + "; ".join(f"{k} {SHORT[c]} {cor[(k, c)]:.3f}" for k in laws
                                                       for c in CONFIG_ORDER),
                e_y=f"max |delta| AFSMC-DOB {cell(t, '1', 'afsmc-dob', 'max_abs_delta_rad', unit='rad', fail=False)}",
                verdict="reproduced" if ok else "not reproduced",
                why="Each law's steering is the road's feed-forward plus a small correction (steering_1_*.png: the "
                    "dotted feed-forward kappa (L + K_v v^2) under every curve).")


def c_trajectories(t: Table) -> dict:
    laws = ("smc", "smc-sat", "st-smc", "asmc-dob", "afsmc-dob")
    worst = {c: max(t.v("1", c, k, "max_abs_e_y_m") for k in laws) for c in CONFIG_ORDER}
    ok = all(v < 0.5 for v in worst.values())
    return dict(claim="Test 1 trajectories follow the reference", fig="11", sec="4.1",
                quote="It is found that the three controllers Super-twisting, ASMC-DOB and AFSMC-DOB controllers can "
                      "effectively increase the accuracy of path tracking compared to the conventional SMC and this is "
                      "very clear in sharp turns.",
                y_l="-", e_y="largest max |e_y| of the paper's laws: " + "; ".join(
                    f"{SHORT[c]}: {g(v, 'm')}" for c, v in worst.items()),
                verdict="reproduced" if ok else "reproduced in p only" if worst["paper"] < 0.5 else "not reproduced",
                why="Within 0.5 m of the lane centre (half a lane is 1.75 m) the driven paths lie on the reference "
                    "at the scale of Fig. 11 (map_1_*.png); the realistic sat/ST runs lose about a metre in the sharp turn.")


def _afsmc_over_asmc(t: Table, test: str, below: float, claim: str, fig: str, why: str, sec: str = "",
                     quote: str = "") -> dict:
    """A claim that AFSMC-DOB's rms y_L is well below ASMC-DOB's in ``test``: reproduced in the configurations
    where their ratio is under ``below``."""
    rat = {c: t.v(test, c, "afsmc-dob", "rms_y_l_m") / t.v(test, c, "asmc-dob", "rms_y_l_m") for c in CONFIG_ORDER}
    sig = [c for c, r in rat.items() if r == r and r < below]
    return dict(claim=claim, fig=fig, sec=sec, quote=quote,
                y_l=f"rms y_L ASMC {cell(t, test, 'asmc-dob', 'rms_y_l_m')}; AFSMC {cell(t, test, 'afsmc-dob', 'rms_y_l_m')}",
                e_y="ratio AFSMC/ASMC: " + "; ".join(f"{SHORT[c]}: {r:.3g}" for c, r in rat.items()),
                verdict=_reproduced_in(sig), why=why)


def c_1b(t: Table) -> dict:
    return _afsmc_over_asmc(
        t, "1b", 0.7, "Test 1b (mu = 0.4): AFSMC-DOB 'significantly' smaller error than ASMC-DOB", "12",
        "With k1 = 1e4 sigma stays near 1e-5 m/s and the adaptation (theta_dot ~ sigma xi / gamma1) does "
        "nothing; with the scaled gains the sigma-modified fuzzy term learns little beyond the reaching law.",
        sec="4.1", quote="As observed in Fig. 12, the AFSMC-DOB significantly reduces the lateral error compared to "
                         "ASMC-DOB, greatly enhancing vehicle stability and safety.")


# ------------------------------------------------------------------------------------------- tests 2, 3
def c_2_st(t: Table) -> dict:
    ok = []
    for c in CONFIG_ORDER:
        st, dob = t.row("2", V, c, "st-smc"), t.v("2", c, "afsmc-dob", "max_abs_y_l_m")
        ok.append(st is not None and (not st["completed"] or st["max_abs_y_l_m"] > 3 * dob))
    return dict(claim="Test 2 (+30 %, mu = 0.1): ST clearly larger error, sensitive to speed and curvature", fig="13-15",
                sec="4.2", quote="It is showed that the SMC Super-twisting is more sensitive to the uncertainties and the "
                                 "variation of parameters (Curvature and Speed) compared to the ASMC-DOB and the "
                                 "AFSMC-DOB.",
                y_l=f"max |y_L| ST {cell(t, '2', 'st-smc', 'max_abs_y_l_m')}; AFSMC {cell(t, '2', 'afsmc-dob', 'max_abs_y_l_m')}",
                e_y=f"max |e_y| ST {cell(t, '2', 'st-smc', 'max_abs_e_y_m')}",
                verdict="reproduced" if all(ok) else _reproduced_in([c for c, o in zip(CONFIG_ORDER, ok) if o]),
                why="mu = 0.1 allows 0.98 m/s^2; on the speed-capped road ST's small gains cannot absorb the model "
                    "error of the saturating (r) or ten-times-softer (p) tyre, the DOB laws' large gains can.")


def c_2_converge(t: Table) -> dict:
    return _afsmc_over_asmc(
        t, "2", 0.5, "Test 2: AFSMC-DOB converges to 0, ASMC-DOB to a small non-zero value", "15",
        "The two laws differ only by the fuzzy term, which the large switching gain leaves nothing to learn (as "
        "in test 1b).", sec="4.2", quote="Moreover, it converges the lateral error to zero, but with the ASMC-DOB, "
                                         "the error converges to small value but non-zero.")


def c_st_rises(t: Table) -> dict:
    pairs = {c: (t.v("1", c, "st-smc", "max_abs_y_l_m"), t.row("2", V, c, "st-smc")) for c in CONFIG_ORDER}
    ok = [c for c, (a, r) in pairs.items() if r is not None and (not r["completed"] or r["max_abs_y_l_m"] > a)]
    return dict(claim="ST's error rises from test 1 to test 2", fig="8, 14", sec="4.2",
                quote="It is noted that the lateral errors provided by the SMC Super-twisting are very increased "
                      "compared with the first test.",
                y_l="ST max |y_L| test 1 / test 2: " + "; ".join(
                    f"{SHORT[c]}: {g(a)} / {g(float(r['max_abs_y_l_m']) if r is not None else math.nan)}"
                    + ("" if r is None or r["completed"] else " (left the road)") for c, (a, r) in pairs.items()),
                e_y=f"test 2 max |e_y| {cell(t, '2', 'st-smc', 'max_abs_e_y_m')}",
                verdict=_reproduced_in(ok),
                why="Test 2 doubles the plant error and cuts friction to 0.1: ST's fixed small gains see a larger "
                    "uncertainty.")


def c_afsmc_scales(t: Table) -> dict:
    out, ok = [], []
    for c in CONFIG_ORDER:
        a = [t.v(x, c, "afsmc-dob", "max_abs_y_l_m") for x in ("1", "2", "3")]
        s = [t.v(x, c, "st-smc", "max_abs_y_l_m") for x in ("1", "2")]
        done = [_done(t, x, "afsmc-dob", c) for x in ("1", "2", "3")]
        out.append(f"{SHORT[c]}: " + " / ".join(g(v) for v in a) + ("" if all(done) else " (a run left the road)"))
        grow_a = a[1] / a[0] if a[0] > 0 else math.nan
        grow_s = s[1] / s[0] if s[0] > 0 else math.nan
        ok.append(all(done[:2]) and grow_a == grow_a and (grow_s != grow_s or grow_a < grow_s
                                                            or not _done(t, "2", "st-smc", c)))
    return dict(claim="AFSMC-DOB's robustness holds as the perturbation grows (tests 1 -> 2 -> 3)", fig="8, 15, 16",
                sec="4.2", quote="This indicates that the proposed controller adapts more effectively to uncertainties, "
                                 "with robustness that scales proportionally to the perturbations encountered.",
                y_l="AFSMC max |y_L| tests 1 / 2 / 3: " + "; ".join(out),
                e_y=f"test 3 max |e_y| {cell(t, '3', 'afsmc-dob', 'max_abs_e_y_m')}",
                verdict=_reproduced_in([c for c, o in zip(CONFIG_ORDER, ok) if o]),
                why="Its error grows less than ST's from test 1 to test 2 (or ST leaves the road); test 3's "
                    "disturbance on a mu = 0.1 road is beyond what friction allows in r (E10).")


def c_3_st(t: Table) -> dict:
    parts = []
    for c in CONFIG_ORDER:
        r = t.row("3", V, c, "st-smc")
        if r is None:
            continue
        end = "completed" if r["completed"] else f"leaves the road at {r['failure_time_s']:.1f} s"
        parts.append(f"{SHORT[c]}: from 10 s to {g(float(r['following_end_s']), 's')} corr(y_L, d) "
                     f"{g(float(r['corr_y_l_d']))} with max |y_L| {g(float(r['max_abs_y_l_following_m']))}; {end}")
    follows = [c for c in CONFIG_ORDER if t.v("3", c, "st-smc", "corr_y_l_d") > 0.5]
    above = [c for c in CONFIG_ORDER if t.v("3", c, "st-smc", "max_abs_e_y_m") > 0.3]
    return dict(claim="Test 3 (+30 %, mu = 0.1, d in [-1, 1]): ST exceeds 0.3 m and follows the trend of d", fig="16",
                sec="4.3", quote="However for the SMC Super-twisting case, the transient performances of lateral error "
                                 "responses are apparently unacceptable, and it has an analogous variation trend compared "
                                 "to the mismatched disturbance (see Fig. 17). In addition, it cannot converge the "
                                 "lateral error to 0 and exceeds 0.3 m, which means that the SMC Super-twisting cannot "
                                 "handle the mismatched disturbance.",
                y_l="; ".join(parts), e_y=f"max |e_y| {cell(t, '3', 'st-smc', 'max_abs_e_y_m')}",
                verdict=(f"follows d in {', '.join(follows) or 'neither'}; > 0.3 m on e_y in {', '.join(above) or 'neither'}"),
                why="On sigma = 0 ST's y_L tends to d/c = 0.2 m (it follows d, peaking near 0.2 m on y_L) while e_y "
                    "carries L_s d / v_x on top, so '> 0.3 m' holds on e_y; a run that leaves the road does so after "
                    "following d.")


def c_3_dob(t: Table) -> dict:
    ok = [c for c in CONFIG_ORDER if _done(t, "3", "asmc-dob", c) and _done(t, "3", "afsmc-dob", c)]
    return dict(claim="Test 3: ASMC-DOB and AFSMC-DOB stabilise the path-following errors", fig="16", sec="4.3",
                quote="From this figure, one can see that both controllers: ASMC-DOB and AFSMC-DOB can stabilize the "
                      "path following errors.",
                y_l=f"max |y_L| ASMC {cell(t, '3', 'asmc-dob', 'max_abs_y_l_m')}; AFSMC {cell(t, '3', 'afsmc-dob', 'max_abs_y_l_m')}",
                e_y=f"max |e_y| AFSMC {cell(t, '3', 'afsmc-dob', 'max_abs_e_y_m')}",
                verdict=_reproduced_in(ok),
                why="Here the DOB has a mismatched d to see: it cancels it in y_L (residual ~ |d_dot|/(l1 c)). In r the "
                    "disturbance needs friction a mu = 0.1 Dugoff road does not have (E10).")


def c_observers_track(t: Table) -> dict:
    paper_laws = ("asmc-dob", "afsmc-dob")  # the standard DOB and the DOB-FS, with the paper's l = [6, 0]
    pair = tuple(e.label for e in _DOB_PAIR)
    rel = {(k, c): t.v("3", c, k, "rms_d_err_mps") / t.v("3", c, k, "rms_d_mps")
           for k in paper_laws + pair for c in CONFIG_ORDER}
    ok = all(rel[(k, c)] == rel[(k, c)] and rel[(k, c)] < 0.3 for k in paper_laws for c in CONFIG_ORDER)
    return dict(claim="Test 3: both observers (DOB, DOB-FS) track d", fig="17", sec="4.3",
                quote="From Fig. 17, it can be found that the both observers, i.e. the improved observer: DOB-FS and "
                      "the standard observer: DOB, can give an acceptable result.",
                y_l="rms(d - d_hat) / rms(d), paper's l = [6, 0]: " + "; ".join(
                    f"{k} {SHORT[c]} {g(rel[(k, c)])}" for k in paper_laws for c in CONFIG_ORDER),
                e_y=f"at l2 = {_DOB_PAIR[0].gains[0][1]:g}: " + "; ".join(
                    f"{k.split('/')[1].split(' ')[0]} {SHORT[c]} {g(rel[(k, c)])}" for k in pair for c in CONFIG_ORDER),
                verdict="reproduced" if ok else "not reproduced",
                why="With l2 = 0 the observer is d_hat_dot = l1 (d - d_hat), a 6 rad/s filter of d: it lags a 0.05 Hz "
                    "sine by about 3 degrees, whatever the rest of the law; l2 != 0 lets model error into d_hat "
                    "(runs that leave the road count up to there).")


def c_dobfs(t: Table) -> dict:
    a, b = _DOB_PAIR[0].label, _DOB_PAIR[1].label
    pct = {c: 100 * (t.v("3", c, b, "rms_d_err_mps") / t.v("3", c, a, "rms_d_err_mps") - 1) for c in CONFIG_ORDER}
    better = [c for c, p in pct.items() if p == p and p < -5]
    return dict(claim="Test 3: the improved DOB-FS has the smaller estimation error", fig="18", sec="4.3",
                quote="Fig. 18 demonstrates that the improved observer: DOB-FS, produces a smaller error compared to "
                      "the standard observer: DOB.",
                y_l=f"rms(d - d_hat) at l2 = {_DOB_PAIR[0].gains[0][1]:g}, DOB-FS against DOB: " + "; ".join(
                    f"{SHORT[c]}: {p:+.2g} %" for c, p in pct.items()),
                e_y="with the paper's l2 = 0 the two are one filter (docs/model.md 3.7 #6)",
                verdict=_reproduced_in(better, "reproduced only at l2 != 0, in"),
                why="With l2 = 0 a_hat cannot enter d_hat; at l2 != 0 the model error leaks in and a better a_hat helps "
                    "only as much as the fuzzy term has learned.")


def c_no_chatter(t: Table) -> dict:
    p2p = {c: t.v("1", c, "afsmc-dob", "mean_cmd_p2p_rad") for c in CONFIG_ORDER}
    smc = {c: t.v("1", c, "smc", "mean_cmd_p2p_rad") for c in CONFIG_ORDER}
    ok = all(p2p[c] < 0.1 * smc[c] for c in CONFIG_ORDER if smc[c] == smc[c])
    above = ""
    if t.sens is not None:
        s = t.sens[t.sens.sweep == "ts"]
        bad = s[s.loop_gain_e4 >= 2.0]
        if not bad.empty:
            first = bad.sort_values("dt_control_s").iloc[0]
            above = (f"; above the E4 bound (Ts = {first.dt_control_s:g} s) its command chatters "
                     f"{g(float(first.mean_cmd_p2p_rad), 'rad')} peak to peak per step (sensitivity)")
    return dict(claim="Table 3: AFSMC-DOB eliminates chattering", fig="Table 3", sec="4.3",
                quote="Proposed controller AFSCM-DOB [...] - eliminate the chattering",
                y_l="command peak-to-peak per step AFSMC / sign SMC: " + "; ".join(
                    f"{SHORT[c]}: {g(p2p[c])} / {g(smc[c])}" for c in CONFIG_ORDER),
                e_y=f"reversals AFSMC {cell(t, '1', 'afsmc-dob', 'cmd_reversals_per_s', unit='/s', fail=False)}",
                verdict=("reproduced below the discrete-time bound" if ok else "not reproduced") + above,
                why="tanh(alpha sigma) is a boundary layer, so the law is smooth as long as k1 alpha Ts b/b_hat < 2 "
                    "(E4, E13); the Table-2 gains meet that only below about 12 us.")


CLAIMS = (c_sign_chatter, c_sign_range, c_sign_grows, c_sign_stops, c_sat_speed, c_st_peak, c_dob_turn,
          c_follow_kappa, c_trajectories, c_1b, c_2_st, c_2_converge, c_st_rises, c_afsmc_scales, c_3_st,
          c_3_dob, c_observers_track, c_dobfs, c_no_chatter)


def ranking_paper_gains(t: Table) -> dict:
    """Section 4's headline under the paper's own gains: AFSMC-DOB against ST and ASMC-DOB, test by test."""
    wins, total, turn = 0, 0, []
    for test in ("1", "1b", "2", "3"):
        for c in CONFIG_ORDER:
            a = t.row(test, V, c, "afsmc-dob")
            if a is None:
                continue
            for other in ("st-smc", "asmc-dob"):
                o = t.row(test, V, c, other)
                if o is None:
                    continue
                total += 1
                better = (a["completed"] and not o["completed"]) or (
                    a["completed"] == o["completed"] and a["rms_y_l_m"] < 0.99 * o["rms_y_l_m"])
                wins += better
    for c in CONFIG_ORDER:
        turn.append(f"{SHORT[c]}: AFSMC {g(t.v('1', c, 'afsmc-dob', 'max_abs_y_l_turn_m'))}, ASMC "
                    f"{g(t.v('1', c, 'asmc-dob', 'max_abs_y_l_turn_m'))}, ST {g(t.v('1', c, 'st-smc', 'max_abs_y_l_turn_m'))}")
    return dict(claim="Section 4: the proposed law is more accurate than ST and ASMC-DOB, especially in sharp "
                      "turns (the paper's gains)", fig="8, 12-16", sec="4.2", quote=Q_RANKING,
                y_l=f"AFSMC-DOB better (rms y_L < 0.99x, or it completes and the other does not) in {wins} of {total} "
                    "comparisons (tests 1, 1b, 2, 3 x both configurations)",
                e_y="sharp-turn max |y_L| " + "; ".join(turn),
                verdict="reproduced against ST, not against ASMC-DOB" if 0 < wins < total else
                        ("reproduced" if wins == total else "not reproduced"),
                why="Against ST it is the gain budget (1e4 against 2 and 8); against ASMC-DOB the two are the same law "
                    "when the fuzzy term learns nothing (claims 10, 12).")


def ranking_equal_effort(fair: Path | None) -> dict | None:
    """The headline at matched test-set effort, from the fair comparison's ``verdicts.csv`` (None if absent):
    afsmc-dob against st-smc and asmc-dob on each effort axis, Holm-adjusted over that report's tests."""
    if fair is None or not (fair / "verdicts.csv").exists():
        return None
    import pandas as pd

    v = pd.read_csv(fair / "verdicts.csv", keep_default_na=False, na_values=["nan"])
    v = v[v.section == "matched"]
    cells, words = [], []
    for axis in dict.fromkeys(v.axis):
        for other in ("st-smc", "asmc-dob"):
            r = v[(v.axis == axis) & (((v.a == "afsmc-dob") & (v.b == other)) | ((v.a == other) & (v.b == "afsmc-dob")))]
            if r.empty:
                continue
            r = r.iloc[0]
            flip = r.a != "afsmc-dob"
            ratio, lo, hi = (float(r.ratio), float(r.ci_lo), float(r.ci_hi))
            if flip:
                ratio, lo, hi = 1 / ratio, 1 / hi, 1 / lo
            w = {"better": "worse", "worse": "better"}.get(r.verdict, r.verdict) if flip else r.verdict
            words.append((axis, other, w))
            cells.append(f"{axis}: vs {other} ratio {g(ratio)} [{g(lo)}, {g(hi)}], Holm p {g(float(r.p_holm))} ({w})")
    if not words:
        return None
    better = [f"{o} ({a})" for a, o, w in words if w == "better"]
    worse = [f"{o} ({a})" for a, o, w in words if w == "worse"]
    if better and len(better) == len(words):
        verdict = "survives"
    elif worse:
        verdict = "does not survive: reversed against " + ", ".join(worse)
    elif better:
        verdict = "holds against " + ", ".join(better) + " only"
    else:
        verdict = "not supported: not separable at matched effort"
    return dict(claim="Section 4's ranking at matched test-set effort (every law tuned with several seeds at several "
                      "budgets; pre-registered test set)", fig="-", sec="4.2", quote=Q_RANKING,
                y_l="; ".join(cells), e_y=f"see results/{fair.name}/report.md (axes: effort measure, sensor noise)",
                verdict=verdict,
                why="A law is better only where the Holm-adjusted p of the per-scenario log ratios is below 0.05, the "
                    "two-level bootstrap interval (scenarios and tunings) excludes 1, and every pair of tunings agrees.")


def claims_table(t: Table, fair: Path | None) -> list[dict]:
    rows = [f(t) for f in CLAIMS] + [ranking_paper_gains(t)]
    eq = ranking_equal_effort(fair)
    if eq is not None:
        rows.append(eq)
    return rows


__all__ = ["Table", "claims_table", "CLAIMS", "cell", "g"]
