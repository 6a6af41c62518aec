"""The designed lane-0 centreline of the paper track and its edge list (pure numpy).

Track
-----
Track arc length ``s_m`` runs along the **lane-0 centreline** (the rightmost lane, the ego's
reference). It is ``s_m = s_ref + start_s_m``: a straight lead-in of ``start_s_m`` (30 m) puts the
paper's ``t = 0`` at ``s_m = start_s_m``, and a straight tail of ``tail_m`` (600 m) at 120 km/h
follows the 90 s point. The road is one-way with 2 lanes of 3.5 m; edges use ``spreadType="center"``
so each edge shape is the road centre, offset ``(n_lanes - 1) * lane_width / 2`` = 1.75 m to the left
of the lane-0 centreline.


The centreline ``x' = cos psi``, ``y' = sin psi`` (eq. P4) is integrated by a 6-point Gauss-Legendre
rule on each sample interval; samples are spaced ``min(max_spacing_m, sqrt(8 sagitta_tol_m / |kappa|))``
and include every edge split and curvature knot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .profiles import (
    DEFAULT_SPEC,
    KMH_TO_MPS,
    EdgeSpec,
    TrackSpec,
    curvature_knots_s_m,
    s_ref_m,
    speed_pieces,
    t_of_s_ref_s,
    track_heading_rad,
    track_kappa_1pm,
)

_GL_X, _GL_W = np.polynomial.legendre.leggauss(6)


@dataclass(frozen=True, slots=True, kw_only=True)
class TrackDesign:
    """Designed lane-0 centreline and edge list.

    Attributes
    ----------
    spec : TrackSpec
        What it was made from.
    s_m, x_m, y_m, psi_rad, kappa_1pm : numpy.ndarray
        Samples of the lane-0 centreline: arc length, ENU position, heading, curvature [m, rad, 1/m].
    t_ref_s : numpy.ndarray
        Paper time at each sample, ``t(s_m - start_s_m)`` [s].
    edges : tuple of EdgeSpec
        Edges in driving order.
    edge_sample_index : tuple of (int, int)
        For each edge, the first and last sample index (inclusive) of its stretch.
    """

    spec: TrackSpec
    s_m: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    psi_rad: np.ndarray
    kappa_1pm: np.ndarray
    t_ref_s: np.ndarray
    edges: tuple[EdgeSpec, ...]
    edge_sample_index: tuple[tuple[int, int], ...]

    @property
    def length_m(self) -> float:
        """Designed lane-0 length of the whole track [m]."""
        return float(self.s_m[-1] - self.s_m[0])

    @property
    def start_s_m(self) -> float:
        """Track arc length of the paper's t = 0 point [m]."""
        return self.spec.start_s_m

    @property
    def edge_ids(self) -> list[str]:
        """Edge ids in driving order."""
        return [e.edge_id for e in self.edges]

    def edge_offset_m(self) -> float:
        """Left offset of the edge shape (road centre, spreadType center) from lane 0 [m]."""
        return 0.5 * (self.spec.n_lanes - 1) * self.spec.lane_width_m

    def edge_shape_xy(self, k: int) -> np.ndarray:
        """Edge shape of edge ``k``: its lane-0 samples moved left by :meth:`edge_offset_m`.

        Parameters
        ----------
        k : int
            Edge index in driving order.

        Returns
        -------
        numpy.ndarray, shape (n, 2)
            The shape's points [m].
        """
        i0, i1 = self.edge_sample_index[k]
        d = self.edge_offset_m()
        psi = self.psi_rad[i0 : i1 + 1]
        return np.column_stack(
            (self.x_m[i0 : i1 + 1] - d * np.sin(psi), self.y_m[i0 : i1 + 1] + d * np.cos(psi))
        )


