"""A banded convex quadratic programme with interval constraints, by a primal-dual interior point.

The corridor smoother (:mod:`vehiclemodel.smoother`) solves, per re-linearisation, ``min 1/2 q'Pq + g'q``
subject to ``lo <= A q <= hi`` with P banded (a few thousand unknowns, bandwidth ~6) and A the identity
stacked on a sparse interpolation matrix. On that problem this solver beat OSQP and Clarabel: each
iteration is one sparse LU of ``P + A'WA``, which keeps P's band, in natural order.
"""

from __future__ import annotations

import numpy as np


def interval_qp(P, g, A, lo, hi, max_iter: int = 80, rtol: float = 1e-9):
    """min 1/2 q'Pq + g'q  s.t.  lo <= A q <= hi  (P symmetric positive definite, all sparse and banded).

    Primal-dual interior point with Mehrotra's predictor-corrector; each step factorises P + A'WA, which
    keeps P's band. Returns (q, iterations) or (q, -1) when it did not converge."""
    from scipy import sparse
    from scipy.sparse.linalg import splu

    A = A.tocsr()
    At = A.T.tocsr()
    m = A.shape[0]
    q = np.zeros(P.shape[0])
    width = np.maximum(hi - lo, 1e-12)
    su = np.maximum(hi, 1e-2 * width + 1e-12)  # slacks of the upper (hi - Aq) and lower (Aq - lo) bounds
    sl = np.maximum(-lo, 1e-2 * width + 1e-12)
    zs = max(float(np.abs(g).max()), 1.0)
    zu = np.full(m, zs)
    zl = np.full(m, zs)
    ref = 1.0 + max(float(np.abs(g).max()), float(np.abs(hi).max()), float(np.abs(lo).max()))

    def step_to_boundary(v, dv):
        neg = dv < 0
        return min(1.0, float(np.min(-v[neg] / dv[neg]))) if neg.any() else 1.0

    for it in range(max_iter):
        r = A @ q
        rd = P @ q + g + At @ (zu - zl)
        rpu = r + su - hi
        rpl = -r + sl + lo
        mu = (su @ zu + sl @ zl) / (2 * m)
        if (max(float(np.abs(rd).max()) / (zs + 1.0), float(np.abs(rpu).max()), float(np.abs(rpl).max()))
                < rtol * ref and mu < 1e-2 * rtol * ref):
            return q, it
        wu, wl = zu / su, zl / sl
        lu = splu((P + At @ sparse.diags(wu + wl) @ A).tocsc(), permc_spec="NATURAL", diag_pivot_thresh=0.0,
                  options={"SymmetricMode": True})

        def direction(rcu, rcl):
            dq = lu.solve(-rd - At @ (wu * rpu - rcu / su) + At @ (wl * rpl - rcl / sl))
            adq = A @ dq
            dzu = wu * (adq + rpu) - rcu / su
            dzl = wl * (-adq + rpl) - rcl / sl
            return dq, dzu, dzl, -(rcu + su * dzu) / zu, -(rcl + sl * dzl) / zl

        dq, dzu, dzl, dsu, dsl = direction(su * zu, sl * zl)  # predictor (affine scaling)
        a = min(step_to_boundary(su, dsu), step_to_boundary(sl, dsl),
                step_to_boundary(zu, dzu), step_to_boundary(zl, dzl))
        mu_aff = ((su + a * dsu) @ (zu + a * dzu) + (sl + a * dsl) @ (zl + a * dzl)) / (2 * m)
        sigma = (mu_aff / mu) ** 3
        dq, dzu, dzl, dsu, dsl = direction(su * zu + dsu * dzu - sigma * mu, sl * zl + dsl * dzl - sigma * mu)
        a = 0.99 * min(step_to_boundary(su, dsu), step_to_boundary(sl, dsl),
                       step_to_boundary(zu, dzu), step_to_boundary(zl, dzl))
        q = q + a * dq
        su, sl, zu, zl = su + a * dsu, sl + a * dsl, zu + a * dzu, zl + a * dzl
    return q, -1
