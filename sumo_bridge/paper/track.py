"""The synthetic "paper track": a SUMO network that drives the AFSMC-DOB paper's profiles.

The seed paper gives its speed and curvature profiles only as figures from CarSim. ``docs/model.md`` §5.1
(with errata E1) proposes a synthetic pair, written as functions of the time ``t`` from the ego's
start. This module turns that pair into road geometry and writes it as a SUMO network.

Profiles (paper time ``t`` in [0, 90] s)
-----------------------------------------
Speed, piecewise linear between the knots of :data:`SPEED_KNOTS_KMH`::

    v = 50 km/h on 0-14.5 s, up to 155 km/h by 25 s, hold to 40 s, down to 50 km/h by 50 s,
        hold to 60 s, up to 120 km/h by 75 s, hold to 90 s (and beyond, for the tail).

The paper arc length is ``s_ref(t) = integral_0^t v dt`` (piecewise quadratic in t, eq. P1).

Curvature ``rho`` (1/m, left turn positive) is defined on arc length. Its knots
(:data:`CURVATURE_KNOTS`) are given in paper time and placed at ``s_ref(t_k)``. Between two
consecutive knots ``(S_k, K_k)`` and ``(S_k+1, K_k+1)``, with ``L = S_k+1 - S_k`` and
``u = (s - S_k) / L``, the curvature is the raised-cosine transition (eq. P2)::

    rho(s) = K_k + (K_k+1 - K_k) * (1 - cos(pi u)) / 2,

which is constant when ``K_k = K_k+1`` and has ``d rho / d s = 0`` at both ends, so ``rho`` is C¹ in
``s``. The heading is its exact integral (eq. P3)::

    psi(s) = Psi_k + K_k (s - S_k) + (K_k+1 - K_k) * L/2 * (u - sin(pi u) / pi),
    Psi_k+1 = Psi_k + L (K_k + K_k+1) / 2,

and the centreline is ``x' = cos psi``, ``y' = sin psi`` (eq. P4), integrated by a 6-point
Gauss-Legendre rule on each sample interval (heading is analytic, so the only error is the
quadrature's, far below a micrometre).

Track
-----
Track arc length ``s_m`` runs along the **lane-0 centreline** (the rightmost lane, the ego's
reference). It is ``s_m = s_ref + start_s_m``: a straight lead-in of ``start_s_m`` (30 m) puts the
paper's ``t = 0`` at ``s_m = start_s_m``, and a straight tail of ``tail_m`` (600 m) at 120 km/h
follows the 90 s point. The road is one-way with 2 lanes of 3.5 m; edges use ``spreadType="center"``
so each edge shape is the road centre, offset ``(n_lanes - 1) * lane_width / 2`` = 1.75 m to the left
of the lane-0 centreline.

Edges split the track where the lane speed limit changes. On the three speed ramps the limit is a
staircase (5, 5 and 2.5 km/h steps, about 0.5 s of paper time each). Every piece of the track gets the
*largest* profile speed on it, so a speed profile made of the lane limits with acceleration and
deceleration limits ``a >= 2.92 m/s²`` (the steepest ramp) follows ``v(t)`` from above within
``step * (1 - ramp_rate / a)`` (:func:`limit_speed_profile_mps`).

Only :func:`build` (netconvert, through :mod:`sumo_bridge.sumo.netconvert`) and :func:`measure_net`
(reads the net through :mod:`sumo_bridge.sumo.network`) touch SUMO; everything else is pure numpy and
writes plain files.

Friction profile
----------------
``build`` also writes the network's friction profile ``paper-cos`` (test 1 of the paper, mu in
[0.8, 1]): each lane of the main route gets the mean over its reference-path grid points of
``0.9 + 0.1 cos(2 pi t(s) / 30)``, ``t(s)`` the paper time at which the reference reaches the road position
(:func:`t_of_s_ref_s`); a lane without grid points (a short junction lane) takes the previous lane's
value. A scenario selects it with ``mu_profile = "paper-cos"``; SUMO gets the values per lane and the plant
sees the same.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..package_data import default_out

KMH_TO_MPS = 1.0 / 3.6

#: (t_s, v_kmh) knots of the paper speed profile, linear in between, held outside (docs/model.md 5.1 + E1).
SPEED_KNOTS_KMH: tuple[tuple[float, float], ...] = (
    (0.0, 50.0),
    (14.5, 50.0),
    (25.0, 155.0),
    (40.0, 155.0),
    (50.0, 50.0),
    (60.0, 50.0),
    (75.0, 120.0),
    (90.0, 120.0),
)

#: Staircase step of the lane speed limit on each speed ramp, in the order the ramps occur [km/h].
SPEED_STEPS_KMH: tuple[float, ...] = (5.0, 5.0, 2.5)

#: (t_s, rho_1pm) curvature knots in paper time; raised-cosine transitions in s between them (eq. P2).
CURVATURE_KNOTS: tuple[tuple[float, float], ...] = (
    (0.0, 0.0),
    (5.0, 0.0),
    (8.0, -0.03),  # first sharp (right) turn, held 8-12 s at 50 km/h
    (12.0, -0.03),
    (14.5, 0.0),  # back to straight as the speed ramp starts (E1)
    (25.0, 0.0),
    (27.5, 0.002),  # gentle S-bend on the 155 km/h segment
    (30.0, 0.002),
    (35.0, -0.002),
    (37.5, -0.002),
    (40.0, 0.0),
    (50.0, 0.0),
    (52.0, 0.05),  # sharpest (left) turn, held 52-58 s at 50 km/h
    (58.0, 0.05),
    (60.0, 0.0),
    (72.5, 0.0),
    (75.0, 0.003),  # long gentle turn at 120 km/h
    (85.0, 0.003),
    (87.5, 0.0),
    (90.0, 0.0),
)


@dataclass(frozen=True, slots=True, kw_only=True)
class TrackSpec:
    """Everything that defines the paper track. SI units; the suffix names the unit.

    Parameters
    ----------
    speed_knots_kmh : tuple of (float, float)
        ``(t_s, v_kmh)`` knots of the speed profile [s, km/h] (km/h only at this human boundary).
    speed_steps_kmh : tuple of float
        Lane-limit staircase step on each speed ramp, in order [km/h].
    curvature_knots : tuple of (float, float)
        ``(t_s, rho_1pm)`` curvature knots [s, 1/m].
    start_s_m : float
        Straight lead-in before the paper's ``t = 0`` point [m].
    tail_m : float
        Straight tail after the last curvature knot (t = 90 s) [m].
    lane_width_m : float
        Lane width [m].
    n_lanes : int
        Lanes per edge (one-way).
    max_spacing_m : float
        Largest spacing of the centreline samples [m].
    sagitta_tol_m : float
        Chord-to-arc deviation allowed between samples; sets the spacing
        ``h = sqrt(8 tol / |rho|)`` where the curvature is high [m].
    """

    speed_knots_kmh: tuple[tuple[float, float], ...] = SPEED_KNOTS_KMH
    speed_steps_kmh: tuple[float, ...] = SPEED_STEPS_KMH
    curvature_knots: tuple[tuple[float, float], ...] = CURVATURE_KNOTS
    start_s_m: float = 30.0
    tail_m: float = 600.0
    lane_width_m: float = 3.5
    n_lanes: int = 2
    max_spacing_m: float = 20.0  # sparse on straights: moveToXY's map matching costs ~ shape points
    sagitta_tol_m: float = 1.0e-3


DEFAULT_SPEC = TrackSpec()


# ---------------------------------------------------------------------------------------------
# Profiles in paper time / paper arc length (pure, vectorised)
# ---------------------------------------------------------------------------------------------


def _speed_knots_si(spec: TrackSpec) -> tuple[np.ndarray, np.ndarray]:
    t = np.array([k[0] for k in spec.speed_knots_kmh], dtype=float)
    v = np.array([k[1] for k in spec.speed_knots_kmh], dtype=float) * KMH_TO_MPS
    return t, v


def profile_v_mps(t_s, spec: TrackSpec = DEFAULT_SPEC) -> np.ndarray:
    """Paper speed profile v(t), linear between the knots and held outside them.

    Parameters
    ----------
    t_s : array_like
        Paper time from the ego's start [s]; ``t < 0`` is the lead-in (50 km/h), ``t > 90`` the tail.
    spec : TrackSpec
        Profile definition.

    Returns
    -------
    numpy.ndarray
        Speed [m/s].
    """
    tk, vk = _speed_knots_si(spec)
    return np.interp(np.asarray(t_s, dtype=float), tk, vk)


def s_ref_m(t_s, spec: TrackSpec = DEFAULT_SPEC) -> np.ndarray:
    """Paper arc length ``s_ref(t) = integral_0^t v dt`` (eq. P1), exact for the piecewise-linear v.

    Parameters
    ----------
    t_s : array_like
        Paper time [s]; extends linearly with the end speeds outside the knots.
    spec : TrackSpec
        Profile definition.

    Returns
    -------
    numpy.ndarray
        Arc length from the ``t = 0`` point [m] (negative for ``t < 0``).
    """
    tk, vk = _speed_knots_si(spec)
    seg_s = 0.5 * (vk[1:] + vk[:-1]) * np.diff(tk)
    if tk[0] != 0.0:
        raise ValueError("the first speed knot must be at t = 0")
    sk = np.concatenate(([0.0], np.cumsum(seg_s)))
    t = np.asarray(t_s, dtype=float)
    out = np.empty_like(t)
    before = t <= tk[0]
    after = t >= tk[-1]
    out[before] = vk[0] * (t[before] - tk[0])
    out[after] = sk[-1] + vk[-1] * (t[after] - tk[-1])
    mid = ~(before | after)
    i = np.clip(np.searchsorted(tk, t[mid], side="right") - 1, 0, len(tk) - 2)
    tau = t[mid] - tk[i]
    acc = (vk[i + 1] - vk[i]) / (tk[i + 1] - tk[i])
    out[mid] = sk[i] + vk[i] * tau + 0.5 * acc * tau**2
    return out


def t_of_s_ref_s(s_ref, spec: TrackSpec = DEFAULT_SPEC) -> np.ndarray:
    """Inverse of :func:`s_ref_m`: the paper time at which the reference reaches arc length ``s_ref``.

    Parameters
    ----------
    s_ref : array_like
        Paper arc length [m].
    spec : TrackSpec
        Profile definition.

    Returns
    -------
    numpy.ndarray
        Paper time [s].
    """
    tk, vk = _speed_knots_si(spec)
    sk = s_ref_m(tk, spec)
    s = np.asarray(s_ref, dtype=float)
    out = np.empty_like(s)
    before = s <= sk[0]
    after = s >= sk[-1]
    out[before] = tk[0] + (s[before] - sk[0]) / vk[0]
    out[after] = tk[-1] + (s[after] - sk[-1]) / vk[-1]
    mid = ~(before | after)
    i = np.clip(np.searchsorted(sk, s[mid], side="right") - 1, 0, len(sk) - 2)
    ds = s[mid] - sk[i]
    acc = (vk[i + 1] - vk[i]) / (tk[i + 1] - tk[i])
    v0 = vk[i]
    # tau solves v0 tau + acc tau^2 / 2 = ds; the form below is stable for acc -> 0
    tau = 2.0 * ds / (v0 + np.sqrt(v0**2 + 2.0 * acc * ds))
    out[mid] = tk[i] + tau
    return out


def curvature_knots_s_m(spec: TrackSpec = DEFAULT_SPEC) -> tuple[np.ndarray, np.ndarray]:
    """Curvature knots on the track arc length ``s_m = s_ref + start_s_m`` (lane-0 centreline).

    Adds a knot at the lead-in start (``s_m = 0``) and at the tail end, both with the neighbouring
    (zero) curvature.

    Returns
    -------
    s_knots_m : numpy.ndarray
        Knot positions [m], strictly increasing.
    kappa_knots_1pm : numpy.ndarray
        Curvature at the knots [1/m].
    """
    tk = np.array([k[0] for k in spec.curvature_knots], dtype=float)
    kk = np.array([k[1] for k in spec.curvature_knots], dtype=float)
    sk = s_ref_m(tk, spec) + spec.start_s_m
    s_all = np.concatenate(([0.0], sk, [sk[-1] + spec.tail_m]))
    k_all = np.concatenate(([kk[0]], kk, [kk[-1]]))
    keep = np.concatenate(([True], np.diff(s_all) > 1e-9))
    return s_all[keep], k_all[keep]


def _knot_index(s, s_knots):
    return np.clip(np.searchsorted(s_knots, s, side="right") - 1, 0, len(s_knots) - 2)


def track_kappa_1pm(s_m, spec: TrackSpec = DEFAULT_SPEC) -> np.ndarray:
    """Designed curvature of the lane-0 centreline at track arc length ``s_m`` (eq. P2).

    Parameters
    ----------
    s_m : array_like
        Track arc length (0 at the lead-in start) [m].
    spec : TrackSpec
        Profile definition.

    Returns
    -------
    numpy.ndarray
        Curvature, left turn positive [1/m].
    """
    sk, kk = curvature_knots_s_m(spec)
    s = np.clip(np.asarray(s_m, dtype=float), sk[0], sk[-1])
    i = _knot_index(s, sk)
    u = (s - sk[i]) / (sk[i + 1] - sk[i])
    return kk[i] + (kk[i + 1] - kk[i]) * 0.5 * (1.0 - np.cos(np.pi * u))


def track_dkappa_ds_1pm2(s_m, spec: TrackSpec = DEFAULT_SPEC) -> np.ndarray:
    """Derivative d kappa / d s of the designed curvature [1/m²] (continuous: kappa is C¹)."""
    sk, kk = curvature_knots_s_m(spec)
    s = np.clip(np.asarray(s_m, dtype=float), sk[0], sk[-1])
    i = _knot_index(s, sk)
    length = sk[i + 1] - sk[i]
    u = (s - sk[i]) / length
    return (kk[i + 1] - kk[i]) * 0.5 * np.pi / length * np.sin(np.pi * u)


def track_heading_rad(s_m, spec: TrackSpec = DEFAULT_SPEC, psi0_rad: float = 0.0) -> np.ndarray:
    """Exact heading of the lane-0 centreline, the integral of :func:`track_kappa_1pm` (eq. P3).

    Parameters
    ----------
    s_m : array_like
        Track arc length [m].
    spec : TrackSpec
        Profile definition.
    psi0_rad : float
        Heading at ``s_m = 0``, from +x counter-clockwise [rad].

    Returns
    -------
    numpy.ndarray
        Heading [rad], unwrapped.
    """
    sk, kk = curvature_knots_s_m(spec)
    lk = np.diff(sk)
    psik = psi0_rad + np.concatenate(([0.0], np.cumsum(lk * 0.5 * (kk[:-1] + kk[1:]))))
    s = np.clip(np.asarray(s_m, dtype=float), sk[0], sk[-1])
    i = _knot_index(s, sk)
    length = lk[i]
    ds = s - sk[i]
    u = ds / length
    return psik[i] + kk[i] * ds + (kk[i + 1] - kk[i]) * 0.5 * length * (u - np.sin(np.pi * u) / np.pi)


def profile_rho_1pm(s_ref, spec: TrackSpec = DEFAULT_SPEC) -> np.ndarray:
    """Paper curvature profile rho(s_ref) on the paper arc length (0 at t = 0), eq. P2.

    Parameters
    ----------
    s_ref : array_like
        Paper arc length ``s_ref = s_m - start_s_m`` [m]; zero curvature outside the track.
    spec : TrackSpec
        Profile definition.

    Returns
    -------
    numpy.ndarray
        Curvature, left turn positive [1/m].
    """
    return track_kappa_1pm(np.asarray(s_ref, dtype=float) + spec.start_s_m, spec)


# ---------------------------------------------------------------------------------------------
# Edges and speed limits
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class EdgeSpec:
    """One SUMO edge of the track.

    Attributes
    ----------
    edge_id : str
        SUMO edge id (``e000``, ``e001``, ...).
    s_start_m, s_end_m : float
        Track arc length of its ends along the lane-0 centreline [m].
    speed_mps : float
        Lane speed limit [m/s]: the largest profile speed on the edge.
    t_start_s, t_end_s : float
        Paper time at its ends [s] (negative on the lead-in, above 90 on the tail).
    """

    edge_id: str
    s_start_m: float
    s_end_m: float
    speed_mps: float
    t_start_s: float
    t_end_s: float

    @property
    def speed_kmh(self) -> float:
        """Speed limit in km/h (human-facing)."""
        return self.speed_mps / KMH_TO_MPS


def speed_pieces(spec: TrackSpec = DEFAULT_SPEC) -> list[tuple[float, float, float]]:
    """Split paper time into pieces of constant lane speed limit.

    Constant-speed stretches are one piece each; a ramp from ``v_a`` to ``v_b`` is cut where the
    profile crosses each multiple of its step, and every piece gets the largest profile speed on it
    (so a limit-following vehicle never lags the profile). Adjacent pieces with equal limits merge.

    Returns
    -------
    list of (float, float, float)
        ``(t_start_s, t_end_s, v_limit_kmh)``; the first starts at the lead-in start and the last
        ends at the tail end.
    """
    tk = [k[0] for k in spec.speed_knots_kmh]
    vk = [k[1] for k in spec.speed_knots_kmh]
    steps = list(spec.speed_steps_kmh)
    pieces: list[tuple[float, float, float]] = []
    ramp = 0
    for (ta, va), (tb, vb) in zip(zip(tk[:-1], vk[:-1]), zip(tk[1:], vk[1:])):
        if va == vb:
            pieces.append((ta, tb, va))
            continue
        step = steps[ramp]
        ramp += 1
        n = round(abs(vb - va) / step)
        if n < 1 or not math.isclose(n * step, abs(vb - va), abs_tol=1e-9):
            raise ValueError(f"ramp {va}->{vb} km/h is not a whole number of {step} km/h steps")
        for j in range(n):
            t0 = ta + (tb - ta) * j / n
            t1 = ta + (tb - ta) * (j + 1) / n
            v0 = va + (vb - va) * j / n
            v1 = va + (vb - va) * (j + 1) / n
            pieces.append((t0, t1, max(v0, v1)))
    if ramp != len(steps):
        raise ValueError(f"{len(steps)} speed steps given for {ramp} ramps")
    # lead-in and tail belong to the first and last pieces
    t_lead = float(t_of_s_ref_s(np.array([-spec.start_s_m]), spec)[0])
    s_end_ref = float(curvature_knots_s_m(spec)[0][-1]) - spec.start_s_m
    t_tail = float(t_of_s_ref_s(np.array([s_end_ref]), spec)[0])
    pieces[0] = (min(t_lead, pieces[0][0]), pieces[0][1], pieces[0][2])
    pieces[-1] = (pieces[-1][0], max(t_tail, pieces[-1][1]), pieces[-1][2])
    merged: list[tuple[float, float, float]] = [pieces[0]]
    for p in pieces[1:]:
        if math.isclose(p[2], merged[-1][2]):
            merged[-1] = (merged[-1][0], p[1], merged[-1][2])
        else:
            merged.append(p)
    return merged


def limit_speed_profile_mps(s_m, edges, a_accel_mps2: float = 3.0, a_decel_mps2: float = 3.0):
    """The speed a vehicle reaches by following the lane limits with bounded acceleration.

    ``v(s) = min(v_lim(s), forward pass, backward pass)`` with ``v dv/ds <= a`` (eq. P5), starting
    at the first edge's limit.

    Parameters
    ----------
    s_m : array_like
        Increasing track arc-length grid [m] (fine, e.g. 0.1 m).
    edges : sequence of EdgeSpec
        The track's edges.
    a_accel_mps2, a_decel_mps2 : float
        Acceleration and deceleration limits [m/s²].

    Returns
    -------
    numpy.ndarray
        Speed on the grid [m/s].
    """
    s = np.asarray(s_m, dtype=float)
    starts = np.array([e.s_start_m for e in edges])
    limits = np.array([e.speed_mps for e in edges])
    v_lim = limits[np.clip(np.searchsorted(starts, s, side="right") - 1, 0, len(edges) - 1)]
    ds = np.diff(s)
    v = v_lim.copy()
    for i in range(1, len(s)):
        v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + 2.0 * a_accel_mps2 * ds[i - 1]))
    for i in range(len(s) - 2, -1, -1):
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2.0 * a_decel_mps2 * ds[i]))
    return v


# ---------------------------------------------------------------------------------------------
# The designed centreline
# ---------------------------------------------------------------------------------------------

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
        """Edge shape of edge ``k``: its lane-0 samples moved left by :meth:`edge_offset_m` [m]."""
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


# ---------------------------------------------------------------------------------------------
# Files
# ---------------------------------------------------------------------------------------------

NET_NAME = "paper_track"

#: netconvert options beyond the input/output files; README.md explains each one.
NETCONVERT_OPTIONS: tuple[str, ...] = (
    "--offset.disable-normalization", "true",  # keep the generated coordinates
    "--no-turnarounds", "true",  # one-way road: no U-turn links
    "--junctions.limit-turn-speed", "-1",  # internal lanes keep the edge speeds
    "--junctions.higher-speed", "true",  # internal lane speed = max(in, out), never lowers the staircase
    "--roundabouts.guess", "false",
    "--junctions.join", "false",
    "--junctions.minimal-shape", "true",  # junction = the cross-section at the node; see README
    "--geometry.remove", "false",
    "--precision", "6",  # coordinates to 1 um: curvature estimates from the shapes stay clean
)


def _fmt(v: float) -> str:
    return f"{v:.6f}"


def _shape_str(xy: np.ndarray) -> str:
    return " ".join(f"{_fmt(px)},{_fmt(py)}" for px, py in xy)


def write_plain_xml(outdir, des: TrackDesign | None = None) -> tuple[Path, Path]:
    """Write ``paper_track.nod.xml`` and ``paper_track.edg.xml`` (SUMO plain XML) into ``outdir``.

    Nodes sit only at edge splits, on the road centre (the edge shapes' end points); edges are
    one-way, ``numLanes`` lanes of ``lane_width_m``, ``spreadType="center"``.

    Parameters
    ----------
    outdir : path-like
        Output folder (created if missing).
    des : TrackDesign, optional
        The design to write; :func:`design` of the default spec if omitted.

    Returns
    -------
    (Path, Path)
        The node and edge files.
    """
    des = design() if des is None else des
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    shapes = [des.edge_shape_xy(k) for k in range(len(des.edges))]
    node_xy = [shapes[0][0]] + [sh[-1] for sh in shapes]
    header = "<!-- generated by sumo_bridge.paper.track; do not edit (docs/model.md, the paper track) -->\n"
    nod_lines = ['<?xml version="1.0" encoding="UTF-8"?>', header.rstrip(), "<nodes>"]
    for k, (px, py) in enumerate(node_xy):
        nod_lines.append(f'    <node id="n{k:03d}" x="{_fmt(px)}" y="{_fmt(py)}" type="priority"/>')
    nod_lines.append("</nodes>")
    edg_lines = ['<?xml version="1.0" encoding="UTF-8"?>', header.rstrip(), "<edges>"]
    for k, (e, sh) in enumerate(zip(des.edges, shapes)):
        edg_lines.append(
            f'    <edge id="{e.edge_id}" from="n{k:03d}" to="n{k + 1:03d}" priority="1"'
            f' numLanes="{des.spec.n_lanes}" speed="{e.speed_mps:.6f}" width="{des.spec.lane_width_m}"'
            f' length="{e.s_end_m - e.s_start_m:.6f}" spreadType="center" shape="{_shape_str(sh)}"/>'
        )
    edg_lines.append("</edges>")
    nod = out / f"{NET_NAME}.nod.xml"
    edg = out / f"{NET_NAME}.edg.xml"
    nod.write_text("\n".join(nod_lines) + "\n", encoding="utf-8")
    edg.write_text("\n".join(edg_lines) + "\n", encoding="utf-8")
    return nod, edg


MU_PROFILE_PAPER_COS = (0.9, 0.1, 30.0)
"""Test 1 of the paper: mu(t) = 0.9 + 0.1 cos(2 pi t / 30), t = paper time of the road position."""


def network_toml_text(des: TrackDesign, mu_lanes: dict[str, float] | None = None) -> str:
    """The ``network.toml`` that names the net, its ego route and (``mu_lanes``) the friction profile
    ``paper-cos`` (read by the network catalogue)."""
    edges = ",\n".join(f'    "{e}"' for e in des.edge_ids)
    return (
        f'name = "{NET_NAME}"\n'
        f'net = "{NET_NAME}.net.xml"\n'
        'description = "Synthetic track following the AFSMC-DOB paper\'s curvature and speed profiles'
        ' (docs/model.md)"\n'
        'licence = "MIT (generated by this project from its own design; no third-party data)"\n'
        'source = "generated by sumo_bridge.paper.track (lateral-study networks build paper_track)"\n'
        'default_route = "main"\n'
        "path_tol_m = 0.005  # smoothing tolerance [m]: the lane shapes are exact, dense samples\n"
        "\n"
        "[routes.main]\n"
        f"edges = [\n{edges},\n]\n"
        f"start_s_m = {des.start_s_m:.1f}\n"
        "lane = 0\n"
        + (_mu_profile_toml(mu_lanes) if mu_lanes else "")
    )


def _mu_profile_toml(mu_lanes: dict[str, float]) -> str:
    m0, m1, per = MU_PROFILE_PAPER_COS
    lines = ["", "[mu_profiles.paper-cos]",
             f'description = "test 1 of the paper: per lane the mean of {m0:g} + {m1:g} cos(2 pi t/{per:g}) over '
             'the lane, t the paper time of the road position"',
             "", "[mu_profiles.paper-cos.lanes]"]
    lines += [f'"{lid}" = {mu:.4f}' for lid, mu in mu_lanes.items()]
    return "\n".join(lines) + "\n"


def paper_cos_lane_frictions(net_dir: Path) -> dict[str, float]:
    """Per-lane friction of the ``paper-cos`` profile on the main route of the net in ``net_dir``
    (see the module docstring): the reference path is the one every run builds."""
    from ..sumo.network import load_entry, read_net, route_path

    entry = load_entry(Path(net_dir) / "network.toml")
    rspec = entry.routes[entry.default_route]
    geom, path, lane_idx = route_path(entry, read_net(entry.net_file), rspec)
    m0, m1, per = MU_PROFILE_PAPER_COS
    mu_s = m0 + m1 * np.cos(2.0 * math.pi * t_of_s_ref_s(path.s_m - rspec.start_s_m) / per)
    out: dict[str, float] = {}
    prev = float(mu_s[0])
    for k, lid in enumerate(geom.lanes_in_order):
        sel = lane_idx == k
        val = round(float(mu_s[sel].mean()), 4) if np.any(sel) else prev
        out[lid] = val
        prev = val
    return out


def netconvert_args(nod: str, edg: str, net: str) -> list[str]:
    """netconvert's arguments (file names as given, typically relative to the output folder)."""
    return ["--node-files", nod, "--edge-files", edg, "--output-file", net, *NETCONVERT_OPTIONS]


def _strip_date(net_path: Path) -> None:
    """Drop the ``generated on <date>`` stamp from netconvert's header comment (a comment only).

    netconvert 1.28 has no option to omit it; without the stamp a rebuild is byte-identical.
    """
    text = net_path.read_text(encoding="utf-8")
    lines = text.split("\n", 3)
    for i in range(min(3, len(lines))):
        if lines[i].startswith("<!-- generated on ") and " by " in lines[i]:
            lines[i] = "<!-- generated by " + lines[i].split(" by ", 1)[1]
    net_path.write_text("\n".join(lines), encoding="utf-8")


def build(outdir, *, strict: bool = True) -> Path:
    """Write the plain XML, run netconvert and write ``network.toml`` with the friction profile.

    Parameters
    ----------
    outdir : path-like
        Output folder (created if missing).
    strict : bool
        Treat netconvert warnings as errors. With :data:`NETCONVERT_OPTIONS` it warns about nothing;
        a warning means it changed (or doubts) the geometry.

    Returns
    -------
    Path
        The written ``paper_track.net.xml``.

    Raises
    ------
    RuntimeError
        If netconvert fails, or warns and ``strict`` is set.
    """
    from ..sumo.netconvert import run_netconvert

    out = Path(outdir)
    des = design()
    nod, edg = write_plain_xml(out, des)
    net = out / f"{NET_NAME}.net.xml"
    proc = run_netconvert(netconvert_args(nod.name, edg.name, net.name), cwd=out)
    warned = "warning" in (proc.stdout + proc.stderr).lower()
    if proc.returncode != 0 or (strict and warned):
        raise RuntimeError(
            f"netconvert failed or warned (rc {proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
        )
    _strip_date(net)
    (out / "network.toml").write_text(network_toml_text(des), encoding="utf-8")
    # the friction profile needs the reference path of the route just written
    mu_lanes = paper_cos_lane_frictions(out)
    (out / "network.toml").write_text(network_toml_text(des, mu_lanes), encoding="utf-8")
    return net


# ---------------------------------------------------------------------------------------------
# Checking the built net against the design
# ---------------------------------------------------------------------------------------------


def route_lane_polyline(net, edge_ids, lane_index: int = 0) -> tuple[np.ndarray, list[tuple[str, float]]]:
    """Concatenate the lane shapes and junction (via) lanes of a route.

    Parameters
    ----------
    net : sumolib.net.Net
        Read with ``withInternal=True``.
    edge_ids : sequence of str
        Route edges in order.
    lane_index : int
        Lane followed on every edge.

    Returns
    -------
    xy : numpy.ndarray
        (n, 2) polyline, consecutive duplicates removed [m].
    pieces : list of (str, float)
        Lane id and SUMO lane length of every piece, in order [m].
    """
    pts: list[tuple[float, float]] = []
    pieces: list[tuple[str, float]] = []

    def add(lane):
        pieces.append((lane.getID(), lane.getLength()))
        for p in lane.getShape():
            q = (float(p[0]), float(p[1]))
            if not pts or math.hypot(q[0] - pts[-1][0], q[1] - pts[-1][1]) > 1e-9:
                pts.append(q)

    for k, eid in enumerate(edge_ids):
        edge = net.getEdge(eid)
        lane = edge.getLane(lane_index)
        add(lane)
        if k + 1 < len(edge_ids):
            conns = [c for c in edge.getOutgoing()[net.getEdge(edge_ids[k + 1])]
                     if c.getFromLane().getIndex() == lane_index]
            if not conns:
                raise ValueError(f"no connection {eid} lane {lane_index} -> {edge_ids[k + 1]}")
            via = conns[0].getViaLaneID()
            while via:
                vlane = net.getLane(via)
                add(vlane)
                nxt = [c for c in vlane.getOutgoing() if c.getViaLaneID()]
                via = nxt[0].getViaLaneID() if nxt else ""
    return np.array(pts), pieces


def _cum_length(xy: np.ndarray) -> np.ndarray:
    return np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))))


