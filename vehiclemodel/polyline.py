"""Polyline toolkit: the geometry of ordered point lists (lane centres, smoothed curves, designed tracks).

Pure numpy (and numba for the local nearest-point search); every length is in metres. A polyline is an
``(n, 2)`` array of x, y [m] in driving order; its *chord parameter* ``u`` is the cumulative chord length
(:func:`arc_length_of_points`). Comparisons between two polylines are *local*: a point is compared only
with the segments whose parameter lies within a window of its own, so a route that passes near itself (a
self-crossing loop, the two carriageways of a hairpin) is never matched to the wrong branch.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


def arc_length_of_points(xy: np.ndarray) -> np.ndarray:
    """Cumulative chord length of a polyline: its chord parameter.

    Parameters
    ----------
    xy : array_like, shape (n, 2)
        Polyline [m].

    Returns
    -------
    numpy.ndarray, shape (n,)
        0 at the first vertex, then the running sum of the chord lengths [m].
    """
    xy = np.asarray(xy, float)
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])



def resample_polyline(xy: np.ndarray, step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The polyline with points added so no gap exceeds ``step_m`` (its own vertices kept).

    Parameters
    ----------
    xy : numpy.ndarray, shape (n, 2)
        Polyline [m].
    step_m : float
        Largest spacing of the added points along the chords [m].

    Returns
    -------
    points : numpy.ndarray, shape (k, 2)
        The vertices and the evenly spaced points between them, in order [m].
    u : numpy.ndarray, shape (k,)
        Their chord parameter, the same as the input's at its vertices [m].
    """
    s = arc_length_of_points(xy)
    n = max(2, int(math.ceil(s[-1] / step_m)) + 1)
    sq = np.unique(np.concatenate((np.linspace(0.0, s[-1], n), s)))
    return np.column_stack((np.interp(sq, s, xy[:, 0]), np.interp(sq, s, xy[:, 1]))), sq


def dedupe_polyline(xy: np.ndarray, min_dist_m: float = 0.1) -> np.ndarray:
    """Drop points closer than ``min_dist_m`` to the last kept point (keeps the last input point).

    Parameters
    ----------
    xy : array_like, shape (n, 2)
        Polyline [m].
    min_dist_m : float
        Smallest distance between kept points [m].

    Returns
    -------
    numpy.ndarray, shape (k, 2)
        The kept points, in order [m].
    """
    xy = np.asarray(xy, dtype=float)
    keep = [0]
    for i in range(1, len(xy)):
        if np.hypot(*(xy[i] - xy[keep[-1]])) >= min_dist_m:
            keep.append(i)
    if keep[-1] != len(xy) - 1 and np.hypot(*(xy[-1] - xy[keep[-1]])) > 1e-9:
        keep[-1] = len(xy) - 1
    return xy[keep]


