"""Reference path: a smooth curve sampled on a uniform arc-length grid, and projection onto it.

The path is built from a polyline (for instance SUMO lane centres joined along a route), see
:func:`build_path`:

1. drop points closer than ``min_dist_m`` to their predecessor (SUMO shapes repeat junction points) and
   back-tracking spikes;
2. a first smooth curve: penalised least squares on third differences of the polyline resampled every
   0.5 m, the strength the largest (bisection) that keeps it within ``tol_m`` of the polyline;
3. the *corridor smoother*: starting from that curve, the curve of least curvature roughness
   (integral of (d kappa/ds)^2, plus a little kappa^2 and a weak pull to the lane centre) such that every
   point of it lies within ``tol_m`` of the polyline and every polyline vertex within ``tol_m`` of it.
   It is a convex quadratic programme in the lateral offset to the current curve (interior point,
   banded), re-linearised a few times. Unlike a least-squares fit it does not follow the polyline's
   vertices: an OSM corner made of 8 m chords becomes one smooth curve (deviating from the chords by
   their sagitta, which the tolerance allows) instead of a curvature staircase with a step per vertex;
4. an interpolating cubic spline through that curve, re-sampled on a uniform arc-length grid of spacing
   ``ds_m``, giving x(s), y(s), heading psi(s) and curvature
   kappa(s) = (x'y'' - y'x'') / (x'^2 + y'^2)^(3/2)  [1/m, left turn positive].

Everything in here is pure numpy/scipy (and numba for the hot-path interpolation): no SUMO.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np
from numba import njit


class PathCol(IntEnum):
    """Rows of :attr:`ReferencePath.grid`, each sampled at s_k = k ds."""

    X_M = 0
    Y_M = 1
    PSI_RAD = 2  # unwrapped heading of the tangent (ENU, CCW from +x)
    KAPPA_1PM = 3
    DKAPPA_DS_1PM2 = 4
    MU = 5  # tyre-road friction along the path
    VREF_MPS = 6  # speed profile
    DVREF_DS_1PS = 7  # d vref / d s
    HALF_WIDTH_M = 8  # half the lane width (the "left the road" bound)


N_PATH_COLS = len(PathCol)


@dataclass(frozen=True, eq=False)
class ReferencePath:
    """A reference path on a uniform arc-length grid (``grid`` rows: :class:`PathCol`).

    ``closed`` paths (circuits) wrap s modulo ``length_m``.
    """

    ds_m: float
    grid: np.ndarray  # shape (N_PATH_COLS, n)
    closed: bool = False
    info: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return self.grid.shape[1]

    @property
    def length_m(self) -> float:
        return (self.n - 1) * self.ds_m if not self.closed else self.n * self.ds_m

    @property
    def s_m(self) -> np.ndarray:
        return np.arange(self.n) * self.ds_m

    def col(self, c: PathCol) -> np.ndarray:
        return self.grid[c]

    def at(self, s_m: float, c: PathCol) -> float:
        return float(path_interp(self.grid, self.ds_m, self.closed, float(s_m), int(c)))

    def with_column(self, c: PathCol, values: np.ndarray) -> "ReferencePath":
        g = self.grid.copy()
        g[c] = np.broadcast_to(values, (self.n,))
        return ReferencePath(self.ds_m, g, self.closed, dict(self.info))

    def pose(self, s_m: float, e_y_m: float, e_psi_rad: float) -> tuple[float, float, float]:
        """Global CG pose (x, y, psi) of the Frenet state (s, e_y, e_psi) [m, m, rad]."""
        return path_pose(self.grid, self.ds_m, self.closed, s_m, e_y_m, e_psi_rad)

    def project(self, x_m: float, y_m: float, s_hint_m: float | None = None, window_m: float = 30.0):
        """Project a point: returns (s_m, e_y_m, psi_path_rad, kappa_1pm); e_y > 0 left of the path.

        With ``s_hint_m`` only the part of the path within ``window_m`` of the hint is searched, which
        keeps the projection on the right branch where the path passes near itself; without a hint
        the nearest point of the whole path is used.
        """
        return project_point(self.grid, self.ds_m, self.closed, float(x_m), float(y_m),
                             -1.0 if s_hint_m is None else float(s_hint_m), float(window_m))


@njit(cache=True, error_model="numpy")
def path_interp(grid, ds, closed, s, c):
    """Linear interpolation of row ``c`` of the uniform grid at arc length s (clamped at open ends)."""
    n = grid.shape[1]
    u = s / ds
    if closed:
        u = u % n
        i = int(math.floor(u))
        f = u - i
        j = i + 1 if i + 1 < n else 0
        a = grid[c, i]
        b = grid[c, j]
        if c == 2 and j == 0:  # unwrapped heading jumps by the total turning at the seam
            b = b + (grid[2, n - 1] - grid[2, 0]) + (grid[2, n - 1] - grid[2, n - 2])
        return a + f * (b - a)
    if u <= 0.0:
        return grid[c, 0] + (u * (grid[c, 1] - grid[c, 0]) if c <= 2 else 0.0)
    if u >= n - 1:
        return grid[c, n - 1] + ((u - (n - 1)) * (grid[c, n - 1] - grid[c, n - 2]) if c <= 2 else 0.0)
    i = int(u)
    f = u - i
    return grid[c, i] + f * (grid[c, i + 1] - grid[c, i])


@njit(cache=True, inline="always", error_model="numpy")
def interp_index(ds, n, closed, s):
    """(i, j, f): grid indices and fraction for linear interpolation at s (clamped on open paths).

    Open paths hold the end values beyond the ends (f is clipped to [0, 1])."""
    u = s / ds
    if closed:
        u = u % n
        i = int(math.floor(u))
        j = i + 1 if i + 1 < n else 0
        return i, j, u - i
    if u <= 0.0:
        return 0, 1, 0.0
    if u >= n - 1:
        return n - 2, n - 1, 1.0
    i = int(u)
    return i, i + 1, u - i


@njit(cache=True, error_model="numpy")
def path_pose(grid, ds, closed, s, e_y, e_psi):
    """CG pose from Frenet coordinates: X = x_p - e_y sin psi_p, Y = y_p + e_y cos psi_p, psi = psi_p + e_psi."""
    xp = path_interp(grid, ds, closed, s, 0)
    yp = path_interp(grid, ds, closed, s, 1)
    pp = path_interp(grid, ds, closed, s, 2)
    return xp - e_y * math.sin(pp), yp + e_y * math.cos(pp), pp + e_psi


@njit(cache=True, error_model="numpy")
def project_point(grid, ds, closed, x, y, s_hint, window):
    """Nearest point on the piecewise-linear grid polyline; see :meth:`ReferencePath.project`."""
    n = grid.shape[1]
    if s_hint < 0.0:
        i0, i1 = 0, n - 1
    else:
        i0 = int(math.floor((s_hint - window) / ds))
        i1 = int(math.ceil((s_hint + window) / ds))
        if not closed:
            i0 = max(i0, 0)
            i1 = min(i1, n - 1)
    best_d2 = 1e300
    best_s = 0.0
    best_e = 0.0
    nseg = i1 - i0 if not (closed and s_hint < 0.0) else n
    for k in range(nseg):
        i = (i0 + k) % n
        j = i + 1
        if j >= n:
            if not closed:
                continue
            j = 0
        ax, ay = grid[0, i], grid[1, i]
        bx, by = grid[0, j], grid[1, j]
        dx, dy = bx - ax, by - ay
        l2 = dx * dx + dy * dy
        t = ((x - ax) * dx + (y - ay) * dy) / l2 if l2 > 0 else 0.0
        t = min(max(t, 0.0), 1.0)
        px, py = ax + t * dx, ay + t * dy
        d2 = (x - px) ** 2 + (y - py) ** 2
        if d2 < best_d2:
            best_d2 = d2
            best_s = ((i0 + k) + t) * ds
            cross = dx * (y - ay) - dy * (x - ax)
            best_e = math.sqrt(d2) * (1.0 if cross >= 0 else -1.0)
    if closed:
        best_s = best_s % (n * ds)
    psi = path_interp(grid, ds, closed, best_s, 2)
    kap = path_interp(grid, ds, closed, best_s, 3)
    return best_s, best_e, psi, kap


def dedupe_polyline(xy: np.ndarray, min_dist_m: float = 0.1) -> np.ndarray:
    """Drop points closer than ``min_dist_m`` to the last kept point (keeps the last input point)."""
    xy = np.asarray(xy, dtype=float)
    keep = [0]
    for i in range(1, len(xy)):
        if np.hypot(*(xy[i] - xy[keep[-1]])) >= min_dist_m:
            keep.append(i)
    if keep[-1] != len(xy) - 1 and np.hypot(*(xy[-1] - xy[keep[-1]])) > 1e-9:
        keep[-1] = len(xy) - 1
    return xy[keep]


def polyline_distance(px: np.ndarray, py: np.ndarray, qx: np.ndarray, qy: np.ndarray) -> np.ndarray:
    """Distance of each point q to the polyline p (brute force over segments near q), [m]."""
    ax, ay, bx, by = px[:-1], py[:-1], px[1:], py[1:]
    dx, dy = bx - ax, by - ay
    l2 = np.maximum(dx * dx + dy * dy, 1e-18)
    out = np.empty(len(qx))
    chunk = 256
    for k in range(0, len(qx), chunk):
        x = qx[k : k + chunk, None]
        y = qy[k : k + chunk, None]
        t = np.clip(((x - ax) * dx + (y - ay) * dy) / l2, 0.0, 1.0)
        d2 = (x - ax - t * dx) ** 2 + (y - ay - t * dy) ** 2
        out[k : k + chunk] = np.sqrt(d2.min(axis=1))
    return out


def despike_polyline(xy: np.ndarray, max_turn_deg: float = 150.0) -> tuple[np.ndarray, int]:
    """Drop back-tracking vertices (the polyline turns by more than ``max_turn_deg`` there).

    SUMO shapes carry such spikes where a lane shape is cut at a junction or where OSM nodes were placed
    out of order; a smooth path cannot follow them. Returns the cleaned polyline and the number dropped.
    """
    pts = np.asarray(xy, float)
    cos_lim = math.cos(math.radians(max_turn_deg))
    dropped = 0
    while len(pts) >= 3:
        d = np.diff(pts, axis=0)
        ln = np.hypot(d[:, 0], d[:, 1])
        c = np.einsum("ij,ij->i", d[:-1], d[1:]) / np.maximum(ln[:-1] * ln[1:], 1e-18)
        bad = np.flatnonzero(c < cos_lim) + 1  # vertices where the direction reverses
        if bad.size == 0:
            break
        keep = np.ones(len(pts), bool)
        keep[bad[::2]] = False  # at most every other one per pass, so a pair of spikes shrinks evenly
        dropped += int((~keep).sum())
        pts = pts[keep]
    return pts, dropped


def _local_distance(px, py, pu, qx, qy, qu, window):
    """Distance of each query point q (at chord parameter qu) to the polyline p (vertex parameters pu),
    looking only at segments whose parameter range lies within ``window`` of qu (keeps the comparison on
    the right branch where a route passes near itself): |signed distance| of :func:`_local_foot`."""
    return np.abs(_local_foot(px, py, pu, qx, qy, qu, window)[2])


def _difference_penalty(n: int, order: int, closed: bool):
    """D' D of the order-th difference matrix (sparse, CSC)."""
    d = _difference_matrix(n, order, closed)
    return (d.T @ d).tocsc()


