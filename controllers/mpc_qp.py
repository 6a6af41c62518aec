"""The linear time-varying MPC of :mod:`controllers.mpc`: its prediction model and its quadratic program,
solved with OSQP (Stellato, Banjac, Goulart, Bemporad, Boyd, *OSQP: an operator splitting solver for
quadratic programs*, Math. Prog. Comp. 2020).

**Error model** (the linear single-track model with axle stiffnesses, Rajamani, *Vehicle Dynamics and
Control*, 2nd ed., sec. 2.3, in the path frame, with the steering actuator as a state). State
x = [e_y, e_psi, v_y, r, delta], input u = d delta / dt [rad/s], at speed v, path curvature kappa and a
lateral disturbance d on e_y_dot (the plant's (P4)):

    e_y_dot   = v e_psi + v_y + d                               (P4 linearised in e_psi)
    e_psi_dot = r - v kappa                                     (P5 with s_dot = v)
    v_y_dot   = a11 v_y + a12 r + b1 delta                      (P1, linear tyres, cos delta = 1)
    r_dot     = a21 v_y + a22 r + b2 delta                      (P2)
    delta_dot = u
    a11 = -(C_f + C_r)/(m v),  a12 = (l_r C_r - l_f C_f)/(m v) - v,  b1 = C_f / m
    a21 = (l_r C_r - l_f C_f)/(I_z v),  a22 = -(l_f^2 C_f + l_r^2 C_r)/(I_z v),  b2 = l_f C_f / I_z

d is the disturbance observer's estimate at the solve (:mod:`controllers.mpc`), held over the horizon (0
with the observer off).

**Time-varying along the horizon**: prediction step k (of ``dt_pred_s``) uses the speed and curvature the
road has where the vehicle will be: s_k = s_0 + sum of v_j dt, v_k = v_0 + v_ref(s_k) - v_ref(s_0) (the
speed profile's changes from the current speed, so a car-following cap carries on), kappa_k at the
middle of the step. Each step is discretised exactly (zero-order hold on u, kappa and d, the exponential
of the augmented matrix), so x_{k+1} = A_k x_k + B_k u_k + E_k [kappa_k, d].

**Road feed-forward**: the reference at step k is the model's steady state on the road there (e_y = 0,
r = v_k kappa_k, and the v_y, delta that hold it; e_psi = -(v_y + d) / v_k, the heading that a steady
turn needs), so a constant curve is tracked without offset and the steering that the road demands costs
nothing.

**Cost and constraints** (condensed: the N rates are the variables):

    min  sum_{k=1..N} [ q_ey e_y,k^2 + q_epsi (e_psi,k - e_psi_ref,k)^2 + r_delta (delta_k - delta_ref,k)^2
                        + q_yl (e_y,k + L_s e_psi,k)^2 ]  +  sum_{k=0..N-1} r_rate u_k^2
    s.t. |u_k| <= rate_max,  |delta_k| <= delta_max         (the configuration's actuator limits)

(q_yl weighs the look-ahead error y_L of (P6), the output the fair comparison ranks; 0 by default.)
delta_k = delta_0 + dt sum_{j<k} u_j exactly, so the constraint matrix is constant and only the cost and
the bounds change between solves; the problem is always feasible while |delta_0| <= delta_max. A solve
that OSQP does not report as solved (max iterations, infeasible, non-finite data or result, data it
refuses) is a failure: the plan in
memory, the last feasible one, stays in force (it is indexed by time, so it runs on), and the failure is
counted. The solver settings are fixed (no adaptation timed by the wall clock), so the same inputs give
the same plan, and the runs stay deterministic.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from numba import njit

NX = 5  # e_y, e_psi, v_y, r, delta
EY, EPSI, VY, R, DELTA = range(NX)
V_MIN_MPS = 1.0  # the model's 1/v terms use max(v, 1 m/s), as the plant's slip angles do


@dataclass(frozen=True)
class Vehicle:
    """The nominal single-track parameters the MPC predicts with (SI)."""

    mass_kg: float
    iz_kgm2: float
    lf_m: float
    lr_m: float
    cf_n_per_rad: float
    cr_n_per_rad: float


@dataclass(frozen=True)
class Weights:
    """Cost weights and horizon (:class:`controllers.mpc.MPCGains` carries them as gains)."""

    q_ey: float  # [1/m^2]
    q_epsi: float  # [1/rad^2]
    r_delta: float  # [1/rad^2]
    r_rate: float  # [s^2/rad^2]
    n: int  # horizon (prediction steps)
    dt_s: float  # prediction step [s]
    q_yl: float = 0.0  # on the look-ahead error e_y + L_s e_psi [1/m^2]
    ls_m: float = 0.0  # its L_s [m]


def vehicle_array(veh: Vehicle) -> np.ndarray:
    """The vehicle as the compiled functions take it: [m, I_z, l_f, l_r, C_f, C_r]."""
    return np.array([veh.mass_kg, veh.iz_kgm2, veh.lf_m, veh.lr_m, veh.cf_n_per_rad, veh.cr_n_per_rad])


@njit(cache=True, error_model="numpy")
def continuous_model(veh, v_mps, a, b, e):
    """(A, B, E) of the error model at speed ``v_mps`` into ``a`` (5, 5), ``b`` (5,) for u and ``e``
    (5, 2) for the road terms w = [kappa, d]: dx/dt = A x + B u + E w (the module docstring)."""
    m, iz, lf, lr, cf, cr = veh[0], veh[1], veh[2], veh[3], veh[4], veh[5]
    v = max(v_mps, V_MIN_MPS)
    a[:, :] = 0.0
    a[EY, EPSI] = v
    a[EY, VY] = 1.0
    a[EPSI, R] = 1.0
    a[VY, VY] = -(cf + cr) / (m * v)
    a[VY, R] = (lr * cr - lf * cf) / (m * v) - v
    a[VY, DELTA] = cf / m
    a[R, VY] = (lr * cr - lf * cf) / (iz * v)
    a[R, R] = -(lf * lf * cf + lr * lr * cr) / (iz * v)
    a[R, DELTA] = lf * cf / iz
    b[:] = 0.0
    b[DELTA] = 1.0
    e[:, :] = 0.0
    e[EPSI, 0] = -v
    e[EY, 1] = 1.0


@njit(cache=True, error_model="numpy")
def _matmul_into(a, b, out):
    n = a.shape[0]
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for k in range(n):
                acc += a[i, k] * b[k, j]
            out[i, j] = acc


@njit(cache=True, error_model="numpy")
def expm_small(mtx):
    """exp(mtx) of a small dense matrix: Taylor series of order 14 after scaling by 2^-j to a norm below
    1/2, then j squarings (truncation below 1e-16 relative; a test checks it against
    ``scipy.linalg.expm``). Not scipy's: on the loaded 2-core machine its Pade step took 6 ms per 7x7
    matrix (its LAPACK calls); this takes a few microseconds."""
    n = mtx.shape[0]
    norm = 0.0
    for i in range(n):
        row = 0.0
        for j in range(n):
            row += abs(mtx[i, j])
        norm = max(norm, row)
    sq = 0
    while norm > 0.5:
        norm *= 0.5
        sq += 1
    x = mtx * (0.5 ** sq)
    out = np.eye(n)
    term = np.eye(n)
    tmp = np.empty((n, n))
    for k in range(1, 15):
        _matmul_into(term, x, tmp)
        for i in range(n):
            for j in range(n):
                term[i, j] = tmp[i, j] / k
                out[i, j] += term[i, j]
    for _ in range(sq):
        _matmul_into(out, out, tmp)
        out[:, :] = tmp
    return out


@njit(cache=True, error_model="numpy")
def discretise(veh, v_mps, dt_s):
    """Zero-order-hold discretisation at speed ``v_mps`` over ``dt_s``: (Ad (5, 5), Bd (5,), Ed (5, 2)),
    exact (the exponential of the augmented [[A, B, E], [0, 0, 0]] dt)."""
    a = np.zeros((NX, NX))
    b = np.zeros(NX)
    e = np.zeros((NX, 2))
    continuous_model(veh, v_mps, a, b, e)
    aug = np.zeros((NX + 3, NX + 3))
    aug[:NX, :NX] = a * dt_s
    aug[:NX, NX] = b * dt_s
    aug[:NX, NX + 1:] = e * dt_s
    ex = expm_small(aug)
    return ex[:NX, :NX].copy(), ex[:NX, NX].copy(), ex[:NX, NX + 1:].copy()


@njit(cache=True, error_model="numpy")
def steady_state(veh, v_mps, kappa_1pm, d_mps):
    """The model's steady state on a curve of curvature ``kappa_1pm`` at ``v_mps`` under the lateral
    disturbance ``d_mps``, with e_y = 0: [0, e_psi, v_y, r, delta] (r = v kappa; v_y and delta from
    v_y_dot = r_dot = 0; e_psi = -(v_y + d) / v, the heading that holds e_y)."""
    a = np.zeros((NX, NX))
    b = np.zeros(NX)
    e = np.zeros((NX, 2))
    v = max(v_mps, V_MIN_MPS)
    continuous_model(veh, v, a, b, e)
    r = v * kappa_1pm
    a11, b1, a12 = a[VY, VY], a[VY, DELTA], a[VY, R]
    a21, b2, a22 = a[R, VY], a[R, DELTA], a[R, R]
    det = a11 * b2 - b1 * a21
    rhs1 = -a12 * r
    rhs2 = -a22 * r
    out = np.zeros(NX)
    out[VY] = (rhs1 * b2 - b1 * rhs2) / det
    out[DELTA] = (a11 * rhs2 - a21 * rhs1) / det
    out[R] = r
    out[EPSI] = -(out[VY] + d_mps) / v
    return out


@njit(cache=True, error_model="numpy")
def predict(veh, v, kappa, d_mps, x0, u, dt_s):
    """The model's prediction x_0..x_N (N + 1, 5) from x0 under the rates ``u`` (N,) at the speeds ``v``
    and curvatures ``kappa`` of the N steps and the disturbance ``d_mps`` (held): the trajectory the QP's
    cost is taken on."""
    n = v.shape[0]
    xs = np.zeros((n + 1, NX))
    xs[0] = x0
    for k in range(n):
        ad, bd, ed = discretise(veh, v[k], dt_s)
        xs[k + 1] = ad @ xs[k] + bd * u[k] + ed[:, 0] * kappa[k] + ed[:, 1] * d_mps
    return xs


@dataclass(frozen=True, eq=False)
class RoadTable:
    """The road as the planner samples it: curvature [1/m] and speed profile [m/s] on an arc-length grid
    [m], linear between grid points; a closed circuit (``closed``, of ``length_m``) wraps, an open path
    holds its ends. Called as ``road(s) -> (kappa, v_ref)`` like any road callable; :func:`horizon_road`
    samples it in compiled code (on the 2-core machine the Python ``np.interp`` calls of a solve took
    longer than OSQP's solve)."""

    s_m: np.ndarray
    kappa_1pm: np.ndarray
    v_ref_mps: np.ndarray
    closed: bool
    length_m: float

    @classmethod
    def of(cls, s_m, kappa_1pm, v_ref_mps, closed: bool, length_m: float) -> "RoadTable":
        """The table of a path's grid; a closed one gets its first point again at ``length_m``, so that
        interpolation wraps over the seam."""
        s, k, v = (np.asarray(a, float) for a in (s_m, kappa_1pm, v_ref_mps))
        if closed:
            s, k, v = np.r_[s, length_m], np.r_[k, k[0]], np.r_[v, v[0]]
        return cls(np.ascontiguousarray(s), np.ascontiguousarray(k), np.ascontiguousarray(v), bool(closed),
                   float(length_m))

    def __call__(self, s) -> tuple[np.ndarray, np.ndarray]:
        s = np.asarray(s, float)
        if self.closed:
            s = np.mod(s, self.length_m)
        return np.interp(s, self.s_m, self.kappa_1pm), np.interp(s, self.s_m, self.v_ref_mps)


@njit(cache=True, error_model="numpy")
def _horizon_road_table(s0_m, v0_mps, n, dt, s_axis, kap_axis, vref_axis, closed, length):
    """:func:`horizon_road` on a :class:`RoadTable`'s arrays, compiled (the same arithmetic)."""
    s0 = np.array([s0_m])
    if closed:
        s0 = np.mod(s0, length)
    vr0 = np.interp(s0, s_axis, vref_axis)[0]
    v = np.full(n, max(v0_mps, V_MIN_MPS))
    kap = np.zeros(n)
    for _ in range(2):
        s_mid = s0_m + dt * np.cumsum(v) - 0.5 * dt * v
        if closed:
            s_mid = np.mod(s_mid, length)
        kap = np.interp(s_mid, s_axis, kap_axis)
        vr = np.interp(s_mid, s_axis, vref_axis)
        v = np.maximum(v0_mps + vr - vr0, V_MIN_MPS)
    return v, kap


def horizon_road(s0_m: float, v0_mps: float, w: Weights,
                 road: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]):
    """Speeds v_k and curvatures kappa_k of the N prediction steps (at each step's middle), from the road's
    curvature and speed profile ``road(s) -> (kappa, v_ref)``: the predicted arc length advances with the
    predicted speed, v_k = v_0 + v_ref(s_k) - v_ref(s_0) (at least 1 m/s). A :class:`RoadTable` is
    sampled in compiled code, any other callable in Python."""
    n, dt = w.n, w.dt_s
    if isinstance(road, RoadTable):
        return _horizon_road_table(float(s0_m), float(v0_mps), n, float(dt), road.s_m, road.kappa_1pm,
                                   road.v_ref_mps, road.closed, road.length_m)
    _k0, vr0 = road(np.array([s0_m]))
    v = np.full(n, max(v0_mps, V_MIN_MPS))
    for _ in range(2):  # the speeds move the sample points, which move the speeds: two passes suffice
        s_mid = s0_m + dt * np.cumsum(v) - 0.5 * dt * v
        kap, vr = road(s_mid)
        v = np.maximum(v0_mps + vr - vr0[0], V_MIN_MPS)
    return v, kap


