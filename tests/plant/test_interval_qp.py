"""The corridor smoother's interior-point QP (vehiclemodel.interval_qp) on small problems with a known
answer: problems built around a chosen KKT point (so the optimum is exact), box problems against
``scipy.optimize.lsq_linear``, and general interval problems against ``scipy.optimize.minimize`` with
``method="trust-constr"``.

The stated accuracy (the solver's docstring): on return ``max |q - q*| <= 2 xtol`` in q's units; these
tests hold it at the default ``xtol = 1e-6`` and at a loose ``1e-3``.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import optimize, sparse

from vehiclemodel.interval_qp import interval_qp

XTOL = 1e-6


def objective(P, g, q) -> float:
    return float(0.5 * q @ (P @ q) + g @ q)


def known_kkt_problem(rng, n: int, m: int, P, dual_scale: float = 1.0, width: float = 1.0):
    """(P, g, A, lo, hi, q*): A random (m, n), about a third of the rows active at the upper bound
    (multiplier > 0), a third at the lower (< 0), the rest inactive; g = -P q* - A' lam makes q* the
    (unique, P positive definite) optimum with strict complementarity."""
    A = rng.normal(size=(m, n))
    q_star = rng.normal(size=n)
    r = A @ q_star
    kind = rng.integers(0, 3, size=m)  # 0 upper active, 1 lower active, 2 inactive
    lam = np.where(kind == 0, 1.0, np.where(kind == 1, -1.0, 0.0)) * rng.uniform(0.5, 1.5, m) * dual_scale
    w = rng.uniform(0.5, 1.5, m) * width
    hi = np.where(kind == 0, r, np.where(kind == 1, r + w, r + 0.5 * w))
    lo = np.where(kind == 0, r - w, np.where(kind == 1, r, r - 0.5 * w))
    g = -P @ q_star - A.T @ lam
    return sparse.csc_matrix(P), g, sparse.csr_matrix(A), lo, hi, q_star, lam


def objective_tol(P, g, q_star, xtol: float) -> float:
    """What ``max |q - q*| <= 2 xtol`` allows the objective to differ by: the first-order change
    |grad f(q*)|_1 2 xtol plus the second-order term (2 xtol)^2 n max|P| / 2."""
    n = len(q_star)
    return float(np.abs(P @ q_star + g).sum() * 2 * xtol + 2 * xtol ** 2 * n * np.abs(P).max()) + 1e-12


def random_pd(rng, n: int, floor: float = 0.1) -> np.ndarray:
    B = rng.normal(size=(n, n))
    return B @ B.T + floor * np.eye(n)


def assert_kkt(P, g, A, lo, hi, q, tol):
    """Primal feasibility within ``tol``, and a dual certificate: non-negative multipliers on the rows at
    their bounds (found by scipy's NNLS, so degenerate active sets are fine) that cancel the gradient."""
    A = A.toarray() if sparse.issparse(A) else A
    r = A @ q
    assert np.all(r <= hi + tol) and np.all(r >= lo - tol)
    at_hi, at_lo = np.abs(r - hi) <= 10 * tol, np.abs(r - lo) <= 10 * tol
    grad = P @ q + g
    # grad + A_hi' l_hi - A_lo' l_lo = 0 with l >= 0
    M = np.c_[A[at_hi].T, -A[at_lo].T]
    if M.shape[1]:
        _, resid = optimize.nnls(M, -grad)
    else:
        resid = float(np.linalg.norm(grad))
    assert resid <= 1e-4 * max(float(np.abs(g).max()), 1.0)


@pytest.mark.parametrize("seed", range(6))
def test_known_kkt_point_is_reached_within_the_stated_tolerance(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(4, 16))
    m = n + int(rng.integers(0, 10))
    P, g, A, lo, hi, q_star, _ = known_kkt_problem(rng, n, m, random_pd(rng, n))
    q, nit = interval_qp(P, g, A, lo, hi, xtol=XTOL)
    assert nit > 0
    assert np.abs(q - q_star).max() <= 2 * XTOL
    assert abs(objective(P, g, q) - objective(P, g, q_star)) <= objective_tol(P.toarray(), g, q_star, XTOL)
    assert_kkt(P, g, A, lo, hi, q, XTOL)


@pytest.mark.parametrize("xtol", [1e-3, 1e-6])
def test_ill_conditioned_banded_problem_like_the_corridor(xtol):
    """The corridor's difficulty in small: P = D3'D3 + 3e-8 I (condition ~1e9: a shift costs almost
    nothing), tiny multipliers and a 10 mm corridor. A residual-based stop stops millimetres short here;
    the Newton-step rule reaches the known optimum within 2 xtol."""
    rng = np.random.default_rng(7)
    n = 120
    D = sparse.diags([-1.0, 3.0, -3.0, 1.0], [0, 1, 2, 3], shape=(n - 3, n))
    P = (D.T @ D + 3e-8 * sparse.identity(n)).toarray()
    u = np.linspace(0.0, 1.0, n)
    q_star = 0.004 * np.sin(7.0 * u) + 0.002 * np.cos(3.0 * u)  # [m]
    V = sparse.random(40, n, density=0.05, random_state=3, data_rvs=lambda k: rng.uniform(0.0, 1.0, k))
    A = sparse.vstack([sparse.identity(n), V]).toarray()
    m = A.shape[0]
    r = A @ q_star
    kind = rng.integers(0, 3, size=m)
    lam = np.where(kind == 0, 1.0, np.where(kind == 1, -1.0, 0.0)) * rng.uniform(0.5, 1.5, m) * 1e-6
    w = 0.01
    hi = np.where(kind == 0, r, np.where(kind == 1, r + w, r + 0.5 * w))
    lo = np.where(kind == 0, r - w, np.where(kind == 1, r, r - 0.5 * w))
    g = -P @ q_star - A.T @ lam
    q, nit = interval_qp(sparse.csc_matrix(P), g, sparse.csr_matrix(A), lo, hi, xtol=xtol)
    assert nit > 0
    assert np.abs(q - q_star).max() <= 2 * xtol


@pytest.mark.parametrize("seed", range(4))
def test_box_problem_against_lsq_linear(seed):
    """min 1/2 |Cq - d|^2 over a box = the QP with P = C'C, g = -C'd, A = I; scipy's bounded least
    squares (BVLS, an active-set method) gives the same point."""
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(3, 12))
    C = rng.normal(size=(n + 5, n))
    d = rng.normal(size=n + 5) * 3.0
    lo, hi = -rng.uniform(0.1, 1.0, n), rng.uniform(0.1, 1.0, n)
    ref = optimize.lsq_linear(C, d, bounds=(lo, hi), method="bvls", tol=1e-14)
    assert ref.success
    P, g = C.T @ C, -C.T @ d
    q, nit = interval_qp(sparse.csc_matrix(P), g, sparse.identity(n, format="csr"), lo, hi, xtol=XTOL)
    assert nit > 0
    assert np.abs(q - ref.x).max() <= 2 * XTOL
    assert abs(objective(P, g, q) - objective(P, g, ref.x)) <= objective_tol(P, g, ref.x, XTOL)
    assert_kkt(P, g, np.eye(n), lo, hi, q, XTOL)