def hausdorff_local(raw: np.ndarray, smooth: np.ndarray, u_raw: np.ndarray, u_smooth: np.ndarray,
                    closed: bool, window_m: float = 25.0) -> tuple[np.ndarray, np.ndarray]:
    """(distance of every smooth point to the raw polyline, distance of every raw vertex to the smooth
    polyline), both compared locally by chord parameter; ``raw`` includes the closing vertex if closed."""
    sm = np.vstack([smooth, smooth[:1]]) if closed else smooth
    us = np.concatenate([u_smooth, [u_raw[-1]]]) if closed else u_smooth
    if closed:  # tile one period either side so the window wraps around the seam
        L = u_raw[-1]
        rawt = np.vstack([raw[:-1], raw[:-1], raw])
        urt = np.concatenate([u_raw[:-1] - L, u_raw[:-1], u_raw + L])
        smt = np.vstack([sm[:-1], sm[:-1], sm])
        ust = np.concatenate([us[:-1] - L, us[:-1], us + L])
    else:
        rawt, urt, smt, ust = raw, u_raw, sm, us
    d_path = _local_distance(rawt[:, 0], rawt[:, 1], urt, smooth[:, 0], smooth[:, 1], u_smooth, window_m)
    qv = raw[:-1] if closed else raw
    d_vert = _local_distance(smt[:, 0], smt[:, 1], ust, qv[:, 0], qv[:, 1], u_raw[: len(qv)], window_m)
    return d_path, d_vert