@njit(cache=True, error_model="numpy")
def condensed(veh, v, kappa, d_mps, x0, q_ey, q_epsi, r_delta, r_rate, q_yl, ls_m, dt_s):
    """The condensed QP 1/2 U' H U + f' U of the module docstring over the N = len(v) steps at speeds
    ``v`` and curvatures ``kappa`` under the disturbance estimate ``d_mps`` (held over the horizon), from
    the state x0 (5,): (H (N, N), f (N,)). x_k = free_k + S_k U, with free_k the response to U = 0 (the
    road terms included) and S_k = d x_k / d U. ``q_yl`` weighs the look-ahead error e_y + L_s e_psi
    (``ls_m`` = L_s) against 0."""
    n = v.shape[0]
    qd = np.zeros(NX)
    qd[EY], qd[EPSI], qd[DELTA] = q_ey, q_epsi, r_delta
    h = np.zeros((n, n))
    f = np.zeros(n)
    s_mat = np.zeros((NX, n))
    free = x0.copy()
    ad, bd, ed = discretise(veh, v[0], dt_s)
    ref = steady_state(veh, v[0], kappa[0], d_mps)
    for k in range(n):
        if k > 0 and v[k] != v[k - 1]:  # a constant speed (a straight, a held profile) keeps its steps
            ad, bd, ed = discretise(veh, v[k], dt_s)
        if k > 0 and (v[k] != v[k - 1] or kappa[k] != kappa[k - 1]):
            ref = steady_state(veh, v[k], kappa[k], d_mps)
        s_mat = ad @ s_mat
        s_mat[:, k] += bd
        free = ad @ free + ed[:, 0] * kappa[k] + ed[:, 1] * d_mps
        for i in range(NX):
            if qd[i] == 0.0:
                continue
            err = free[i] - ref[i]
            for p in range(k + 1):  # S_k is zero beyond column k
                sp = s_mat[i, p] * qd[i]
                f[p] += sp * err
                for q in range(k + 1):
                    h[p, q] += sp * s_mat[i, q]
        if q_yl != 0.0:
            err = free[EY] + ls_m * free[EPSI]
            for p in range(k + 1):
                sp = q_yl * (s_mat[EY, p] + ls_m * s_mat[EPSI, p])
                f[p] += sp * err
                for q in range(k + 1):
                    h[p, q] += sp * (s_mat[EY, q] + ls_m * s_mat[EPSI, q])
    for p in range(n):
        h[p, p] += r_rate
    return 2.0 * h, 2.0 * f


