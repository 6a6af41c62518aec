"""Reference path: projection signs and magnitudes, curvature of a smoothed polyline."""

import math

import numpy as np
import pytest

from vehiclemodel.path import PathCol, circle_path
from vehiclemodel.smoother import build_path
from vehiclemodel.profile import speed_profile


@pytest.mark.parametrize("left", [True, False])
def test_projection_signs_on_analytic_circle(left):
    R = 80.0
    path = circle_path(R, 400.0, ds_m=0.1, left=left)
    k = 1.0 / R if left else -1.0 / R
    for s in (20.0, 100.0, 250.0):
        psi = k * s
        xc, yc = math.sin(psi) / k, (1 - math.cos(psi)) / k
        nx, ny = -math.sin(psi), math.cos(psi)  # left normal
        for e in (-1.2, -0.3, 0.4, 1.5):
            sp, ey, ppsi, kap = path.project(xc + e * nx, yc + e * ny)
            assert ey == pytest.approx(e, abs=2e-4)
            assert sp == pytest.approx(s, abs=2e-3)
            assert kap == pytest.approx(k, rel=1e-9)
            assert ppsi == pytest.approx(psi, abs=5e-5)


def test_projection_with_hint_stays_on_branch_near_itself():
    # a hairpin: two parallel branches 4 m apart; a point on the far side of branch 1 that is nearer branch 2
    R = 2.0
    t = np.linspace(0, 1, 401)
    a = np.c_[t * 100.0, np.zeros_like(t)]
    ang = np.linspace(-math.pi / 2, math.pi / 2, 200)
    b = np.c_[100.0 + R * np.cos(ang), R + R * np.sin(ang)]
    c = np.c_[100.0 - t * 100.0, np.full_like(t, 2 * R)]
    path = build_path(np.vstack([a, b[1:], c[1:]]), ds_m=0.1, tol_m=0.02)
    s_true = 50.0
    _, ey_global, *_ = path.project(50.0, 2.5)  # nearer the return branch
    s_h, ey_h, *_ = path.project(50.0, 2.5, s_hint_m=s_true, window_m=10.0)
    assert ey_h == pytest.approx(2.5, abs=0.02) and s_h == pytest.approx(s_true, abs=0.05)
    assert abs(ey_global) < 2.0  # without the hint the nearest branch wins


def test_smoothed_polyline_curvature_of_circle():
    R = 60.0
    a = np.linspace(0, math.pi, 60)  # coarse 3.1 m chords
    xy = np.c_[R * np.sin(a), R * (1 - np.cos(a))]
    path = build_path(xy, ds_m=0.25, tol_m=0.05)
    k = path.col(PathCol.KAPPA_1PM)
    inner = k[100:-100]  # 25 m from the open ends, where the end conditions act
    assert np.all(np.abs(inner - 1 / R) < 0.02 / R)
    assert path.info["smoothing_max_dev_m"] <= 0.05


def test_speed_profile_brakes_before_curve():
    ds = 1.0
    n = 400
    kappa = np.zeros(n)
    kappa[200:260] = 0.05
    v = speed_profile(ds, np.full(n, 30.0), kappa, np.ones(n), "feasible", 3.0, 3.0)
    vc = math.sqrt(0.8 * 9.81 / 0.05)
    assert np.all(v[200:260] <= vc + 1e-9)
    assert v[199] <= vc + 1e-9 + math.sqrt(2 * 3.0)  # braking happened before the curve
    assert v[0] == pytest.approx(30.0)
    assert np.all(np.abs(np.diff(v ** 2)) <= 2 * 3.0 * ds + 1e-6)
    v2 = speed_profile(ds, np.full(n, 30.0), kappa, np.ones(n), "as-stated")
    assert np.all(v2 == 30.0)