def polyline_curvature_estimate(xy: np.ndarray, half_window_m: float = 5.0, closed: bool = False) -> np.ndarray:
    """Curvature of a polyline as the real road has it: the circle through the points ``half_window_m``
    before and after each resampled point (1 m spacing). Unlike a 3-vertex (Menger) estimate it does not
    blow up at short or kinked segments. Returns kappa [1/m] per resampled point."""
    pts = dedupe_polyline(xy, 0.05)
    if closed and np.hypot(*(pts[0] - pts[-1])) > 1e-6:
        pts = np.vstack([pts, pts[:1]])
    u = arc_length_of_points(pts)
    ug = np.arange(0.0, u[-1], 1.0)
    w = half_window_m
    if closed:
        ua, ub = (ug - w) % u[-1], (ug + w) % u[-1]
    else:
        ug = ug[(ug >= w) & (ug <= u[-1] - w)]
        ua, ub = ug - w, ug + w
    def at(q):
        return np.c_[np.interp(q, u, pts[:, 0]), np.interp(q, u, pts[:, 1])]
    a, b, c = at(ua), at(ug), at(ub)
    ab, bc, ca = b - a, c - b, a - c
    cross = ab[:, 0] * bc[:, 1] - ab[:, 1] * bc[:, 0]
    den = np.hypot(*ab.T) * np.hypot(*bc.T) * np.hypot(*ca.T)
    return 2.0 * cross / np.maximum(den, 1e-12)


