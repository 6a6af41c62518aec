"""The plant against CommonRoad's reference vehicle models (``commonroad-vehicle-models``, a test-only
dependency): identical steering inputs (sines and steps, 15-30 m/s) through its single-track models and
ours, with mapped parameters (tests/commonroad_adapter.py; docs/model.md 1.5 has the table)."""

import numpy as np
import pytest

import commonroad_adapter as ca
from vehiclemodel.pacejka import PACEJKA_C, PACEJKA_E, PACEJKA_KY_PER_FZ, PACEJKA_MU_REF, pacejka_force_n

K = PACEJKA_KY_PER_FZ
VEH = ca.our_vehicle(K)
H = 2e-3  # RK4 step of both models (1 ms gives the same differences to 4 digits)


def _manoeuvres(ays, speeds=(15.0, 30.0)):
    for v in speeds:
        for ay in ays:
            d = ca.steady_delta_rad(VEH, v, ay)
            yield ca.sine(v, d)
            yield ca.step(v, d)


def test_tyre_coefficients_are_commonroads():
    """The Magic Formula's coefficients are the package's tyre (Althoff and Wuersching 2020, Table 7), and
    our pure-slip force is its ``formula_lateral`` (no camber) with friction p_Dy1 and stiffness
    -p_Ky1 F_z."""
    from vehiclemodels.utils.tire_model import formula_lateral

    tire = ca.commonroad_params().tire
    assert (tire.p_cy1, tire.p_ey1, tire.p_dy1, -tire.p_ky1) == (PACEJKA_C, PACEJKA_E, PACEJKA_MU_REF, K)
    fzf, fzr = VEH.axle_loads_n()
    for fz, c in ((fzf, VEH.cf_n_per_rad), (fzr, VEH.cr_n_per_rad)):
        for a in np.linspace(-0.6, 0.6, 61):
            # CommonRoad's slip angle has the opposite sign (alpha = atan(...) - delta), and p_Ky1 < 0 turns
            # it back: its force at -alpha is ours at alpha
            theirs = formula_lateral(-a, 0.0, fz, tire)[0]
            assert pacejka_force_n(a, c, fz, PACEJKA_MU_REF) == pytest.approx(theirs, rel=1e-12, abs=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("tyre, mu", [("linear", 1.0), ("linear-mu", 0.5)])
def test_linear_tyres_agree_with_commonroad_st(tyre, mu):
    """``linear`` against CommonRoad's ST, and ``linear-mu`` at mu = 0.5 against ST with mu = 0.5 (ST's
    tyre is mu C_S F_z alpha, ``linear-mu``'s mu C alpha): the yaw rates agree within 1e-3 of the peak up
    to 4 m/s^2. The remainder grows with the amplitude cubed: our exact slip angles, cos(delta) and
    constant v_x against ST's linearised equations at constant speed."""
    p = ca.commonroad_params(mu * K, mu)
    worst, peak = 0.0, 0.0
    for man in _manoeuvres((1.0, 4.0)):
        _t, theirs = ca.run_commonroad("st", man, p, H)
        _t, ours = ca.run_ours(tyre, man, VEH, mu=mu, h=H)
        worst = max(worst, ca.relative_difference(ours, theirs))
        peak = max(peak, ca.peak_lateral_acc_mps2(man, theirs))
        assert ca.relative_difference(ours, theirs) < 1e-3, man.name
    assert peak > 3.9  # the manoeuvres do reach 4 m/s^2
    assert worst > 1e-5  # and the comparison sees the models' difference (not one model twice)


@pytest.mark.slow
def test_pacejka_agrees_with_commonroad_std():
    """``pacejka`` (mu = p_Dy1, the same coefficients) against CommonRoad's STD (single track, Pacejka
    tyres, wheel dynamics) as it ships: within 2 % of the peak yaw rate up to 4 m/s^2, and STD's speed
    (which it integrates, ours is prescribed) is the larger part of the difference: with it held, the
    difference is below 1 % up to 8 m/s^2, and smaller in every manoeuvre (docs/model.md 1.5)."""
    p = ca.commonroad_params()
    for man in _manoeuvres((1.0, 4.0, 8.0)):
        _t, ours = ca.run_ours("pacejka", man, VEH, mu=PACEJKA_MU_REF, h=H)
        _t, free = ca.run_commonroad("std", man, p, H)
        _t, held = ca.run_commonroad("std", man, p, H, hold_speed=True)
        if ca.peak_lateral_acc_mps2(man, free) < 4.1:
            assert ca.relative_difference(ours, free) < 2e-2, man.name
        assert ca.relative_difference(ours, held) < 1e-2, man.name
        assert ca.relative_difference(ours, held) < ca.relative_difference(ours, free), man.name


@pytest.mark.slow
def test_pacejka_std_remainder_is_the_rolling_wheels_slip():
    """What is left with STD's speed held is its wheel dynamics: the rolling wheels settle at the tyre's
    longitudinal slip offset (p_Hx1 = 0.0012, with p_Vx1), where the combined-slip terms shift and scale
    the lateral force (0.2-0.7 % of the peak yaw rate at 1 m/s^2). With that offset removed the two
    models agree within 1e-3 up to 8 m/s^2 (at 1 m/s^2 within 1e-5)."""
    p = ca.commonroad_params()
    p.tire.p_hx1 = 0.0
    p.tire.p_vx1 = 0.0
    for man in _manoeuvres((1.0, 8.0)):
        _t, ours = ca.run_ours("pacejka", man, VEH, mu=PACEJKA_MU_REF, h=H)
        _t, held = ca.run_commonroad("std", man, p, H, hold_speed=True)
        small = ca.peak_lateral_acc_mps2(man, held) < 1.1
        assert ca.relative_difference(ours, held) < (1e-5 if small else 1e-3), man.name
