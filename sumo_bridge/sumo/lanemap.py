"""The route's SUMO lanes along the reference path: which lane the ego drives on at each arc length, and
whether SUMO's lane and lane position of the ego agree with it.

The write-back (``sumo_bridge.sumo.ego.push_ego``) names this lane as ``moveToXY``'s edge and lane hint,
and the coupling check (``SumoBackend``) compares SUMO's mapping with it every step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from vehiclemodel.path import ReferencePath

LANE_POS_TOL_M = 0.5
"""Largest disagreement [m] between SUMO's lane position of the ego's front bumper and the one the lane
map gives (where the path's point at the bumper's arc length projects onto the lane), for a bumper on the
lane centre. SUMO takes the nearest point of the lane's polyline: for a bumper ``l`` to the side of it, a
vertex that turns the lane by theta makes that ambiguous by up to ``l tan(theta / 2)`` (OpenStreetMap
lanes turn by up to 40 degrees a vertex on hairpins), which is added (:meth:`LaneMap.tolerance_m`). A point
of the same lane far along it (a lane that comes near itself) shows as tens of metres."""

BOUNDARY_TOL_M = 0.5
"""SUMO may map the front bumper onto the lane before (at its end) or after (at its start) the one the path
says while the bumper is within this distance [m] of the joint between them, plus |lat| tan(theta) + gap
(the joint turns by theta or leaves a gap, the bumper |lat| to the side: no lane is perpendicular to it
there), the mapping at a joint being ambiguous by that much (the write-back maps the ego onto its route
only up to JOINT_AFTER_M past a joint). Farther is SUMO holding the ego on a lane it has left (measured
0.7-1.9 m at junctions with the code before issue 24)."""


END_MARGIN_M = 2.0
"""Within this distance [m] of an open route's end the ego is mapped onto its route's lanes only (its last
lane, not the road beyond it: the front bumper passes the end before the CG ends the run)."""

JOINT_BEFORE_M = 0.5
"""Over the last JOINT_BEFORE_M [m] of a lane (plus |lat| tan(theta) + gap: the lanes turn by theta at the
joint or do not meet by gap, the bumper |lat| to the side), and as far past the joint, the ego is mapped
onto its route's lanes only (:meth:`LaneMap.route_bound`). There keepRoute 2 can find no lane the point is
perpendicular to and puts the ego off the network for a step (measured 0.005-0.1 m before a joint turning by
5 degrees, the bumper 0.3 m to its outer side), while keepRoute 3 holds it on the lane it leaves for up to
about a metre past its end (so it is used only JOINT_AFTER_M past the joint: the bumper's arc length, the
CG's plus the CG-to-bumper distance, is a few centimetres to decimetres off where the ego turns)."""
JOINT_AFTER_M = 0.3


def _edge_of(lane_id: str) -> tuple[str, int]:
    edge, _, idx = lane_id.rpartition("_")
    return edge, int(idx)


@dataclass
class LaneMap:
    """The lanes of one route (one lap of a circuit), in driving order, with the reference path's arc
    length where each starts and ends.

    ``s_start_m[k]`` is the path arc length of lane k's first shape point (projected onto the path near
    where the road's lane lookup puts it), ``s_end_m[k]`` the next lane's start (the path's end or the lap
    for the last); a junction lane of (almost) no length spans nothing and is never the located lane.
    ``sumo_len_m`` are SUMO's lane lengths, so a lane position is ``(s - s_start) x sumo_len / span``.
    """

    lane_ids: tuple[str, ...]
    s_start_m: np.ndarray
    s_end_m: np.ndarray
    sumo_len_m: np.ndarray
    lap_m: float
    closed: bool
    ds: float = 0.25
    grid_pos: np.ndarray | None = field(default=None, repr=False)
    grid_lane: np.ndarray | None = field(default=None, repr=False)
    bend: np.ndarray | None = field(default=None, repr=False)
    joint_sin: np.ndarray | None = field(default=None, repr=False)
    joint_tan: np.ndarray | None = field(default=None, repr=False)
    joint_gap: np.ndarray | None = field(default=None, repr=False)
    _k: int = field(default=0, repr=False)

    def __post_init__(self) -> None:
        self.edges = tuple(_edge_of(lid) for lid in self.lane_ids)
        self.n = len(self.lane_ids)
        span = self.s_end_m - self.s_start_m
        self.scale = np.where(span > 1e-6, self.sumo_len_m / np.maximum(span, 1e-12), 0.0)
        if self.bend is None:
            self.bend = np.zeros(len(self.lane_ids))
        if self.joint_tan is None:
            self.joint_sin, self.joint_tan, self.joint_gap = (np.zeros(len(self.lane_ids)) for _ in range(3))
        self._index = {lid: k for k, lid in enumerate(self.lane_ids)}

    @classmethod
    def build(cls, path: ReferencePath, lane_ids, lane_idx, shape_of, length_of) -> "LaneMap":
        """From the road's lanes in order (``lane_ids``), its per-grid-point lane lookup ``lane_idx`` (the
        coarse position of each lane on the path) and SUMO's lanes: ``shape_of(lane_id)`` the lane's shape
        [(x, y), ...], ``length_of(lane_id)`` its length [m]."""
        lane_ids = tuple(lane_ids)
        shapes = [np.asarray([p[:2] for p in shape_of(lid)], float) for lid in lane_ids]
        n = len(lane_ids)
        s = path.s_m
        lap = float(path.length_m)
        first = np.full(n, np.nan)
        if lane_idx is not None and len(lane_idx) == len(s):
            ks, i0 = np.unique(np.asarray(lane_idx), return_index=True)
            first[ks] = s[i0]
        lengths = np.array([float(length_of(lid)) for lid in lane_ids])
        starts = np.zeros(n)
        prev = 0.0
        for k, lid in enumerate(lane_ids):
            # where the lookup puts the lane, else (a junction lane too short for a grid point) where the
            # previous lane ends by its length
            guess = first[k] if np.isfinite(first[k]) else (prev + lengths[k - 1] if k else 0.0)
            same_edge = k > 0 and _edge_of(lid)[0] == _edge_of(lane_ids[k - 1])[0]
            if same_edge or k == 0:  # a lane change inside an edge starts where the lookup switches lanes
                sk = guess if k > 0 else 0.0
            else:
                x0, y0 = shapes[k][0]
                sk, _e, _p, _k = path.project(x0, y0, guess, 40.0)
                if path.closed and sk < prev - 0.5 * lap:  # projected across the seam
                    sk += lap
            sk = min(max(sk, prev), lap)
            starts[k] = sk
            prev = sk
        ends = np.r_[starts[1:], lap]
        lm = cls(lane_ids, starts, ends, lengths, lap, bool(path.closed))
        lm.bend = _bends(shapes, lm.closed)
        lm.grid_pos, lm.grid_lane = _grid_lane_pos(path, lm, shapes)
        lm.joint_sin, lm.joint_tan, lm.joint_gap = _joints(shapes, lm.closed)
        return lm

    # ------------------------------------------------------------------ lookups
    def wrap(self, s_m: float) -> float:
        """Arc length on the lap (a circuit's s grows over the laps)."""
        return s_m % self.lap_m if self.closed and self.lap_m > 0 else s_m

    def locate(self, s_m: float) -> int:
        """Index of the lane the path is on at arc length ``s_m`` (searched from the last answer)."""
        s = self.wrap(s_m)
        k, st, en = self._k, self.s_start_m, self.s_end_m
        if not (st[k] - 50.0 <= s <= en[k] + 50.0):  # a jump (the start, a new lap): search
            k = int(np.clip(np.searchsorted(st, s, side="right") - 1, 0, self.n - 1))
        while k + 1 < self.n and s >= en[k]:
            k += 1
        while k > 0 and s < st[k]:
            k -= 1
        while k + 1 < self.n and en[k] - st[k] <= 1e-6:  # a lane of no length: the next one
            k += 1
        self._k = k
        return k

    def _at_joint(self, k: int, s: float, lat_m: float) -> bool:
        """Whether the front bumper at arc length ``s``, ``lat_m`` to the side, is at the joint after lane k
        (JOINT_BEFORE_M before it to JOINT_AFTER_M after it, widened by |lat| tan(theta) + gap)."""
        lat = abs(lat_m) if lat_m == lat_m else 0.0
        w = lat * self.joint_tan[k] + self.joint_gap[k]
        d = s - self.s_end_m[k]
        return -(JOINT_BEFORE_M + w) <= d <= JOINT_AFTER_M + w

    def route_bound(self, s_m: float, lat_m: float = 0.0) -> bool:
        """Whether the ego's front bumper at arc length ``s_m``, ``lat_m`` to the side of its lane, is to be
        mapped onto its route's lanes only: at a lane joint (:meth:`_at_joint`) or near an open route's end
        (END_MARGIN_M)."""
        if not self.closed and s_m >= self.lap_m - END_MARGIN_M:
            return True
        if self.joint_sin is None:
            return False
        s, k = self.wrap(s_m), self._k
        return bool(self._at_joint(k, s, lat_m) or (k > 0 and self._at_joint(k - 1, s, lat_m))
                    or (self.closed and k == 0 and self._at_joint(self.n - 1, s + self.lap_m, lat_m)))

    def hint(self, k: int) -> tuple[str, int]:
        """(edge id, lane index) of lane k, as moveToXY's hint takes them."""
        return self.edges[k]

    def expected_pos(self, k: int, s_m: float) -> float:
        """SUMO lane position [m] on lane k of the path's point at arc length ``s_m``: where that point
        projects onto the lane's shape, between grid points linearly (clamped to the lane; off the lane's
        stretch of the path, by its length scaled)."""
        st, en = self.s_start_m[k], self.s_end_m[k]
        s = s_m if st - 1.0 <= s_m <= en + 1.0 else self.wrap(s_m)  # (a circuit's last lane: up to the lap)
        g, gl = self.grid_pos, self.grid_lane
        pos = (s - st) * self.scale[k]
        if g is not None and st <= s <= en:
            u = s / self.ds
            i = min(int(u), len(g) - 2)
            f = u - i
            if gl[i] == k and gl[i + 1] == k:
                pos = g[i] + f * (g[i + 1] - g[i])
            elif gl[i + 1] == k:  # the lane starts between the two grid points
                pos = g[i + 1] - (1.0 - f) * self.ds * self.scale[k]
            elif gl[i] == k:  # ... or ends
                pos = g[i] + f * self.ds * self.scale[k]
        return float(min(max(pos, 0.0), self.sumo_len_m[k]))

    def _near(self, k: int, lane_id: str, s: float | None = None) -> int | None:
        """The index jj (k-3 .. k+3; on a circuit unwrapped, jj // n laps on) of ``lane_id`` or of a lane on
        the same edge, the one whose stretch of the path is nearest arc length ``s`` (nearest k without it);
        None if it is not one of the route's lanes there."""
        edge = lane_id.rpartition("_")[0]
        best, best_d = None, math.inf
        for d in (0, -1, 1, -2, 2, -3, 3):
            jj = k + d
            if not self.closed and not 0 <= jj < self.n:
                continue
            j = jj % self.n
            if not (self.lane_ids[j] == lane_id or (self.edges[j][0] == edge and not edge.startswith(":"))):
                continue
            if s is None:
                return jj
            shift = (jj - j) // self.n * self.lap_m
            gap = max(self.s_start_m[j] + shift - s, s - (self.s_end_m[j] + shift), 0.0)
            if gap < best_d - 1e-9:
                best, best_d = jj, gap
        return best

    def tolerance_m(self, k: int, lat_m: float) -> float:
        """The lane-position tolerance on lane k for a front bumper ``lat_m`` to the side of its centre:
        LANE_POS_TOL_M + |lat| tan(theta / 2), theta the lane's sharpest vertex turn (with the next lane)."""
        return LANE_POS_TOL_M + abs(lat_m) * float(self.bend[k]) if lat_m == lat_m else LANE_POS_TOL_M

    def check(self, k: int, lane_id: str, lane_pos_m: float, s_m: float, lat_m: float = 0.0) -> str:
        """Why SUMO's lane and lane position of the front bumper (at path arc length ``s_m``, on the path's
        lane k; ``lat_m`` to the side of SUMO's lane centre) are not the ego's ("" when they agree): another
        lane than the path's (or its neighbour on the same edge, or the lane before or after it within
        BOUNDARY_TOL_M of their boundary), or a lane position farther than :meth:`tolerance_m` from the one
        the lane map gives."""
        s = self.wrap(s_m)
        jj = self._near(k, lane_id, s)
        if jj is None:
            return (f"ego on SUMO lane {lane_id}, not its route's lane {self.lane_ids[k]} at s = {s:.1f} m")
        j = jj % self.n
        lap_shift = (jj - j) // self.n * self.lap_m
        st, en = self.s_start_m[j] + lap_shift, self.s_end_m[j] + lap_shift
        tol = max(self.tolerance_m(j, lat_m), self.tolerance_m(k, lat_m))
        lat = abs(lat_m) if lat_m == lat_m else 0.0
        self.last_over = 0.0
        if jj < k:  # SUMO still has the ego on an earlier lane
            over = self.last_over = s - en
            if over > BOUNDARY_TOL_M + lat * self.joint_tan[j] + self.joint_gap[j]:
                return (f"ego's SUMO lane {lane_id} ends {over:.2f} m behind its front bumper (SUMO holds it on the "
                        f"lane before {self.lane_ids[k]})")
        elif jj > k:  # ... or already on a later one
            under = st - s
            self.last_over = -under
            if under > BOUNDARY_TOL_M + lat * self.joint_tan[k % self.n] + self.joint_gap[k % self.n]:
                return (f"ego's SUMO lane {lane_id} starts {under:.2f} m ahead of its front bumper (SUMO has it on "
                        f"the lane after {self.lane_ids[k]})")
        if self.scale[j] == 0.0:  # a junction lane of no length: nothing to compare
            return ""
        expected = self.expected_pos(j, s - (st - self.s_start_m[j]))
        if not math.isfinite(lane_pos_m) or abs(lane_pos_m - expected) > tol:
            why = " (moveToXY matched another point of a lane that comes near itself)" \
                if abs(lane_pos_m - expected) > 10.0 else ""
            return (f"ego's SUMO lane position {lane_pos_m:.2f} m on lane {lane_id}, not the {expected:.2f} m it "
                    f"drives at{why}")
        return ""


PROJECT_WINDOW_M = 6.0
"""Each grid point is projected onto the segments of its lane within this distance [m] of where the arc
lengths put it (the path is within the smoothing tolerance of the lane centre)."""
PROJECT_MAX_SEGMENTS = 48


def _segments(sh: np.ndarray) -> np.ndarray:
    d = np.diff(sh, axis=0)
    return d[np.hypot(*d.T) > 1e-6] if len(d) else d


def _joints(shapes: list[np.ndarray], closed: bool):
    """Per lane k, the joint at its end (onto the next lane with a shape; a junction lane of no shape takes
    the joint of the lanes around it): (sin theta, tan theta, gap), theta the turn from k's last segment to
    the next lane's first, gap the distance between k's end and the next lane's start [m]."""
    n = len(shapes)
    sin_t, tan_t, gap = np.zeros(n), np.zeros(n), np.zeros(n)
    for k in range(n):
        kk = k
        while kk >= 0 and not len(_segments(shapes[kk % n])) and (closed or kk > 0):
            kk -= 1
        a = _segments(shapes[kk % n]) if kk >= 0 else []
        j = k + 1
        while j < k + n and (closed or j < n) and not len(_segments(shapes[j % n])):
            j += 1
        if not len(a) or (not closed and j >= n):
            continue
        b = _segments(shapes[j % n])
        if not len(b):
            continue
        h0, h1 = math.atan2(a[-1][1], a[-1][0]), math.atan2(b[0][1], b[0][0])
        theta = min(abs(math.atan2(math.sin(h1 - h0), math.cos(h1 - h0))), 0.49 * math.pi)
        sin_t[k], tan_t[k] = math.sin(theta), math.tan(theta)
        gap[k] = float(np.hypot(*(shapes[j % n][0] - shapes[kk % n][-1])))
    return sin_t, tan_t, gap


def _bends(shapes: list[np.ndarray], closed: bool) -> np.ndarray:
    """Per lane: tan(theta / 2), theta the sharpest turn between consecutive segments of its shape or from
    its last segment onto the next lane's first (capped at 90 degrees)."""
    out = np.zeros(len(shapes))
    for k, sh in enumerate(shapes):
        nxt = shapes[(k + 1) % len(shapes)] if (closed or k + 1 < len(shapes)) else None
        pts = sh if nxt is None or len(nxt) < 2 else np.vstack([sh, nxt[1:2]])
        d = np.diff(pts, axis=0)
        d = d[np.hypot(*d.T) > 1e-6]
        if len(d) < 2:
            continue
        h = np.arctan2(d[:, 1], d[:, 0])
        turn = np.abs(np.angle(np.exp(1j * np.diff(h))))
        out[k] = math.tan(min(float(turn.max()), 0.5 * math.pi) / 2.0)
    return out


def _grid_lane_pos(path: ReferencePath, lm: LaneMap, shapes: list[np.ndarray]):
    """Per grid point of the path: the SUMO lane position of its projection onto its lane in the lane map
    (the lane position SUMO gives a point on the path's normal there; NaN where no lane of any length is)
    and that lane's index (-1: none)."""
    s = path.s_m
    out = np.full(len(s), np.nan)
    lane = np.full(len(s), -1, dtype=np.int64)
    gx, gy = path.grid[0], path.grid[1]
    lm.ds = float(path.ds_m)
    for k, lid in enumerate(lm.lane_ids):
        sel = np.flatnonzero((s >= lm.s_start_m[k]) & (s < lm.s_end_m[k]))
        span = lm.s_end_m[k] - lm.s_start_m[k]
        sh = shapes[k]
        if sel.size == 0 or span <= 1e-6 or len(sh) < 2:
            continue
        seg = np.hypot(*np.diff(sh, axis=0).T)
        cum = np.r_[0.0, np.cumsum(seg)]
        geo = float(cum[-1])
        if geo <= 0.0:
            continue
        u_exp = (s[sel] - lm.s_start_m[k]) * geo / span
        j0 = np.clip(np.searchsorted(cum, u_exp - PROJECT_WINDOW_M) - 1, 0, len(seg) - 1)
        cand = np.minimum(j0[:, None] + np.arange(PROJECT_MAX_SEGMENTS)[None, :], len(seg) - 1)
        a, b = sh[cand], sh[cand + 1]
        ab = b - a
        p = np.stack([gx[sel], gy[sel]], axis=1)[:, None, :]
        l2 = np.maximum((ab ** 2).sum(-1), 1e-18)
        t = np.clip(((p - a) * ab).sum(-1) / l2, 0.0, 1.0)
        d2 = ((p - (a + ab * t[..., None])) ** 2).sum(-1)
        d2 = np.where(seg[cand] > 0.0, d2, np.inf)
        best = np.argmin(d2, axis=1)
        r = np.arange(len(sel))
        jb = cand[r, best]
        off = cum[jb] + t[r, best] * seg[jb]
        out[sel] = off * (lm.sumo_len_m[k] / geo)
        lane[sel] = k
    return out, lane


__all__ = ["LaneMap", "LANE_POS_TOL_M", "BOUNDARY_TOL_M", "END_MARGIN_M", "JOINT_BEFORE_M", "JOINT_AFTER_M"]