@njit(cache=True)
def _local_foot(px, py, pu, qx, qy, qu, window):
    """Nearest point of the polyline p to each query point q, among the segments whose parameter range
    lies within ``window`` of qu (as :func:`_local_distance`). Returns (segment index, fraction along
    it in [0, 1], signed distance: > 0 when q is left of p's direction)."""
    n = len(qx)
    m = len(px) - 1
    seg = np.empty(n, np.int64)
    frac = np.empty(n)
    sdist = np.empty(n)
    j0 = 0
    for i in range(n):
        while j0 < m - 1 and pu[j0 + 1] < qu[i] - window:
            j0 += 1
        best = 1e300
        bj = j0
        bt = 0.0
        bsign = 1.0
        j = j0
        while j < m and pu[j] <= qu[i] + window:
            ax, ay = px[j], py[j]
            dx, dy = px[j + 1] - ax, py[j + 1] - ay
            l2 = dx * dx + dy * dy
            t = ((qx[i] - ax) * dx + (qy[i] - ay) * dy) / l2 if l2 > 0 else 0.0
            t = min(max(t, 0.0), 1.0)
            ex, ey = qx[i] - ax - t * dx, qy[i] - ay - t * dy
            d2 = ex * ex + ey * ey
            if d2 < best:
                best = d2
                bj = j
                bt = t
                bsign = 1.0 if dx * ey - dy * ex >= 0 else -1.0
            j += 1
        seg[i] = bj
        frac[i] = bt
        sdist[i] = bsign * math.sqrt(best)
    return seg, frac, sdist


def _tile_period(pts: np.ndarray, u: np.ndarray, L: float, closed: bool):
    """A closed polyline (``pts`` ends with its first point) tiled one period either side, so a local
    search by parameter wraps around the seam; open polylines are returned as they are."""
    if not closed:
        return pts, u
    return np.vstack([pts[:-1], pts[:-1], pts]), np.concatenate([u[:-1] - L, u[:-1], u + L])


def _difference_matrix(n: int, order: int, closed: bool):
    from scipy import sparse

    c = np.array([1.0])
    for _ in range(order):
        c = np.convolve(c, [1.0, -1.0])
    m = n if closed else n - order
    rows = np.repeat(np.arange(m), order + 1)
    cols = (np.arange(m)[:, None] + np.arange(order + 1)[None, :]).ravel()
    if closed:
        cols = cols % n
    return sparse.csr_matrix((np.tile(c, m), (rows, cols)), shape=(m, n))


def _interval_qp(P, g, A, lo, hi, max_iter: int = 80, rtol: float = 1e-9):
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


def _uniform_resample(S: np.ndarray, u_S: np.ndarray, closed: bool, h: float, L_raw: float):
    """Re-sample the curve through S (interpolating cubic spline by chord length) every ~h of arc.

    Returns points R, unit tangents T, discrete curvature kappa (turning angle / spacing, the quantity the
    second-difference model of :func:`corridor_smooth` linearises), the polyline parameter of each point
    and the spacing."""
    from scipy.interpolate import CubicSpline

    if closed:
        Sc = np.vstack([S, S[:1]])
        t = arc_length_of_points(Sc)
        cs = CubicSpline(t, Sc, bc_type="periodic")
        uc = np.concatenate([u_S, [L_raw]])
        m = max(int(round(t[-1] / h)), 8)
        tt = np.arange(m) * (t[-1] / m)
    else:
        t = arc_length_of_points(S)
        cs = CubicSpline(t, S, bc_type="not-a-knot")
        uc = u_S
        m = max(int(math.ceil(t[-1] / h)) + 1, 8)
        tt = np.linspace(0.0, t[-1], m)
    R = cs(tt)
    if closed:
        a, b = R - np.roll(R, 1, axis=0), np.roll(R, -1, axis=0) - R
    else:
        d = np.diff(R, axis=0)
        a, b = np.vstack([d[:1], d]), np.vstack([d, d[-1:]])
    la, lb = np.hypot(a[:, 0], a[:, 1]), np.hypot(b[:, 0], b[:, 1])
    turn = np.arctan2(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0], a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1])
    kappa = turn / (0.5 * (la + lb))
    T = a / la[:, None] + b / lb[:, None]
    T /= np.hypot(T[:, 0], T[:, 1])[:, None]
    return R, T, kappa, np.interp(tt, t, uc), float(tt[1] - tt[0])


