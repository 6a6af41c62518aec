"""Reference path: a smooth curve sampled on a uniform arc-length grid, and projection onto it.

A :class:`ReferencePath` holds its curve as rows of one array (:class:`PathCol`: x, y, heading psi,
curvature kappa, d kappa/ds, friction, speed profile, half lane width) sampled at s_k = k ds. The hot-path
functions (:func:`path_interp`, :func:`interp_index`, :func:`path_pose`, :func:`project_point`) are
compiled with numba and called by the simulation kernel every control step. A path is built from a
polyline by :func:`vehiclemodel.smoother.build_path`; :func:`circle_path` and :func:`straight_path` are
analytic paths for tests and offline runs.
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

    Attributes
    ----------
    ds_m : float
        Grid spacing in arc length [m].
    grid : numpy.ndarray, shape (N_PATH_COLS, n)
        The rows of :class:`PathCol` at s_k = k ds (units in the row names).
    closed : bool
        A circuit: the point after the last is the first.
    info : dict
        How the path was made (see :func:`vehiclemodel.smoother.build_path`).
    """

    ds_m: float
    grid: np.ndarray  # shape (N_PATH_COLS, n)
    closed: bool = False
    info: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        """Number of grid points."""
        return self.grid.shape[1]

    @property
    def length_m(self) -> float:
        """Path length [m]: (n - 1) ds open, n ds closed."""
        return (self.n - 1) * self.ds_m if not self.closed else self.n * self.ds_m

    @property
    def s_m(self) -> np.ndarray:
        """Arc length of every grid point, k ds [m]."""
        return np.arange(self.n) * self.ds_m

    def col(self, c: PathCol) -> np.ndarray:
        """Row ``c`` of the grid (a view, in the row's unit).

        Parameters
        ----------
        c : PathCol
            The row.

        Returns
        -------
        numpy.ndarray, shape (n,)
            Its values at every grid point.
        """
        return self.grid[c]

    def at(self, s_m: float, c: PathCol) -> float:
        """Row ``c`` interpolated linearly at arc length ``s_m`` (see :func:`path_interp`).

        Parameters
        ----------
        s_m : float
            Arc length [m] (wrapped on a closed path, clamped or extrapolated on an open one).
        c : PathCol
            The row.

        Returns
        -------
        float
            The value, in the row's unit.
        """
        return float(path_interp(self.grid, self.ds_m, self.closed, float(s_m), int(c)))

    def with_column(self, c: PathCol, values: np.ndarray) -> "ReferencePath":
        """A copy of the path with row ``c`` replaced.

        Parameters
        ----------
        c : PathCol
            The row.
        values : float or numpy.ndarray, shape (n,)
            New values in the row's unit (a scalar fills the row).

        Returns
        -------
        ReferencePath
            The new path (grid and info copied).
        """
        g = self.grid.copy()
        g[c] = np.broadcast_to(values, (self.n,))
        return ReferencePath(self.ds_m, g, self.closed, dict(self.info))

    def pose(self, s_m: float, e_y_m: float, e_psi_rad: float) -> tuple[float, float, float]:
        """Global CG pose of a Frenet state (see :func:`path_pose`).

        Parameters
        ----------
        s_m : float
            Arc length [m].
        e_y_m : float
            Lateral offset, > 0 left of the path [m].
        e_psi_rad : float
            Heading error [rad].

        Returns
        -------
        (float, float, float)
            x [m], y [m], psi [rad].
        """
        return path_pose(self.grid, self.ds_m, self.closed, s_m, e_y_m, e_psi_rad)

    def project(self, x_m: float, y_m: float, s_hint_m: float | None = None, window_m: float = 30.0):
        """Project a point onto the path (see :func:`project_point`).

        With ``s_hint_m`` only the part of the path within ``window_m`` of the hint is searched, which
        keeps the projection on the right branch where the path passes near itself; without a hint
        the nearest point of the whole path is used.

        Parameters
        ----------
        x_m, y_m : float
            The point [m].
        s_hint_m : float, optional
            Arc length near which to search [m].
        window_m : float
            Half-width of the searched stretch around the hint [m].

        Returns
        -------
        (float, float, float, float)
            s [m], e_y [m] (> 0 left of the path), the path's heading psi [rad] and curvature kappa
            [1/m] there.
        """
        return project_point(self.grid, self.ds_m, self.closed, float(x_m), float(y_m),
                             -1.0 if s_hint_m is None else float(s_hint_m), float(window_m))