def _resample(xy: np.ndarray, step_m: float) -> np.ndarray:
    s = _cum_length(xy)
    n = max(2, int(math.ceil(s[-1] / step_m)) + 1)
    sq = np.unique(np.concatenate((np.linspace(0.0, s[-1], n), s)))
    return np.column_stack((np.interp(sq, s, xy[:, 0]), np.interp(sq, s, xy[:, 1]))), sq


def polyline_deviation_m(xy: np.ndarray, ref_xy: np.ndarray, window_m: float = 10.0) -> np.ndarray:
    """Distance of each point of an ordered polyline ``xy`` to an ordered reference polyline.

    Each point is projected only onto reference segments whose arc length is within ``window_m`` of
    the point's own arc length, so a track that crosses itself is not matched to the wrong branch.

    Parameters
    ----------
    xy, ref_xy : numpy.ndarray
        (n, 2) and (m, 2) polylines that start at the same place [m].
    window_m : float
        Arc-length search window [m].

    Returns
    -------
    numpy.ndarray
        Distance of every point of ``xy`` [m].
    """
    s = _cum_length(xy)
    sr = _cum_length(ref_xy)
    a = ref_xy[:-1]
    d = np.diff(ref_xy, axis=0)
    dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-18)
    lo = np.searchsorted(sr, s - window_m, side="left")
    hi = np.searchsorted(sr, s + window_m, side="right")
    out = np.empty(len(xy))
    for i in range(len(xy)):
        j0 = min(max(0, lo[i] - 1), len(a) - 1)
        j1 = max(min(len(a), hi[i] + 1), j0 + 1)  # never empty: a point past the end still gets a distance
        pa, pd = a[j0:j1], d[j0:j1]
        w = np.clip(np.einsum("ij,ij->i", xy[i] - pa, pd) / dd[j0:j1], 0.0, 1.0)
        proj = pa + w[:, None] * pd
        out[i] = np.min(np.hypot(*(xy[i] - proj).T))
    return out