# corridor smoother weights: J = int kappa'^2 ds + ALPHA int kappa^2 ds + BETA int e^2 ds (e: offset to the
# lane centre). ALPHA^-1/2 = 10 m and BETA^-1/6 = 20 m are length scales: the kappa^2 term rounds the
# curvature peak of a corner the corridor leaves free (so the path is no tighter than it must be), the
# centring term keeps long straights on the centre; both are too weak to react to the 5-15 m structure
# of polyline vertices, which only the corridor constraints see.
CORRIDOR_ALPHA_PM2 = 1e-2
CORRIDOR_CENTRING_M = 20.0


def corridor_smooth(ring: np.ndarray, u_raw: np.ndarray, S0: np.ndarray, u_S0: np.ndarray, closed: bool,
                    tol_m: float, h_m: float = 0.5, iterations: int = 4, window_m: float = 25.0):
    """Least-roughness curve within ``tol_m`` of the polyline ``ring`` (both ways), from a first curve S0.

    Each iteration re-samples the current curve every ``h_m`` (points R_i, left normals n_i, discrete
    curvature k_i) and solves for lateral offsets q_i (new points R_i + q_i n_i) the convex QP

        min  sum_i (Delta kappa_i)^2 / h + ALPHA h sum_i kappa_i^2 + BETA h sum_i (e_i + q_i)^2
        kappa_i = k_i + (q_{i-1} - 2 q_i + q_{i+1}) / h^2 + k_i^2 q_i      (linearised curvature)
        |e_i + q_i| <= tol                 (e_i: signed distance of R_i to the polyline)
        |q(s_j) - o_j| <= tol              (o_j: offset of polyline vertex j at its foot s_j, q interpolated)

    ``ring``/``u_raw``: polyline (closing vertex included when closed) and its chord parameter; u_S0: the
    parameter of each point of S0 (for the local, branch-safe distance search). Returns (S, u_S) on ~h_m
    spacing, or None if an iteration's QP did not converge.
    """
    from scipy import sparse

    L = float(u_raw[-1])
    rt, urt = _tile_period(ring, u_raw, L, closed)
    verts = ring[:-1] if closed else ring
    uv = u_raw[: len(verts)]
    nv = len(verts)
    S, u_S = S0, u_S0
    q_scale = max(tol_m, 1e-6)
    for it in range(iterations):
        R, T, kr, uR, h = _uniform_resample(S, u_S, closed, h_m, L)
        n = len(R)
        nrm = np.c_[-T[:, 1], T[:, 0]]
        _, _, e = _local_foot(rt[:, 0], rt[:, 1], urt, R[:, 0], R[:, 1], uR, window_m)
        Rc = np.vstack([R, R[:1]]) if closed else R
        uRc = np.concatenate([uR, [L]]) if closed else uR
        Rt, uRt = _tile_period(Rc, uRc, L, closed)
        seg, frac, o = _local_foot(Rt[:, 0], Rt[:, 1], uRt, verts[:, 0], verts[:, 1], uv, window_m)
        if closed:
            i0 = (seg - n) % n
            i1 = (i0 + 1) % n
        else:
            i0 = np.minimum(seg, n - 2)
            frac = np.where(seg > n - 2, 1.0, frac)
            i1 = i0 + 1
        V = sparse.csr_matrix((np.r_[1.0 - frac, frac], (np.r_[np.arange(nv), np.arange(nv)], np.r_[i0, i1])),
                              shape=(nv, n))
        A = sparse.vstack([sparse.identity(n, format="csr"), V]).tocsr()
        lo = np.r_[-tol_m - e, o - tol_m]
        hi = np.r_[tol_m - e, o + tol_m]
        D2 = _difference_matrix(n, 2, closed) / h ** 2
        if closed:
            M = (D2 + sparse.diags(kr ** 2)).tocsr()
            k0 = kr
        else:  # curvature at the interior points only
            M = (D2 + sparse.diags(kr[1:-1] ** 2, 1, shape=(n - 2, n))).tocsr()
            k0 = kr[1:-1]
        D1 = _difference_matrix(M.shape[0], 1, closed)
        DM = (D1 @ M).tocsr()
        beta = CORRIDOR_CENTRING_M ** -6.0
        P = (DM.T @ DM) / h + CORRIDOR_ALPHA_PM2 * h * (M.T @ M) + beta * h * sparse.identity(n)
        g = DM.T @ (D1 @ k0) / h + CORRIDOR_ALPHA_PM2 * h * (M.T @ k0) + beta * h * e
        q, nit = _interval_qp(P.tocsc(), np.asarray(g, float).ravel(), A, lo, hi)
        if nit < 0:
            return None
        S = R + q[:, None] * nrm
        u_S = uR
        if it >= 1 and float(np.abs(q).max()) < 0.01 * q_scale:
            break
    return S, u_S


