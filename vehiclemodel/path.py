"""Reference path: a smooth curve sampled on a uniform arc-length grid, and projection onto it.

The path is built from a polyline (for instance SUMO lane centres joined along a route):

1. drop points closer than ``min_dist_m`` to their predecessor (SUMO shapes repeat junction points);
2. fit a parametric smoothing spline x(u), y(u) (cubic, ``scipy.interpolate.splprep``), u = chord length;
   the smoothing factor is reduced until the spline stays within ``tol_m`` of every input point;
3. re-sample on a uniform arc-length grid of spacing ``ds_m``, giving x(s), y(s), heading psi(s) and
   curvature kappa(s) = (x'y'' - y'x'') / (x'^2 + y'^2)^(3/2)  [1/m, left turn positive].

Everything in here is pure numpy/scipy (and numba for the hot-path interpolation): no SUMO.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np
from numba import njit
from scipy import interpolate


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


@njit(cache=True)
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


@njit(cache=True)
def path_pose(grid, ds, closed, s, e_y, e_psi):
    """CG pose from Frenet coordinates: X = x_p - e_y sin psi_p, Y = y_p + e_y cos psi_p, psi = psi_p + e_psi."""
    xp = path_interp(grid, ds, closed, s, 0)
    yp = path_interp(grid, ds, closed, s, 1)
    pp = path_interp(grid, ds, closed, s, 2)
    return xp - e_y * math.sin(pp), yp + e_y * math.cos(pp), pp + e_psi


@njit(cache=True)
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


def build_path(
    xy: np.ndarray,
    *,
    ds_m: float = 0.25,
    tol_m: float = 0.05,
    min_dist_m: float = 0.1,
    closed: bool = False,
    resample_m: float = 1.0,
) -> ReferencePath:
    """Smooth reference path through a polyline; see the module docstring.

    Parameters
    ----------
    xy : (n, 2) array
        Polyline vertices [m].
    ds_m : float
        Output grid spacing [m].
    tol_m : float
        Largest allowed distance of the smooth path from the input polyline [m].
    min_dist_m : float
        Near-duplicate threshold [m].
    closed : bool
        Periodic spline for a closed circuit.
    resample_m : float
        The polyline is first resampled at this spacing [m] so the spline sees evenly spaced points.
    """
    pts = dedupe_polyline(xy, min_dist_m)
    if closed and np.hypot(*(pts[0] - pts[-1])) < max(min_dist_m, 1e-6):
        pts = pts[:-1]
    if len(pts) < 4:
        raise ValueError(f"path needs at least 4 distinct points, got {len(pts)}")
    ring = np.vstack([pts, pts[:1]]) if closed else pts
    # keep every vertex (resampling along chords would pull a coarse arc inwards) and subdivide only
    # long segments, so the spline cannot overshoot across a long straight
    xs, ys, ws = [ring[0, 0]], [ring[0, 1]], [1.0]
    for a, b in zip(ring[:-1], ring[1:]):
        n_sub = max(int(math.ceil(np.hypot(*(b - a)) / (3.0 * resample_m))), 1)
        for k in range(1, n_sub + 1):
            xs.append(a[0] + (b[0] - a[0]) * k / n_sub)
            ys.append(a[1] + (b[1] - a[1]) * k / n_sub)
            ws.append(1.0 if k == n_sub else 0.2)  # chord points only guide, vertices anchor
    xr, yr, wr = np.array(xs), np.array(ys), np.array(ws)
    if closed:
        xr, yr, wr = xr[:-1], yr[:-1], wr[:-1]
    u_raw = arc_length_of_points(ring)
    u_rs = arc_length_of_points(np.c_[xr, yr])

    sigma = tol_m / 10.0  # start gentle: a large sigma lets the spline wander within tol and bends kappa
    tck = None
    dev = np.inf
    for _ in range(12):
        smooth = float(np.sum(wr * wr)) * sigma * sigma
        tck, _u = interpolate.splprep([xr, yr], w=wr, u=u_rs if not closed else None, s=smooth, k=3,
                                      per=1 if closed else 0, quiet=2)
        uu = np.linspace(tck[0][0], tck[0][-1], max(4 * len(xr), 2000))
        sx, sy = interpolate.splev(uu, tck)
        dev = float(polyline_distance(np.asarray(sx), np.asarray(sy), xr, yr).max())
        if dev <= tol_m:
            break
        sigma *= 0.5
    # arc-length reparametrisation on a dense parameter grid
    u0, u1 = tck[0][0], tck[0][-1]
    uu = np.linspace(u0, u1, int(max(8 * (u_raw[-1] / ds_m), 4000)) + 1)
    dx, dy = interpolate.splev(uu, tck, der=1)
    speed = np.hypot(dx, dy)
    s_dense = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(uu))])
    length = s_dense[-1]
    if closed:
        n = int(round(length / ds_m))
        ds_eff = length / n
        s_grid = np.arange(n) * ds_eff
    else:
        n = int(math.floor(length / ds_m)) + 1
        ds_eff = length / (n - 1)
        s_grid = np.arange(n) * ds_eff
    u_grid = np.interp(s_grid, s_dense, uu)
    x, y = interpolate.splev(u_grid, tck)
    d1x, d1y = interpolate.splev(u_grid, tck, der=1)
    d2x, d2y = interpolate.splev(u_grid, tck, der=2)
    psi = np.unwrap(np.arctan2(d1y, d1x))
    kappa = (d1x * d2y - d1y * d2x) / np.power(d1x * d1x + d1y * d1y, 1.5)
    grid = np.zeros((N_PATH_COLS, len(s_grid)))
    grid[PathCol.X_M] = x
    grid[PathCol.Y_M] = y
    grid[PathCol.PSI_RAD] = psi
    grid[PathCol.KAPPA_1PM] = kappa
    grid[PathCol.DKAPPA_DS_1PM2] = np.gradient(kappa, ds_eff)
    grid[PathCol.MU] = 1.0
    grid[PathCol.HALF_WIDTH_M] = 1.75
    info = {"smoothing_max_dev_m": dev, "tol_m": tol_m, "n_input_points": int(len(pts))}
    return ReferencePath(ds_eff, grid, closed, info)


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