@njit(cache=True, error_model="numpy")
def path_interp(grid, ds, closed, s, c):
    """Linear interpolation of row ``c`` of the uniform grid at arc length s.

    Parameters
    ----------
    grid : numpy.ndarray, shape (N_PATH_COLS, n)
        :attr:`ReferencePath.grid`.
    ds : float
        Grid spacing [m].
    closed : bool
        Wrap s modulo n ds (the unwrapped heading gains the total turning at the seam).
    s : float
        Arc length [m].
    c : int
        Row (:class:`PathCol`).

    Returns
    -------
    float
        The value in the row's unit. Beyond the ends of an open path x, y and psi are extrapolated
        along the end segment, the other rows held.
    """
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
    """Grid indices and fraction for linear interpolation at arc length s.

    Parameters
    ----------
    ds : float
        Grid spacing [m].
    n : int
        Number of grid points.
    closed : bool
        Wrap s modulo n ds.
    s : float
        Arc length [m].

    Returns
    -------
    (int, int, float)
        i, j (= i + 1, or 0 at a closed path's seam) and the fraction f in [0, 1): value = g_i + f (g_j -
        g_i). Open paths hold the end values beyond the ends (f clipped to [0, 1]).
    """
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
    """CG pose from Frenet coordinates: X = x_p - e_y sin psi_p, Y = y_p + e_y cos psi_p, psi = psi_p + e_psi.

    Parameters
    ----------
    grid, ds, closed
        The path, as for :func:`path_interp` (ds [m]).
    s : float
        Arc length [m].
    e_y : float
        Lateral offset, > 0 left [m].
    e_psi : float
        Heading error [rad].

    Returns
    -------
    (float, float, float)
        X [m], Y [m], psi [rad].
    """
    xp = path_interp(grid, ds, closed, s, 0)
    yp = path_interp(grid, ds, closed, s, 1)
    pp = path_interp(grid, ds, closed, s, 2)
    return xp - e_y * math.sin(pp), yp + e_y * math.cos(pp), pp + e_psi


@njit(cache=True, error_model="numpy")
def project_point(grid, ds, closed, x, y, s_hint, window):
    """Nearest point on the piecewise-linear grid polyline; see :meth:`ReferencePath.project`.

    Parameters
    ----------
    grid, ds, closed
        The path, as for :func:`path_interp` (ds [m]).
    x, y : float
        The point [m].
    s_hint : float
        Search only within ``window`` of this arc length [m]; negative: the whole path.
    window : float
        Half-width of the searched stretch [m].

    Returns
    -------
    (float, float, float, float)
        s [m], signed distance e_y [m] (> 0 left), heading psi [rad] and curvature kappa [1/m] at s.
    """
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


def circle_path(radius_m: float, length_m: float, ds_m: float = 0.25, left: bool = True) -> ReferencePath:
    """Analytic constant-curvature path starting at the origin heading +x (tests, offline runs).

    Parameters
    ----------
    radius_m : float
        Radius [m].
    length_m : float
        Length [m] (rounded down to whole grid steps).
    ds_m : float
        Grid spacing [m].
    left : bool
        Turn left (kappa = +1/R) or right (-1/R).

    Returns
    -------
    ReferencePath
        Friction 1, half width 1.75 m, no speed profile (0 m/s).
    """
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
    """Straight path along +x from the origin.

    Parameters
    ----------
    length_m : float
        Length [m] (rounded down to whole grid steps).
    ds_m : float
        Grid spacing [m].

    Returns
    -------
    ReferencePath
        Friction 1, half width 1.75 m, no speed profile (0 m/s).
    """
    s = np.arange(int(length_m / ds_m) + 1) * ds_m
    grid = np.zeros((N_PATH_COLS, len(s)))
    grid[PathCol.X_M] = s
    grid[PathCol.MU] = 1.0
    grid[PathCol.HALF_WIDTH_M] = 1.75
    return ReferencePath(ds_m, grid, False, {"kind": "straight"})