def build_path(
    xy: np.ndarray,
    *,
    ds_m: float = 0.25,
    tol_m: float = 0.05,
    min_dist_m: float = 0.1,
    closed: bool = False,
    resample_m: float = 0.5,
    despike_deg: float = 150.0,
    min_radius_m: float | None = None,
    max_tol_m: float | None = None,
) -> ReferencePath:
    """Smooth reference path through a polyline (SUMO lane centres); see the module docstring.

    Steps: drop near-duplicates (``min_dist_m``) and back-tracking spikes (``despike_deg``); resample the
    polyline by chord length every ``resample_m``; a first smooth curve by a discrete smoothing spline
    (penalised least squares on third differences, periodic when ``closed``) whose strength is the largest
    that keeps the path within ``tol_m`` of the polyline *and* every polyline vertex within ``tol_m`` of
    the path (a local Hausdorff distance), found by bisection; then :func:`corridor_smooth`, the curve of
    least curvature roughness within the same tolerance (both ways), so a polyline corner becomes one
    smooth curve with no per-vertex curvature steps and no spikes. The result is interpolated by a cubic
    spline and sampled on a uniform arc-length grid of ``ds_m``; its deviation is measured on that grid
    and, should it exceed ``tol_m`` (linearisation, spline between samples), the corridor is narrowed and
    the smoothing repeated (the first curve is kept if that fails). If ``min_radius_m`` is given and the
    tightest radius is smaller, the tolerance is relaxed (x1.5 per try, up to ``max_tol_m``) and ``info``
    says so.

    ``info``: smoothing_max_dev_m (largest deviation to the lane centre, both ways), tol_m (used),
    tol_requested_m, tol_relaxed, smoother ("corridor", or "least-squares" if the corridor smoother was
    not used), max_abs_kappa_1pm, min_radius_m (tightest radius of the smoothed path),
    max_abs_dkappa_ds_1pm2, kappa_tv_per_km (total variation of kappa per km of path: the roughness),
    n_input_points, n_despiked, smoothing_lambda (log10, of the first curve).
    """
    pts = dedupe_polyline(xy, min_dist_m)
    pts, n_spikes = despike_polyline(pts, despike_deg)
    if closed and np.hypot(*(pts[0] - pts[-1])) < max(min_dist_m, 1e-6):
        pts = pts[:-1]
    if len(pts) < (3 if closed else 2) or arc_length_of_points(pts)[-1] < 4 * ds_m:
        raise ValueError(f"path needs at least {3 if closed else 2} distinct points and a length of "
                         f"{4 * ds_m:g} m, got {len(pts)} points")
    prob = _SmoothingProblem.of(pts, closed, ds_m, resample_m)
    tol_req = tol_m
    tol = tol_m
    max_tol = max_tol_m if max_tol_m is not None else tol_m
    while True:
        out = prob.smooth(tol)
        kmax = float(np.abs(out["kappa"]).max())
        if min_radius_m is None or 1.0 / max(kmax, 1e-12) >= min_radius_m or tol * 1.5 > max_tol + 1e-12:
            break
        tol *= 1.5
    grid = _path_grid(out, closed)
    info = _path_info(out, grid, closed, tol, tol_req, len(pts), n_spikes)
    return ReferencePath(out["ds"], grid, closed, info)