@dataclass
class PlanStats:
    """What a run's summary reports of its planner: solves, failures and the wall time of each solve."""

    solves: int = 0
    failures: int = 0
    times_s: list = field(default_factory=list)

    def summary(self) -> dict:
        """``mpc_solves``, ``mpc_failures``, ``mpc_solve_median_s``, ``mpc_solve_p99_s`` (NaN without a
        solve): the run summary's fields of the planner."""
        t = np.asarray(self.times_s, float)
        return {
            "mpc_solves": self.solves,
            "mpc_failures": self.failures,
            "mpc_solve_median_s": float(np.median(t)) if t.size else math.nan,
            "mpc_solve_p99_s": float(np.percentile(t, 99)) if t.size else math.nan,
        }


class LTVProblem:
    """The OSQP problem of one run: set up at the first solve, then updated (cost, bounds, warm start).

    ``solve(x0, s0, t0)`` returns (ok, u, delta) with u the N planned rates and delta the N + 1 planned
    steering angles from delta_0 on; ``ok`` is False on a failure (then u and delta are those of no use)."""

    def __init__(self, veh: Vehicle, w: Weights, delta_max_rad: float, rate_max_radps: float,
                 road: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]], max_iter: int = 4000,
                 eps: float = 1e-6):
        self.veh, self.w, self.road = veh, w, road
        self._veh = vehicle_array(veh)
        self.delta_max = float(delta_max_rad)
        self.rate_max = float(rate_max_radps) if math.isfinite(rate_max_radps) else 1e6
        self.max_iter, self.eps = int(max_iter), float(eps)
        n = w.n
        self._a = np.vstack([np.eye(n), w.dt_s * np.tril(np.ones((n, n)))])
        self._solver = None
        self._last_u: np.ndarray | None = None
        self._last_t0 = math.nan
        # load OSQP, scipy.sparse and the compiled QP builder now, so that the first solve's time is a
        # solve's (the loop creates the planner before its clock starts)
        import osqp  # noqa: F401
        from scipy import sparse  # noqa: F401

        z = np.zeros(n)
        condensed(self._veh, z + 10.0, z, 0.0, np.zeros(NX), w.q_ey, w.q_epsi, w.r_delta, w.r_rate, w.q_yl,
                  w.ls_m, w.dt_s)

    def _setup(self, h, f, lo, hi) -> None:
        import osqp
        from scipy import sparse

        self._solver = osqp.OSQP()
        self._solver.setup(_triu_csc(h), f, sparse.csc_matrix(self._a), lo, hi,
                           verbose=False, eps_abs=self.eps, eps_rel=self.eps, max_iter=self.max_iter,
                           polishing=False, adaptive_rho=True, adaptive_rho_interval=25, warm_starting=True,
                           check_termination=25)

    def bounds(self, delta0: float) -> tuple[np.ndarray, np.ndarray]:
        """(l, u) of the constraints [u_0..u_N-1; delta_1 - delta_0 .. delta_N - delta_0] from the steering
        angle ``delta0`` [rad] (clipped into the limits): the rate and angle limits."""
        n = self.w.n
        d0 = min(max(delta0, -self.delta_max), self.delta_max)
        lo = np.empty(2 * n)
        hi = np.empty(2 * n)
        lo[:n], hi[:n] = -self.rate_max, self.rate_max
        lo[n:], hi[n:] = -self.delta_max - d0, self.delta_max - d0
        return lo, hi

    def build(self, x0: np.ndarray, s0_m: float, v0_mps: float, d_mps: float = 0.0):
        """(H, f) of the QP at the current state (5,), arc length, speed and disturbance estimate."""
        v, kap = horizon_road(s0_m, v0_mps, self.w, self.road)
        w = self.w
        return condensed(self._veh, v, kap, float(d_mps), np.asarray(x0, float), w.q_ey, w.q_epsi, w.r_delta,
                         w.r_rate, w.q_yl, w.ls_m, w.dt_s)

    def _update_and_solve(self, h, f, lo, hi, u0) -> tuple[int, np.ndarray | None]:
        """OSQP's update, warm start (``u0`` or None) and solve on the extension object that its Python
        wrapper drives (``osqp.OSQP._solver``: the same C calls, without the wrapper's per-call bookkeeping
        for derivatives and its result namespace, which took as long as the solve); (status, x)."""
        ext = getattr(self._solver, "_solver", None)
        if ext is None or not hasattr(ext, "update_data_vec"):  # another osqp than 1.x: its public API
            self._solver.update(Px=_triu_csc_data(h), q=f, l=lo, u=hi)
            if u0 is not None:
                self._solver.warm_start(x=u0)
            res = self._solver.solve(raise_error=False)
            return res.info.status_val, res.x
        ext.update_data_vec(q=f, l=lo, u=hi)  # finite bounds: the wrapper's clip at OSQP_INFTY is a no-op
        ext.update_data_mat(P_x=_triu_csc_data(h), P_i=None, A_x=None, A_i=None)
        if u0 is not None:
            ext.warm_start(u0, None)
        ext.solve()
        return ext.info.status_val, ext.solution.x

    def solve(self, x0: np.ndarray, s0_m: float, v0_mps: float, t0_s: float, d_mps: float = 0.0):
        """Solve at state ``x0`` (5,), arc length ``s0_m`` [m], speed ``v0_mps`` [m/s], time ``t0_s`` [s]
        (for the warm start's shift) and disturbance estimate ``d_mps`` [m/s]: (ok, u [rad/s] (N,),
        delta [rad] (N + 1,)), or (False, None, None) when OSQP did not report the problem solved."""
        import osqp

        n, dt = self.w.n, self.w.dt_s
        h, f = self.build(x0, s0_m, v0_mps, d_mps)
        lo, hi = self.bounds(float(x0[DELTA]))
        if not math.isfinite(float(h.sum()) + float(f.sum()) + float(lo.sum())):  # NaN or inf anywhere
            return False, None, None  # a non-finite state or road: nothing to solve (the kernel will say why)
        try:
            if self._solver is None:
                self._setup(h, f, lo, hi)
                res = self._solver.solve(raise_error=False)
                status, u = res.info.status_val, res.x
            else:
                u0 = None
                if self._last_u is not None:  # warm start: the last plan, shifted by the time elapsed
                    tk = (t0_s - self._last_t0) / dt + np.arange(n)
                    u0 = np.clip(np.interp(tk, np.arange(n), self._last_u, right=self._last_u[-1]),
                                 -self.rate_max, self.rate_max)
                status, u = self._update_and_solve(h, f, lo, hi, u0)
        except (ValueError, osqp.OSQPException):  # OSQP refused the data: a failure, set up afresh next time
            self._solver = None
            return False, None, None
        ok = status == 1 and u is not None and math.isfinite(float(u.sum()))
        if not ok:
            return False, None, None
        u = np.clip(u, -self.rate_max, self.rate_max)
        d0 = min(max(float(x0[DELTA]), -self.delta_max), self.delta_max)
        delta = np.empty(n + 1)
        delta[0] = 0.0
        np.cumsum(u, out=delta[1:])
        delta = np.clip(d0 + dt * delta, -self.delta_max, self.delta_max)
        self._last_u, self._last_t0 = u, t0_s
        return True, u, delta