def test_semidefinite_P_with_a_box_reaches_the_optimal_value():
    """P = C'C of rank 3 < n = 6 (the optimum need not be unique); with A = I the solver's matrix
    P + A'WA stays definite, and the objective matches scipy's bounded least squares."""
    rng = np.random.default_rng(11)
    n = 6
    C = rng.normal(size=(3, n))
    d = rng.normal(size=3) * 5.0
    lo, hi = -0.5 * np.ones(n), 0.5 * np.ones(n)
    ref = optimize.lsq_linear(C, d, bounds=(lo, hi), method="bvls", tol=1e-14)
    P, g = C.T @ C, -C.T @ d
    q, nit = interval_qp(sparse.csc_matrix(P), g, sparse.identity(n, format="csr"), lo, hi, xtol=XTOL)
    assert nit > 0
    assert abs(objective(P, g, q) - objective(P, g, ref.x)) <= objective_tol(P, g, ref.x, XTOL)
    assert_kkt(P, g, np.eye(n), lo, hi, q, XTOL)


@pytest.mark.parametrize("seed", range(3))
def test_general_interval_problem_against_trust_constr(seed):
    """More constraint rows than unknowns, intervals on A q: scipy's trust-region interior point
    (``minimize(method="trust-constr")``, a different algorithm) finds the same optimum."""
    rng = np.random.default_rng(200 + seed)
    n, m = 5, 9
    P = random_pd(rng, n, 0.5)
    g = rng.normal(size=n) * 4.0
    A = rng.normal(size=(m, n))
    lo, hi = -rng.uniform(0.2, 1.0, m), rng.uniform(0.2, 1.0, m)
    ref = optimize.minimize(lambda x: objective(P, g, x), np.zeros(n), jac=lambda x: P @ x + g,
                            hess=lambda x: P, method="trust-constr",
                            constraints=[optimize.LinearConstraint(A, lo, hi)],
                            options={"gtol": 1e-13, "xtol": 1e-14, "maxiter": 5000})
    q, nit = interval_qp(sparse.csc_matrix(P), g, sparse.csr_matrix(A), lo, hi, xtol=XTOL)
    assert nit > 0
    assert np.abs(q - ref.x).max() <= 1e-5  # trust-constr's own accuracy at these settings is ~1e-7
    assert objective(P, g, q) <= objective(P, g, ref.x) + 1e-9
    assert_kkt(P, g, A, lo, hi, q, XTOL)


def test_equal_bounds_make_an_equality():
    rng = np.random.default_rng(5)
    n = 4
    P = random_pd(rng, n)
    g = rng.normal(size=n)
    A = np.r_[np.eye(n), np.ones((1, n))]
    lo = np.r_[-np.ones(n), 0.3]
    hi = np.r_[np.ones(n), 0.3]
    q, nit = interval_qp(sparse.csc_matrix(P), g, sparse.csr_matrix(A), lo, hi, xtol=XTOL)
    assert nit > 0
    assert abs(q.sum() - 0.3) <= XTOL
    assert_kkt(P, g, A, lo, hi, q, XTOL)


def test_iteration_limit_is_reported():
    rng = np.random.default_rng(0)
    P, g, A, lo, hi, _, _ = known_kkt_problem(rng, 8, 12, random_pd(rng, 8))
    q, nit = interval_qp(P, g, A, lo, hi, max_iter=2)
    assert nit == -1 and q.shape == (8,)