@dataclass(frozen=True, eq=False)
class _SmoothingProblem:
    """The polyline ``ring`` (closed: first point repeated at the end) of chord length ``u_raw``, its
    resampling ``P`` at ``u_g`` (spacing ``h``), and the difference penalty of the first smooth curve."""

    ring: np.ndarray
    u_raw: np.ndarray
    u_g: np.ndarray
    P: np.ndarray
    DtD: object  # sparse (n, n)
    scale: float
    closed: bool
    ds_m: float
    h: float

    @classmethod
    def of(cls, pts: np.ndarray, closed: bool, ds_m: float, resample_m: float) -> "_SmoothingProblem":
        ring = np.vstack([pts, pts[:1]]) if closed else pts
        u_raw = arc_length_of_points(ring)
        L = u_raw[-1]
        h = min(resample_m, max(2.0 * ds_m, 0.05))
        if closed:
            n = max(int(round(L / h)), 8)
            u_g = np.arange(n) * (L / n)
        else:
            n = max(int(math.ceil(L / h)) + 1, 8)
            u_g = np.linspace(0.0, L, n)
        P = np.c_[np.interp(u_g, u_raw, ring[:, 0]), np.interp(u_g, u_raw, ring[:, 1])]
        order = 3 if n > 8 else 2
        hh = (L / n) if closed else (L / (n - 1))
        # lambda is stated per metre^(2 order) so it does not depend on h
        return cls(ring, u_raw, u_g, P, _difference_penalty(n, order, closed), hh ** (2 * order), closed, ds_m, h)

    def fit(self, log_lam: float):
        """The discrete smoothing spline of strength 10^log_lam and its deviation (both ways) [m]."""
        from scipy import sparse
        from scipy.sparse.linalg import splu

        n = len(self.u_g)
        lam = 10.0 ** log_lam / self.scale
        S = splu((sparse.identity(n, format="csc") + lam * self.DtD).tocsc()).solve(self.P)
        dp, dv = hausdorff_local(self.ring, S, self.u_raw, self.u_g, self.closed)
        return S, max(float(dp.max()), float(dv.max()))

    def first_curve(self, tol: float):
        """The strongest smoothing spline within ``tol`` (bisection on log10 lambda)."""
        lo, hi = -12.0, 14.0
        S_best, log_lam = self.P.copy(), -math.inf
        S_lo, dev_lo = self.fit(lo)
        if dev_lo <= tol:
            S_best, log_lam = S_lo, lo
            for _ in range(26):
                mid = 0.5 * (lo + hi)
                S, dev = self.fit(mid)
                if dev <= tol:
                    lo, S_best, log_lam = mid, S, mid
                else:
                    hi = mid
                if hi - lo < 0.05:
                    break
        return S_best, log_lam

    def to_grid(self, S: np.ndarray, u_S: np.ndarray) -> dict:
        """Cubic spline through S re-sampled every ~ds_m of arc; deviation measured on that grid."""
        from scipy.interpolate import CubicSpline

        closed, ds_m, L = self.closed, self.ds_m, self.u_raw[-1]
        if closed:
            Sc = np.vstack([S, S[:1]])
            t = arc_length_of_points(Sc)
            cs = CubicSpline(t, Sc, bc_type="periodic")
        else:
            t = arc_length_of_points(S)
            cs = CubicSpline(t, S, bc_type="not-a-knot")
        uu = np.linspace(0.0, t[-1], int(max(4 * (t[-1] / ds_m), 4000)) + 1)
        d1 = cs(uu, 1)
        speed = np.hypot(d1[:, 0], d1[:, 1])
        s_dense = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(uu))])
        length = s_dense[-1]
        if closed:
            n_out = int(round(length / ds_m))
            ds_eff = length / n_out
        else:
            n_out = int(math.floor(length / ds_m)) + 1
            ds_eff = length / (n_out - 1)
        s_grid = np.arange(n_out) * ds_eff
        u_grid = np.interp(s_grid, s_dense, uu)
        pos, d1, d2 = cs(u_grid), cs(u_grid, 1), cs(u_grid, 2)
        kappa = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.power(d1[:, 0] ** 2 + d1[:, 1] ** 2, 1.5)
        u_of_grid = np.interp(u_grid, t, np.concatenate([u_S, [L]]) if closed else u_S)
        dp, dv = hausdorff_local(self.ring, pos, self.u_raw, u_of_grid, closed)
        return dict(pos=pos, d1=d1, kappa=kappa, ds=ds_eff, dev=max(float(dp.max()), float(dv.max())))

    def smooth(self, tol: float) -> dict:
        """The corridor smoother within ``tol`` (the corridor narrowed until the final grid is within it),
        or the first curve if that fails."""
        S1, log_lam = self.first_curve(tol)
        out = None
        tol_c = tol * 0.98
        for _ in range(4):  # narrow the corridor until the final grid is within tol
            res = corridor_smooth(self.ring, self.u_raw, S1, self.u_g, self.closed, tol_c, h_m=self.h)
            if res is None:
                break
            out = self.to_grid(*res)
            if out["dev"] <= tol:
                out["smoother"] = "corridor"
                break
            tol_c -= 1.5 * (out["dev"] - tol) + 0.02 * tol
            out = None
            if tol_c <= 0.25 * tol:
                break
        if out is None:
            out = self.to_grid(S1, self.u_g)
            out["smoother"] = "least-squares"
        out["log_lam"] = log_lam
        return out


