"""A banded convex quadratic programme with interval constraints, by a primal-dual interior point.

The corridor smoother (:mod:`vehiclemodel.smoother`) solves, per re-linearisation,
``min 1/2 q'Pq + g'q`` subject to ``lo <= A q <= hi``, with P banded (a few thousand unknowns, bandwidth
about 6) and A the identity stacked on a sparse interpolation matrix. Each iteration is one sparse LU of
``P + A'WA`` in natural order, which keeps P's band.

Why the stop rule is stated in the units of q: the corridor problem is very badly scaled. Its objective
is of order 1e-9 to 1e-6 and P has eigenvalues from about 3e-8 (a near-constant lateral shift, which only
the weak centring term penalises) to 6e2, so small residuals of the objective's gradient (or a small
duality gap) still leave q millimetres from the optimum along the flat directions. A rule on those
residuals (``|P q + g + A'z| < 1e-9``) stopped 3-5 mm short of the optimum in the paper track's 10 mm
corridor. The rule of :func:`interval_qp` checks the Newton step instead, which near the solution is the
distance to it.
"""

from __future__ import annotations

import numpy as np

# a full-length Newton step: beyond the blocking bound by at most this fraction
_FULL_STEP = 0.9


def interval_qp(P, g, A, lo, hi, max_iter: int = 100, xtol: float = 1e-6):
    """Solve ``min 1/2 q'Pq + g'q`` subject to ``lo <= A q <= hi``.

    Primal-dual interior point with Mehrotra's predictor-corrector on the slack form
    ``A q + s_u = hi``, ``-A q + s_l = -lo``, ``s, z >= 0``, ``P q + g + A'(z_u - z_l) = 0``,
    ``s_i z_i = 0``.

    Parameters
    ----------
    P : scipy.sparse matrix, shape (n, n)
        Symmetric positive semi-definite; ``P + A'A`` must be positive definite (so P positive definite,
        or A of full column rank).
    g : numpy.ndarray, shape (n,)
        Linear term.
    A : scipy.sparse matrix, shape (m, n)
        Constraint rows.
    lo, hi : numpy.ndarray, shape (m,)
        Bounds of ``A q``, ``lo <= hi`` (equal bounds make an equality; finite values only).
    max_iter : int
        Iteration limit.
    xtol : float
        Accuracy of q, in q's units (metres in the corridor smoother: lateral offsets).

    Returns
    -------
    q : numpy.ndarray, shape (n,)
        The solution (the last iterate if it did not converge).
    iterations : int
        Iterations used, or -1 if the stop rule was not met within ``max_iter``.

    Notes
    -----
    Stop rule: at an iterate whose constraint residuals are at most ``xtol`` and whose mean
    complementarity ``mu = s'z / 2m`` is at most ``xtol * max(|g|, |Pq|)`` (the duals' scale times xtol),
    the affine-scaling (pure Newton) step on the KKT conditions is computed; when it is nearly full-length
    (step to the boundary >= 0.9) and moves no component of q by more than ``xtol``, the iterate is
    returned. Near the solution the iterates converge superlinearly and that step is the distance to the
    optimum, so ``max |q - q*| <= 2 xtol`` (``tests/plant/test_interval_qp.py`` checks it on problems
    with a known KKT point, against ``scipy.optimize.lsq_linear`` and ``minimize(method="trust-constr")``,
    and on an ill-conditioned banded problem like the corridor's). Floating point bounds what is
    attainable at about 1e-16 cond(P) max|q|: on the shipped networks' corridor problems (cond ~1e10) the
    default 1 um is reached in 19-31 iterations, while 1e-8 m is not (-1 is returned).
    """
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

    def step_to_boundary(v, dv):
        neg = dv < 0
        return min(1.0, float(np.min(-v[neg] / dv[neg]))) if neg.any() else 1.0

    for it in range(max_iter):
        r = A @ q
        rd = P @ q + g + At @ (zu - zl)
        rpu = r + su - hi
        rpl = -r + sl + lo
        mu = (su @ zu + sl @ zl) / (2 * m)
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
        if _converged(q, dq, a, mu, rpu, rpl, P, g, xtol):
            return q, it
        mu_aff = ((su + a * dsu) @ (zu + a * dzu) + (sl + a * dsl) @ (zl + a * dzl)) / (2 * m)
        sigma = (mu_aff / mu) ** 3
        dq, dzu, dzl, dsu, dsl = direction(su * zu + dsu * dzu - sigma * mu, sl * zl + dsl * dzl - sigma * mu)
        a = 0.99 * min(step_to_boundary(su, dsu), step_to_boundary(sl, dsl),
                       step_to_boundary(zu, dzu), step_to_boundary(zl, dzl))
        q = q + a * dq
        su, sl, zu, zl = su + a * dsu, sl + a * dsl, zu + a * dzu, zl + a * dzl
    return q, -1


def _converged(q, dq_aff, a_aff, mu, rpu, rpl, P, g, xtol) -> bool:
    """The stop rule of :func:`interval_qp` (see its Notes): residuals, complementarity, Newton step."""
    if max(float(np.abs(rpu).max()), float(np.abs(rpl).max())) > xtol:
        return False
    z_scale = max(float(np.abs(g).max()), float(np.abs(P @ q).max()), 1e-300)
    if mu > xtol * z_scale:
        return False
    return a_aff >= _FULL_STEP and float(np.abs(dq_aff).max()) <= xtol