def measure_net(net_path, des: TrackDesign | None = None) -> dict:
    """Compare a built net with the design (reads the net with sumolib).

    Returns
    -------
    dict
        ``route_length_m`` (geometric length of the lane-0 + via polyline), ``sumo_length_m`` (sum of
        SUMO lane lengths), ``design_length_m``, ``max_dev_m`` (largest distance between the route
        polyline and the designed centreline, both ways, both resampled at 0.1 m), ``n_edges``,
        ``internal_lengths_m`` (array), ``speeds_mps`` (per edge), ``pieces``.
    """
    from ..sumo.network import read_net

    des = design() if des is None else des
    net = read_net(Path(net_path))
    xy, pieces = route_lane_polyline(net, des.edge_ids, 0)
    ref = np.column_stack((des.x_m, des.y_m))
    xy_f, _ = _resample(xy, 0.1)
    ref_f, _ = _resample(ref, 0.1)
    dev_route = polyline_deviation_m(xy_f, ref)
    dev_design = polyline_deviation_m(ref_f, xy)
    internal = np.array([length for lid, length in pieces if lid.startswith(":")])
    return {
        "route_length_m": float(_cum_length(xy)[-1]),
        "sumo_length_m": float(sum(length for _, length in pieces)),
        "design_length_m": des.length_m,
        "max_dev_m": float(max(dev_route.max(), dev_design.max())),
        "start_offset_m": float(np.hypot(*(xy[0] - ref[0]))),
        "end_offset_m": float(np.hypot(*(xy[-1] - ref[-1]))),
        "n_edges": len(des.edges),
        "internal_lengths_m": internal,
        "speeds_mps": [net.getEdge(e).getSpeed() for e in des.edge_ids],
        "pieces": pieces,
    }


