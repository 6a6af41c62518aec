"""The paper's Section 4 tests as data: controllers, conditions, road windows, the table's columns.

Tests (paper section 4; docs/model.md 5.2 with its errata):

- ``1``  "low": plant m, C_f, C_r +15 % (+13 % for the conventional SMC), friction along the road
  mu in [0.8, 1] (``mu_profile = "paper-cos"``: per SUMO lane the mean of 0.9 + 0.1 cos(2 pi t/30) over
  the lane, t the paper time of the road position; the same values in SUMO's lanes and in the plant),
  no disturbance; smc (sign), smc-sat, st-smc, asmc-dob, afsmc-dob.
- ``1b``: +15 %, mu = 0.4; asmc-dob against afsmc-dob (Fig. 12).
- ``2``  "middle": +30 %, mu = 0.1; st-smc, asmc-dob, afsmc-dob (Figs. 13-15).
- ``3``  "high": +30 %, mu = 0.1, mismatched disturbance d(t) = sin(2 pi (t - 10)/20) for t >= 10 s on
  e_y_dot (docs/model.md 4.2); st-smc, asmc-dob, afsmc-dob, and the standard DOB against DOB-FS (afsmc-dob
  with ``observer`` = 0 / 1) at l2 = :data:`L2_DOB_PAIR` (with the paper's l2 = 0 both observers are the
  same filter, docs/model.md 3.7 #6).
"""

from __future__ import annotations

from dataclasses import dataclass

L2_DOB_PAIR = 0.02
"""l2 of the DOB / DOB-FS pair of test 3. Larger l2 lets so much model error into d_hat
(d_hat -> d + (l2/l1)[(a - a_hat) + (b - b_hat) u], docs/model.md 3.3) that the realistic configuration loses
the path at mu = 0.1 (0.05 already doubles max |y_L|; 0.2 leaves the road)."""

QUICK_DURATION_S = 3.0

KAPPA_CHECK = 0.65
"""Test 1 check variant ``kappa-0.65``: the errata's alternative feasible variant (curvature x 0.65 at the
stated speeds, docs/model.md errata E2), used for the independent simulation's test-1 figures. SUMO's lanes
cannot be bent, so it runs offline (no SUMO, the same plant and controller) on the scaled path."""

#: road windows in paper time [s] (turned into road positions with paper_track.s_ref_m, so the feasible
#: variant, which drives them later, is measured on the same piece of road)
WINDOWS = {
    "50kmh": (0.0, 14.5),  # 50 km/h, first turn (rho = -0.03)
    "155kmh": (25.0, 40.0),  # 155 km/h, gentle S-bend
    "turn": (52.0, 58.0),  # the sharp turn rho = 0.05 at 50 km/h (paper Fig. 8)
    "early": (0.0, 30.0),  # the start and the end of the run, away from the sharp turn and its recovery:
    "late": (65.0, 90.0),  # does the error grow over time? (Figs. 5-6)
}


@dataclass(frozen=True)
class Entry:
    """One controller of a test: table label, registry name, extra scenario fields, gains."""

    label: str
    controller: str
    gains: tuple = ()
    uncertainty: float | None = None  # None: the test's


@dataclass(frozen=True)
class TestSpec:
    """One of the paper's tests: its name and title, the scenario fields it sets, its controllers and what
    the paper reports for it."""

    name: str
    title: str
    base: dict
    entries: tuple[Entry, ...]
    paper: str = ""  # what the paper reports (docs/model.md 5.2)


_DOB_PAIR = (
    Entry(f"afsmc-dob/DOB l2={L2_DOB_PAIR:g}", "afsmc-dob", (("l2", L2_DOB_PAIR), ("observer", 0.0))),
    Entry(f"afsmc-dob/DOB-FS l2={L2_DOB_PAIR:g}", "afsmc-dob", (("l2", L2_DOB_PAIR), ("observer", 1.0))),
)

