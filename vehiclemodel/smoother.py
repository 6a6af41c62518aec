"""The smoother: a reference path built from a polyline (SUMO lane centres joined along a route).

:func:`build_path` makes a :class:`~vehiclemodel.path.ReferencePath` from a polyline in four steps:

1. drop points closer than ``min_dist_m`` to their predecessor (SUMO shapes repeat junction points) and
   back-tracking spikes;
2. a first smooth curve: penalised least squares on third differences of the polyline resampled every
   0.5 m, the strength the largest (bisection) that keeps it within ``tol_m`` of the polyline;
3. the *corridor smoother*: starting from that curve, the curve of least curvature roughness
   (integral of (d kappa/ds)^2, plus a little kappa^2 and a weak pull to the lane centre) such that every
   point of it lies within ``tol_m`` of the polyline and every polyline vertex within ``tol_m`` of it.
   It is a convex quadratic programme in the lateral offset to the current curve (interior point,
   banded: :func:`vehiclemodel.interval_qp.interval_qp`), re-linearised a few times. Unlike a
   least-squares fit it does not follow the polyline's vertices: an OSM corner made of 8 m chords
   becomes one smooth curve (deviating from the chords by their sagitta, which the tolerance allows)
   instead of a curvature staircase with a step per vertex;
4. an interpolating cubic spline through that curve, re-sampled on a uniform arc-length grid of spacing
   ``ds_m``, giving x(s), y(s), heading psi(s) and curvature
   kappa(s) = (x'y'' - y'x'') / (x'^2 + y'^2)^(3/2)  [1/m, left turn positive].

Everything in here is pure numpy/scipy: no SUMO. The polyline geometry it uses is
:mod:`vehiclemodel.polyline`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .interval_qp import interval_qp
from .path import N_PATH_COLS, PathCol, ReferencePath
from .polyline import (
    arc_length_of_points,
    dedupe_polyline,
    despike_polyline,
    hausdorff_local,
    local_foot,
    tile_period,
)


def _difference_penalty(n: int, order: int, closed: bool):
    """D' D of the order-th difference matrix (sparse, CSC)."""
    d = _difference_matrix(n, order, closed)
    return (d.T @ d).tocsc()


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

    Parameters
    ----------
    ring : numpy.ndarray, shape (n, 2)
        The polyline, closing vertex included when closed [m].
    u_raw : numpy.ndarray, shape (n,)
        Its chord parameter [m].
    S0 : numpy.ndarray, shape (k, 2)
        The first curve [m].
    u_S0 : numpy.ndarray, shape (k,)
        The polyline parameter of each point of S0 (for the local, branch-safe distance search) [m].
    closed : bool
        A loop.
    tol_m : float
        Corridor half-width [m].
    h_m : float
        Re-sampling step [m].
    iterations : int
        Re-linearisations at most (stops early once the offsets are below 1 % of ``tol_m``).
    window_m : float
        Parameter search window of the distance computations [m].

    Returns
    -------
    (numpy.ndarray, numpy.ndarray) or None
        The curve's points S [m] on ~h_m spacing and their polyline parameter u_S [m], or None if an
        iteration's QP (:func:`vehiclemodel.interval_qp.interval_qp`) did not converge.
    """
    from scipy import sparse

    L = float(u_raw[-1])
    rt, urt = tile_period(ring, u_raw, L, closed)
    verts = ring[:-1] if closed else ring
    uv = u_raw[: len(verts)]
    nv = len(verts)
    S, u_S = S0, u_S0
    q_scale = max(tol_m, 1e-6)
    for it in range(iterations):
        R, T, kr, uR, h = _uniform_resample(S, u_S, closed, h_m, L)
        n = len(R)
        nrm = np.c_[-T[:, 1], T[:, 0]]
        _, _, e = local_foot(rt[:, 0], rt[:, 1], urt, R[:, 0], R[:, 1], uR, window_m)
        Rc = np.vstack([R, R[:1]]) if closed else R
        uRc = np.concatenate([uR, [L]]) if closed else uR
        Rt, uRt = tile_period(Rc, uRc, L, closed)
        seg, frac, o = local_foot(Rt[:, 0], Rt[:, 1], uRt, verts[:, 0], verts[:, 1], uv, window_m)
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
        q, nit = interval_qp(P.tocsc(), np.asarray(g, float).ravel(), A, lo, hi)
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

    Parameters
    ----------
    xy : array_like, shape (n, 2)
        The polyline (lane centres) [m].
    ds_m : float
        Spacing of the output grid [m] (adjusted to fit the length exactly).
    tol_m : float
        Largest deviation from the polyline, both ways [m].
    min_dist_m : float
        Points closer than this to their predecessor are dropped [m].
    closed : bool
        A circuit (the last point connects to the first; periodic spline).
    resample_m : float
        Resampling step of the polyline for the first curve and the corridor [m].
    despike_deg : float
        Vertices where the polyline turns by more than this are dropped [deg].
    min_radius_m : float, optional
        Relax the tolerance while the tightest radius is below this [m].
    max_tol_m : float, optional
        The most the tolerance may be relaxed to [m] (default ``tol_m``: not relaxed).

    Returns
    -------
    ReferencePath
        Friction 1 and half width 1.75 m until the caller fills the lanes' values. ``info``:
        smoothing_max_dev_m (largest deviation to the lane centre, both ways) [m], tol_m (used) [m],
        tol_requested_m [m], tol_relaxed, smoother ("corridor", or "least-squares" if the corridor
        smoother was not used), max_abs_kappa_1pm [1/m], min_radius_m (tightest radius of the smoothed
        path) [m], max_abs_dkappa_ds_1pm2 [1/m²], kappa_tv_per_km (total variation of kappa per km of
        path: the roughness) [1/m per km], n_input_points, n_despiked, smoothing_lambda (log10, of the
        first curve).

    Raises
    ------
    ValueError
        Fewer than 2 (closed: 3) distinct points or a length under 4 ``ds_m``.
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