def default_outdir() -> Path:
    """The catalogue's ``paper_track`` folder (the checkout's ``networks/paper_track``, or the installed
    package's copy): where the committed net is read from. Builds go elsewhere unless asked."""
    from ..package_data import networks_dir

    return networks_dir() / NET_NAME


def summary_lines(des: TrackDesign, measured: dict) -> list[str]:
    """Human-readable measured figures of a built net (the ones quoted in README.md)."""
    t_sharp = des.t_ref_s[np.abs(des.kappa_1pm) >= 0.05 - 1e-12]
    lengths = np.array([e.s_end_m - e.s_start_m for e in des.edges])
    s_paper = np.arange(des.start_s_m, des.start_s_m + float(s_ref_m(np.array([90.0]), des.spec)[0]), 0.1)
    v_paper = profile_v_mps(t_of_s_ref_s(s_paper - des.start_s_m, des.spec), des.spec)
    v_lim = limit_speed_profile_mps(s_paper, des.edges, 3.0, 3.0)
    internal = measured["internal_lengths_m"]
    v_kmh = [e.speed_kmh for e in des.edges]
    return [
        f"edges {measured['n_edges']} (lengths {lengths.min():.2f}..{lengths.max():.2f} m), "
        f"speed limits {min(v_kmh):.1f}..{max(v_kmh):.1f} km/h",
        f"design length {des.length_m:.3f} m (paper t = 0 at s = {des.start_s_m:.1f} m, t = 90 s at "
        f"s = {s_paper[-1]:.1f} m), {len(des.s_m)} samples, spacing {np.diff(des.s_m).min():.3f}.."
        f"{np.diff(des.s_m).max():.3f} m",
        f"kappa {des.kappa_1pm.min():.4f}..{des.kappa_1pm.max():.4f} 1/m; kappa = 0.05 on t = "
        f"{t_sharp.min():.3f}..{t_sharp.max():.3f} s; heading {des.psi_rad.min():.4f}.."
        f"{des.psi_rad.max():.4f} rad, end {des.psi_rad[-1]:.4f} rad",
        f"route lane-0 + via polyline {measured['route_length_m']:.4f} m; SUMO lengths "
        f"{measured['sumo_length_m']:.4f} m (lanes + {len(internal)} internal lanes of "
        f"{internal.min():.3f}..{internal.max():.3f} m)",
        f"max |lane0 route - design| {measured['max_dev_m'] * 1e3:.4f} mm",
        f"lane-limit speed at 3 m/s^2 minus v(t): {(v_lim - v_paper).min() * 3.6:.3f}.."
        f"{(v_lim - v_paper).max() * 3.6:.3f} km/h",
    ]


def main(argv=None) -> int:
    """``python -m sumo_bridge.paper.track [OUTDIR]``: build the net and print the measured figures."""
    parser = argparse.ArgumentParser(
        prog="python -m sumo_bridge.paper.track", description=(__doc__ or "").split("\n")[0]
    )
    parser.add_argument("outdir", nargs="?", default=str(default_out("networks", NET_NAME)),
                        help="output folder (default ./lateral-study-out/networks/paper_track; the catalogue's "
                             "copy in a checkout is networks/paper_track)")
    args = parser.parse_args(argv)
    des = design()
    net = build(args.outdir)
    print(f"wrote {net}")
    for line in summary_lines(des, measure_net(net, des)):
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
