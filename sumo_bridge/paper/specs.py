"""The paper's Section 4 tests as data: controllers, conditions, road windows, the table's columns.

Tests (paper section 4; model.md 5.2 with its errata):

- ``1``  "low": plant m, C_f, C_r +15 % (+13 % for the conventional SMC), friction along the road
  mu in [0.8, 1] (``mu_profile = "paper-cos"``: per SUMO lane the mean of 0.9 + 0.1 cos(2 pi t/30) over
  the lane, t the paper time of the road position; the same values in SUMO's lanes and in the plant),
  no disturbance; smc (sign), smc-sat, st-smc, asmc-dob, afsmc-dob.
- ``1b``: +15 %, mu = 0.4; asmc-dob against afsmc-dob (Fig. 12).
- ``2``  "middle": +30 %, mu = 0.1; st-smc, asmc-dob, afsmc-dob (Figs. 13-15).
- ``3``  "high": +30 %, mu = 0.1, mismatched disturbance d(t) = sin(2 pi (t - 10)/20) for t >= 10 s on
  e_y_dot (model.md 4.2); st-smc, asmc-dob, afsmc-dob, and the standard DOB against DOB-FS (afsmc-dob
  with ``observer`` = 0 / 1) at l2 = :data:`L2_DOB_PAIR` (with the paper's l2 = 0 both observers are the
  same filter, model.md 3.7 #6).
"""

from __future__ import annotations

from dataclasses import dataclass

from controllers import registry as _registry

L2_DOB_PAIR = 0.02
"""l2 of the DOB / DOB-FS pair of test 3. Larger l2 lets so much model error into d_hat
(d_hat -> d + (l2/l1)[(a - a_hat) + (b - b_hat) u], model.md 3.3) that the realistic configuration loses
the path at mu = 0.1 (0.05 already doubles max |y_L|; 0.2 leaves the road)."""

QUICK_DURATION_S = 3.0

KAPPA_CHECK = 0.65
"""Test 1 check variant ``kappa-0.65``: the errata's alternative feasible variant (curvature x 0.65 at the
stated speeds, model.md errata E2), used for the independent simulation's test-1 figures. SUMO's lanes
cannot be bent, so it runs offline (no SUMO, the same plant and controller) on the scaled path."""

#: road windows in paper time [s] (turned into road positions with paper_track.s_ref_m, so the feasible
#: variant, which drives them later, is measured on the same piece of road)
WINDOWS = {
    "50kmh": (0.0, 14.5),  # 50 km/h, first turn (rho = -0.03)
    "155kmh": (25.0, 40.0),  # 155 km/h, gentle S-bend
    "turn": (52.0, 58.0),  # the sharp turn rho = 0.05 at 50 km/h (paper Fig. 8)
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
    name: str
    title: str
    base: dict
    entries: tuple[Entry, ...]
    paper: str = ""  # what the paper reports (model.md 5.2)


_DOB_PAIR = (
    Entry(f"afsmc-dob/DOB l2={L2_DOB_PAIR:g}", "afsmc-dob", (("l2", L2_DOB_PAIR), ("observer", 0.0))),
    Entry(f"afsmc-dob/DOB-FS l2={L2_DOB_PAIR:g}", "afsmc-dob", (("l2", L2_DOB_PAIR), ("observer", 1.0))),
)

# every registered law that is not in the paper (stanley, pure-pursuit, lqr) joins test 1 as extra rows,
# marked in_paper = false in the table
BASELINES = tuple(Entry(n, n) for n, spec in _registry.CONTROLLERS.items() if not spec.in_paper)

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
    "completed", "failure_time_s", "failure_reason", "t_end_s",
    "max_abs_y_l_50kmh_m", "max_abs_y_l_155kmh_m", "max_abs_e_y_155kmh_m",
    "max_abs_y_l_turn_m", "max_abs_e_y_turn_m",
    "rms_d_err_mps", "max_abs_d_err_mps",
    "uncertainty", "mu", "dt_control_s", "tyre", "loop_gain_e4",
    "max_lateral_demand_mps2", "feasible", "max_abs_ay_mps2", "max_abs_beta_rad", "max_sumo_drift_m",
    "duration_s", "run",
)
"""``table.csv``. Whole-run statistics (rms/max of e_y, y_L, delta, delta rate, the steering total
variation per second ``tv_delta_radps`` = the chattering measure) are at the control rate (the kernel's);
the window maxima (``*_50kmh``: paper t in [0, 14.5] s, ``*_155kmh``: [25, 40] s, ``*_turn``: the sharp
turn [52, 58] s; windows are road positions, so a slower variant is measured on the same road) and the
disturbance-estimation error ``d - d_hat`` are from the time series at the SUMO step (100 Hz).
``loop_gain_e4`` = k1 alpha Ts b/b_hat with b the plant's b1 at mu = 1 (errata E4; stable below 2).
No wall time here: see ``timing.csv``."""

FEAS_COLUMNS = ("test", "mu", "max_v2_kappa_as_stated_mps2", "mu_g_there_mps2", "demand_over_mu_g",
                "feasible_as_stated", "max_v2_kappa_feasible_mps2", "variants")