def polyline_distance(px: np.ndarray, py: np.ndarray, qx: np.ndarray, qy: np.ndarray) -> np.ndarray:
    """Distance of each point q to the polyline p (brute force over all segments, in chunks).

    Parameters
    ----------
    px, py : numpy.ndarray, shape (n,)
        Polyline vertices [m].
    qx, qy : numpy.ndarray, shape (k,)
        Query points [m].

    Returns
    -------
    numpy.ndarray, shape (k,)
        Distance of every query point to the nearest segment [m].
    """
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
    out of order; a smooth path cannot follow them.

    Parameters
    ----------
    xy : array_like, shape (n, 2)
        Polyline [m].
    max_turn_deg : float
        A vertex where the direction turns by more than this is dropped [deg].

    Returns
    -------
    points : numpy.ndarray, shape (k, 2)
        The cleaned polyline [m].
    dropped : int
        Vertices dropped.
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
    the right branch where a route passes near itself): |signed distance| of :func:`local_foot`."""
    return np.abs(local_foot(px, py, pu, qx, qy, qu, window)[2])




def hausdorff_local(raw: np.ndarray, smooth: np.ndarray, u_raw: np.ndarray, u_smooth: np.ndarray,
                    closed: bool, window_m: float = 25.0) -> tuple[np.ndarray, np.ndarray]:
    """Distances both ways between a polyline and a curve that follows it, compared locally by chord
    parameter (:func:`local_foot`).

    Parameters
    ----------
    raw : numpy.ndarray, shape (n, 2)
        The polyline, with the closing vertex (equal to the first) if ``closed`` [m].
    smooth : numpy.ndarray, shape (k, 2)
        The curve's points (without a closing point) [m].
    u_raw, u_smooth : numpy.ndarray
        Their parameters on a common scale (the polyline's chord parameter) [m].
    closed : bool
        Both are closed loops (the search wraps around the seam).
    window_m : float
        Parameter search window [m].

    Returns
    -------
    d_path : numpy.ndarray, shape (k,)
        Distance of every curve point to the polyline [m].
    d_vert : numpy.ndarray
        Distance of every polyline vertex to the curve [m].
    """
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


def polyline_deviation_m(xy: np.ndarray, ref_xy: np.ndarray, window_m: float = 10.0) -> np.ndarray:
    """Distance of each point of an ordered polyline ``xy`` to an ordered reference polyline.

    Each point is compared only with the reference segments whose chord parameter lies within
    ``window_m`` of the point's own (:func:`local_foot`), so a track that crosses itself is not matched
    to the wrong branch.

    Parameters
    ----------
    xy, ref_xy : numpy.ndarray, shapes (n, 2) and (m, 2)
        Polylines that start at the same place and run the same way [m].
    window_m : float
        Chord-parameter search window [m].

    Returns
    -------
    numpy.ndarray, shape (n,)
        Distance of every point of ``xy`` to ``ref_xy`` [m].
    """
    xy, ref_xy = np.asarray(xy, float), np.asarray(ref_xy, float)
    return _local_distance(ref_xy[:, 0], ref_xy[:, 1], arc_length_of_points(ref_xy), xy[:, 0], xy[:, 1],
                           arc_length_of_points(xy), window_m)


def polyline_curvature_estimate(xy: np.ndarray, half_window_m: float = 5.0, closed: bool = False) -> np.ndarray:
    """Curvature of a polyline as the real road has it: the circle through the points ``half_window_m``
    before and after each resampled point (1 m spacing). Unlike a 3-vertex (Menger) estimate it does not
    blow up at short or kinked segments.

    Parameters
    ----------
    xy : array_like, shape (n, 2)
        Polyline [m].
    half_window_m : float
        Distance along the polyline to the circle's outer points [m].
    closed : bool
        The polyline is a loop (the window wraps).

    Returns
    -------
    numpy.ndarray
        kappa per resampled point, left turn positive [1/m] (open: only where the whole window fits).
    """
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
def local_foot(px, py, pu, qx, qy, qu, window):
    """Nearest point of the polyline p to each query point q, among the segments whose parameter range
    lies within ``window`` of qu.

    Parameters
    ----------
    px, py, pu : numpy.ndarray, shape (n,)
        Polyline vertices [m] and their parameter (increasing) [m].
    qx, qy, qu : numpy.ndarray, shape (k,)
        Query points [m] and their parameter (increasing: the search window only moves forward) [m].
    window : float
        Parameter search window [m].

    Returns
    -------
    seg : numpy.ndarray of int, shape (k,)
        Segment index of the nearest point.
    frac : numpy.ndarray, shape (k,)
        Its fraction along the segment, in [0, 1].
    sdist : numpy.ndarray, shape (k,)
        Signed distance [m], > 0 when q is left of p's direction.
    """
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




def tile_period(pts: np.ndarray, u: np.ndarray, L: float, closed: bool):
    """A closed polyline tiled one period either side, so a local search by parameter wraps around the
    seam; open polylines are returned as they are.

    Parameters
    ----------
    pts : numpy.ndarray, shape (n, 2)
        Polyline [m]; closed: it ends with its first point.
    u : numpy.ndarray, shape (n,)
        Its parameter [m].
    L : float
        Period (the closed polyline's length) [m].
    closed : bool
        Tile it or not.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        Points [m] and parameters [m], from u - L to u + L when closed.
    """
    if not closed:
        return pts, u
    return np.vstack([pts[:-1], pts[:-1], pts]), np.concatenate([u[:-1] - L, u[:-1], u + L])

