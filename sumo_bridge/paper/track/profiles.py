"""The paper track's profiles in paper time ``t`` and arc length, and the edges' speed limits.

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

Speed limits
------------
Edges split the track where the lane speed limit changes. On the three speed ramps the limit is a
staircase (5, 5 and 2.5 km/h steps, about 0.5 s of paper time each). Every piece of the track gets the
*largest* profile speed on it, so a speed profile made of the lane limits with acceleration and
deceleration limits ``a >= 2.92 m/s²`` (the steepest ramp) follows ``v(t)`` from above within
``step * (1 - ramp_rate / a)`` (:func:`limit_speed_profile_mps`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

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

    Parameters
    ----------
    spec : TrackSpec
        Profile definition (its curvature knots in paper time, lead-in and tail).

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


def _on_segment(s_m, spec: TrackSpec):
    """Where ``s_m`` lies among the curvature knots: (knot curvatures kk, segment index i, distance past
    its first knot ds [m], segment length [m]); ``s_m`` is clamped to the track."""
    sk, kk = curvature_knots_s_m(spec)
    s = np.clip(np.asarray(s_m, dtype=float), sk[0], sk[-1])
    i = np.clip(np.searchsorted(sk, s, side="right") - 1, 0, len(sk) - 2)
    return kk, i, s - sk[i], sk[i + 1] - sk[i]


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
    kk, i, ds, length = _on_segment(s_m, spec)
    u = ds / length
    return kk[i] + (kk[i + 1] - kk[i]) * 0.5 * (1.0 - np.cos(np.pi * u))


def track_dkappa_ds_1pm2(s_m, spec: TrackSpec = DEFAULT_SPEC) -> np.ndarray:
    """Derivative d kappa / d s of the designed curvature (continuous: kappa is C¹).

    Parameters
    ----------
    s_m, spec
        As for :func:`track_kappa_1pm`: track arc length [m] and the profile definition.

    Returns
    -------
    numpy.ndarray
        d kappa / d s [1/m²].
    """
    kk, i, ds, length = _on_segment(s_m, spec)
    u = ds / length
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
    kk, i, ds, length = _on_segment(s_m, spec)
    lk = np.diff(curvature_knots_s_m(spec)[0])
    psik = psi0_rad + np.concatenate(([0.0], np.cumsum(lk * 0.5 * (kk[:-1] + kk[1:]))))
    u = ds / length
    return psik[i] + kk[i] * ds + (kk[i + 1] - kk[i]) * 0.5 * length * (u - np.sin(np.pi * u) / np.pi)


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

    Parameters
    ----------
    spec : TrackSpec
        Profile definition (its speed knots and staircase steps).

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