def _sample_grid(a: float, b: float, spec: TrackSpec) -> np.ndarray:
    """Samples on [a, b], spacing min(max_spacing, sqrt(8 tol / |kappa|)), including both ends."""
    probe = np.linspace(a, b, max(2, int(math.ceil((b - a) / 0.05)) + 1))
    kmax = np.abs(track_kappa_1pm(probe, spec))
    h = np.minimum(spec.max_spacing_m, np.sqrt(8.0 * spec.sagitta_tol_m / np.maximum(kmax, 1e-12)))
    # number of intervals = integral of 1/h ds, then place samples uniformly in that "density"
    dens = np.concatenate(([0.0], np.cumsum(0.5 * (1 / h[1:] + 1 / h[:-1]) * np.diff(probe))))
    n = max(1, int(math.ceil(dens[-1] - 1e-9)))
    return np.interp(np.linspace(0.0, dens[-1], n + 1), dens, probe)


def _integrate_xy(s: np.ndarray, spec: TrackSpec, psi0_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """x' = cos psi, y' = sin psi (eq. P4) by 6-point Gauss-Legendre on each sample interval."""
    a, b = s[:-1], s[1:]
    half = 0.5 * (b - a)
    nodes = (0.5 * (a + b))[:, None] + half[:, None] * _GL_X[None, :]
    psi = track_heading_rad(nodes, spec, psi0_rad)
    dx = half * (np.cos(psi) @ _GL_W)
    dy = half * (np.sin(psi) @ _GL_W)
    return np.concatenate(([0.0], np.cumsum(dx))), np.concatenate(([0.0], np.cumsum(dy)))


def design(spec: TrackSpec = DEFAULT_SPEC, x0_m: float = 0.0, y0_m: float = 0.0, psi0_rad: float = 0.0):
    """Design the lane-0 centreline and the edge list.

    Parameters
    ----------
    spec : TrackSpec
        Profile and road definition.
    x0_m, y0_m : float
        Position of the lane-0 centreline at the lead-in start [m].
    psi0_rad : float
        Heading there, from +x counter-clockwise [rad].

    Returns
    -------
    TrackDesign
        Samples of the centreline and the edges, each edge's stretch starting and ending on a sample.
    """
    pieces = speed_pieces(spec)
    s_end = float(curvature_knots_s_m(spec)[0][-1])
    t_bounds = np.array([p[0] for p in pieces] + [pieces[-1][1]])
    s_bounds = s_ref_m(t_bounds, spec) + spec.start_s_m
    s_bounds[0], s_bounds[-1] = 0.0, s_end
    # mandatory breakpoints: edge ends and curvature knots
    sk, _ = curvature_knots_s_m(spec)
    brk = np.unique(np.concatenate((s_bounds, sk)))
    brk = brk[np.concatenate(([True], np.diff(brk) > 1e-6))]
    grids = [_sample_grid(a, b, spec)[:-1] for a, b in zip(brk[:-1], brk[1:])]
    s = np.concatenate(grids + [np.array([s_end])])
    x, y = _integrate_xy(s, spec, psi0_rad)
    psi = track_heading_rad(s, spec, psi0_rad)
    kappa = track_kappa_1pm(s, spec)
    t_ref = t_of_s_ref_s(s - spec.start_s_m, spec)

    edges = []
    idx = []
    for k, (t0, t1, v_kmh) in enumerate(pieces):
        i0 = int(np.argmin(np.abs(s - s_bounds[k])))
        i1 = int(np.argmin(np.abs(s - s_bounds[k + 1])))
        edges.append(
            EdgeSpec(f"e{k:03d}", float(s[i0]), float(s[i1]), v_kmh * KMH_TO_MPS, float(t0), float(t1))
        )
        idx.append((i0, i1))
    return TrackDesign(
        spec=spec,
        s_m=s,
        x_m=x + x0_m,
        y_m=y + y0_m,
        psi_rad=psi,
        kappa_1pm=kappa,
        t_ref_s=t_ref,
        edges=tuple(edges),
        edge_sample_index=tuple(idx),
    )