def _path_grid(out: dict, closed: bool) -> np.ndarray:
    """The :class:`PathCol` grid of a smoothed curve (friction 1, half width 1.75 m until the caller
    fills the lanes' values)."""
    pos, d1, kappa, ds_eff = out["pos"], out["d1"], out["kappa"], out["ds"]
    psi = np.unwrap(np.arctan2(d1[:, 1], d1[:, 0]))
    grid = np.zeros((N_PATH_COLS, len(kappa)))
    grid[PathCol.X_M] = pos[:, 0]
    grid[PathCol.Y_M] = pos[:, 1]
    grid[PathCol.PSI_RAD] = psi
    grid[PathCol.KAPPA_1PM] = kappa
    if closed:
        grid[PathCol.DKAPPA_DS_1PM2] = (np.roll(kappa, -1) - np.roll(kappa, 1)) / (2 * ds_eff)
    else:
        grid[PathCol.DKAPPA_DS_1PM2] = np.gradient(kappa, ds_eff)
    grid[PathCol.MU] = 1.0
    grid[PathCol.HALF_WIDTH_M] = 1.75
    return grid


def _path_info(out: dict, grid: np.ndarray, closed: bool, tol: float, tol_req: float, n_points: int,
               n_spikes: int) -> dict:
    """``ReferencePath.info`` of a smoothed path (see :func:`build_path`)."""
    kappa, ds_eff = grid[PathCol.KAPPA_1PM], out["ds"]
    kmax = float(np.abs(kappa).max())
    dk = np.diff(np.concatenate([kappa, kappa[:1]]) if closed else kappa)
    length = len(kappa) * ds_eff if closed else (len(kappa) - 1) * ds_eff
    return {
        "smoothing_max_dev_m": out["dev"],
        "tol_m": tol,
        "tol_requested_m": tol_req,
        "tol_relaxed": bool(tol > tol_req + 1e-12),
        "smoother": out["smoother"],
        "max_abs_kappa_1pm": kmax,
        "min_radius_m": 1.0 / max(kmax, 1e-12),
        "max_abs_dkappa_ds_1pm2": float(np.abs(grid[PathCol.DKAPPA_DS_1PM2]).max()),
        "kappa_tv_per_km": float(np.abs(dk).sum() / max(length, 1e-9) * 1000.0),
        "n_input_points": int(n_points),
        "n_despiked": int(n_spikes),
        "smoothing_lambda": out["log_lam"],
    }


def arc_length_of_points(xy: np.ndarray) -> np.ndarray:
    """Cumulative chord length of a polyline [m]."""
    xy = np.asarray(xy, float)
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])


def circle_path(radius_m: float, length_m: float, ds_m: float = 0.25, left: bool = True) -> ReferencePath:
    """Analytic constant-curvature path starting at the origin heading +x (tests, offline runs)."""
    s = np.arange(int(length_m / ds_m) + 1) * ds_m
    k = (1.0 if left else -1.0) / radius_m
    psi = k * s
    grid = np.zeros((N_PATH_COLS, len(s)))
    grid[PathCol.X_M] = np.sin(psi) / k
    grid[PathCol.Y_M] = (1 - np.cos(psi)) / k
    grid[PathCol.PSI_RAD] = psi
    grid[PathCol.KAPPA_1PM] = k
    grid[PathCol.MU] = 1.0
    grid[PathCol.HALF_WIDTH_M] = 1.75
    return ReferencePath(ds_m, grid, False, {"kind": "circle", "radius_m": radius_m})


def straight_path(length_m: float, ds_m: float = 0.25) -> ReferencePath:
    """Straight path along +x from the origin."""
    s = np.arange(int(length_m / ds_m) + 1) * ds_m
    grid = np.zeros((N_PATH_COLS, len(s)))
    grid[PathCol.X_M] = s
    grid[PathCol.MU] = 1.0
    grid[PathCol.HALF_WIDTH_M] = 1.75
    return ReferencePath(ds_m, grid, False, {"kind": "straight"})