BASELINE_LAWS: tuple[str, ...] = ("stanley", "pure-pursuit", "lqr")
"""The baselines (laws not in the paper) that join test 1 as extra rows, marked ``in_paper = false`` in the
table. Stated here, not read from the registry: registering a new law does not change the reproduction
(nor make the committed one stale); add its name here to run it in ``reproduce``."""

BASELINES = tuple(Entry(n, n) for n in BASELINE_LAWS)

TESTS: tuple[TestSpec, ...] = (
    TestSpec(
        "1", 'test 1 "low": +15 % (SMC +13 %), mu in [0.8, 1] along the road, d = 0',
        dict(uncertainty=0.15, mu_profile="paper-cos", disturbance="none"),
        (Entry("smc", "smc", uncertainty=0.13), Entry("smc-sat", "smc-sat", uncertainty=0.13),
         Entry("st-smc", "st-smc"), Entry("asmc-dob", "asmc-dob"), Entry("afsmc-dob", "afsmc-dob"))
        + BASELINES,
        "SMC sign: chattering, stops at 21 s; SMC sat: grows with speed to ~1.4 m; ST peak ~2e-3 m in the "
        "sharp turn; DOB controllers smaller",
    ),
    TestSpec(
        "1b", "test 1b: +15 %, mu = 0.4, d = 0",
        dict(uncertainty=0.15, mu=0.4, disturbance="none"),
        (Entry("asmc-dob", "asmc-dob"), Entry("afsmc-dob", "afsmc-dob")),
        "AFSMC-DOB 'significantly' smaller error than ASMC-DOB (Fig. 12)",
    ),
    TestSpec(
        "2", 'test 2 "middle": +30 %, mu = 0.1, d = 0',
        dict(uncertainty=0.30, mu=0.1, disturbance="none"),
        (Entry("st-smc", "st-smc"), Entry("asmc-dob", "asmc-dob"), Entry("afsmc-dob", "afsmc-dob")),
        "ST clearly larger; AFSMC-DOB converges to 0, ASMC-DOB to a small non-zero value (Figs. 13-15)",
    ),
    TestSpec(
        "3", 'test 3 "high": +30 %, mu = 0.1, d(t) = sin(2 pi (t - 10)/20) m/s on e_y_dot',
        dict(uncertainty=0.30, mu=0.1, disturbance="sine", d_amp_mps=1.0, d_t0_s=10.0, d_period_s=20.0),
        (Entry("st-smc", "st-smc"), Entry("asmc-dob", "asmc-dob"), Entry("afsmc-dob", "afsmc-dob"))
        + _DOB_PAIR,
        "ST > 0.3 m following d; DOB controllers stabilise; DOB-FS smaller estimation error (Figs. 16-18)",
    ),
)

CONFIG_ORDER = ("paper", "realistic")