_TRIL: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _triu_csc_data(h: np.ndarray) -> np.ndarray:
    """The upper triangle of a dense symmetric matrix in CSC order (column by column, rows 0..j): the
    data of :func:`_triu_csc`, whose pattern is the whole triangle (an entry that happens to be 0 stays)."""
    n = h.shape[0]
    idx = _TRIL.get(n)
    if idx is None:  # np.tril_indices costs more than OSQP's update: once per horizon length
        idx = _TRIL[n] = np.tril_indices(n)
    return h.T[idx]


def _triu_csc(h: np.ndarray):
    """The upper triangle of ``h`` as a CSC matrix with the full triangle's pattern."""
    from scipy import sparse

    n = h.shape[0]
    indptr = np.concatenate([[0], np.cumsum(np.arange(1, n + 1))])
    indices = np.concatenate([np.arange(j + 1) for j in range(n)])
    return sparse.csc_matrix((_triu_csc_data(h), indices, indptr), shape=(n, n))


def timed(fn, stats: PlanStats, *args):
    """Call ``fn(*args)`` -> (ok, ...), count it in ``stats`` (a solve, maybe a failure, its wall time)."""
    t0 = time.perf_counter()
    out = fn(*args)
    stats.times_s.append(time.perf_counter() - t0)
    stats.solves += 1
    if not out[0]:
        stats.failures += 1
    return out