TABLE_COLUMNS: tuple[str, ...] = (
    "test", "variant", "config", "controller", "in_paper",
    "rms_e_y_m", "max_abs_e_y_m", "rms_y_l_m", "max_abs_y_l_m",
    "rms_delta_rad", "max_abs_delta_rad", "rms_delta_rate_radps", "tv_delta_radps", "saturated_fraction",
    "rate_limited_fraction", "completed", "failure_time_s", "failure_reason", "t_end_s",
    "max_abs_y_l_50kmh_m", "max_abs_y_l_155kmh_m", "max_abs_e_y_155kmh_m",
    "max_abs_y_l_turn_m", "max_abs_e_y_turn_m", "max_abs_y_l_early_m", "max_abs_y_l_late_m",
    "rms_delta_fb_rate_radps", "cmd_reversals_per_s", "mean_cmd_p2p_rad", "corr_delta_kappa",
    "rms_d_mps", "max_abs_d_hat_mps", "rms_d_err_mps", "max_abs_d_err_mps", "corr_y_l_d",
    "max_abs_y_l_following_m", "following_end_s",
    "uncertainty", "mu", "dt_control_s", "tyre", "loop_gain_e4",
    "max_lateral_demand_mps2", "feasible", "max_abs_ay_mps2", "max_abs_beta_rad", "max_sumo_drift_m",
    "duration_s", "run",
)
"""``table.csv``. Whole-run statistics (rms/max of e_y, y_L, delta, delta rate, the steering total
variation per second ``tv_delta_radps`` = the chattering measure) are at the control rate (the kernel's);
the window maxima (``*_50kmh``: paper t in [0, 14.5] s, ``*_155kmh``: [25, 40] s, ``*_turn``: the sharp
turn [52, 58] s, ``*_early`` / ``*_late``: [0, 30] / [60, 90] s; windows are road positions, so a slower
variant is measured on the same road), ``corr_delta_kappa`` (Pearson correlation of the road-wheel angle
with the curvature: does the steering follow the road, Figs. 9-10), ``rms_d_mps`` / ``max_abs_d_hat_mps``
(the disturbance and its estimate), the estimation error ``d - d_hat``, and ``corr_y_l_d`` /
``max_abs_y_l_following_m`` (the correlation of y_L with d and the largest |y_L| from the disturbance's start
t = 10 s to ``following_end_s``, the first time |y_L| exceeds 0.5 m or the run's end: does the error follow d
before it diverges, Fig. 16) are from the time series
at the SUMO step (100 Hz). Effort and chattering (``rms_delta_fb_rate_radps``, ``cmd_reversals_per_s``,
``mean_cmd_p2p_rad``) are the kernel's, at the control rate (docs/model.md, E12).
``loop_gain_e4`` = k1 alpha Ts (1 + l2) b/b_hat with b the plant's b1 at mu = 1 (E4; stable below 2).
No wall time here: see ``timing.csv``."""

RUN_COLUMNS: tuple[str, ...] = (
    "t_s", "s_m", "x_m", "y_m", "vx_mps", "e_y_m", "y_l_m", "kappa_1pm", "delta_rad", "delta_cmd_min_rad",
    "delta_cmd_max_rad", "delta_ff_rad", "d_true", "d_hat",
)
"""``runs/<name>.csv``: what the figures need, every ``runs_every``-th SUMO step; ``delta_cmd_min/max_rad``
are the envelope of the applied command over the rows each kept row stands for (chattering stays visible)."""

TRACE_WINDOW = {"paper": (30.0, 0.002), "realistic": (30.0, 0.2)}
"""(start [s], duration [s]) of the control-rate steering trace of the test-1 smc and afsmc-dob runs
(``runs/<name>.trace.csv``): 200 control periods on the 155 km/h straight of each configuration."""

TRACED = ("smc", "afsmc-dob")

SENSITIVITY_TS_S: tuple[float, ...] = (5e-6, 1e-5, 1.25e-5, 2e-5, 2.5e-5, 5e-5, 1e-4, 1e-3)
"""Control periods of the literal-gain sensitivity (test 1 feasible, `paper` configuration, afsmc-dob with
Table-2 gains): the E4 bound k1 alpha Ts b/b_hat = 2 falls between 1e-5 and 1.25e-5 s at +15 %."""

SENSITIVITY_TAU_S: tuple[float, ...] = (0.001, 0.005, 0.02, 0.05)
"""Actuator lags of the second sensitivity: `realistic` configuration (0.7 rad/s rate limit behind the lag
tau) at Ts = 10 us, Table-2 gains for afsmc-dob and st-smc, the first 20 s of test 1 feasible (its -0.03
turn at 50 km/h)."""

SENS_COLUMNS: tuple[str, ...] = (
    "sweep", "controller", "config", "dt_control_s", "actuator_tau_s", "loop_gain_e4", "completed",
    "failure_time_s", "max_abs_y_l_m", "rms_y_l_m", "max_abs_e_y_m", "saturated_fraction",
    "cmd_reversals_per_s", "mean_cmd_p2p_rad", "rms_delta_rate_radps", "duration_s", "run",
)
"""``sensitivity.csv``: one row per sensitivity run."""

FEAS_COLUMNS = ("test", "mu", "max_v2_kappa_as_stated_mps2", "mu_g_there_mps2", "demand_over_mu_g",
                "feasible_as_stated", "max_v2_kappa_feasible_mps2", "variants")
