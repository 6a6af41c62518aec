"""Wang-type fuzzy basis functions for the adaptive estimate of a(x), the paper's eq. (3) (docs/model.md 3.5).

Singleton consequents, product inference, centre-average defuzzifier, Gaussian memberships::

    mu_j^i(z_j) = exp( -0.5 ((z_j - c_j^i) / w_j)^2 )                                   (3)
    xi_l(z)     = prod_j mu_j^{i_j(l)}(z_j) / sum_k prod_j mu_j^{i_j(k)}(z_j)          (3)
    a_hat_fz(z) = theta' xi(z)                                                          (3)

Two inputs x 5 sets = 25 rules; rule l = 5 i + j pairs set i of z1 with set j of z2. Every input is clipped
to its outer centres first, so the denominator is at least exp(-16) > 0 and xi is always finite.

Input options (docs/model.md 3.5; the choice is a gains field of the law, see smc_dob_fuzzy):

- ``FUZZY_INPUT_X1X2 = 0``, option A, seed-literal z = (x1, x2):
  x1 centres {-0.4, -0.2, 0, 0.2, 0.4} m, w = 0.2 m; x2 centres {-1, -0.5, 0, 0.5, 1} m/s, w = 0.5 m/s.
- ``FUZZY_INPUT_BETA_R = 1``, option B, physical z = (beta, r), beta = v_y / max(v_x, 1 m/s):
  beta centres {-0.08, -0.04, 0, 0.04, 0.08} rad, w = 0.04 rad; r centres {-0.8, -0.4, 0, 0.4, 0.8} rad/s,
  w = 0.4 rad/s.

In both options the 5 centres are evenly spaced with spacing equal to the width: c^i = -R + i R/2, w = R/2,
R the outer centre. The partition is fixed by docs/model.md; the constants below are its only copy.

Product inference separates: xi_{5i+j} = mu_1^i mu_2^j / (sum_i mu_1^i)(sum_j mu_2^j), which needs 10
exponentials instead of 25. :func:`fuzzy_basis` writes xi into ``out[off:off+25]`` (a preallocated segment
of the law's memory) and allocates nothing.
"""

from __future__ import annotations

import math

from numba import njit

from .base import Obs

N_SETS = 5  # Gaussian sets per input
N_RULES = N_SETS * N_SETS  # 25 rules

FUZZY_INPUT_X1X2 = 0  # option A: z = (x1 [m], x2 [m/s])
FUZZY_INPUT_BETA_R = 1  # option B: z = (beta [rad], r [rad/s])

# outer centre R of each input (the width is R/2): option A
X1_OUTER_M = 0.4
X2_OUTER_MPS = 1.0
# option B
BETA_OUTER_RAD = 0.08
R_OUTER_RADPS = 0.8


@njit(cache=True, error_model="numpy")
def fuzzy_partition(option):
    """(R1, w1, R2, w2): outer centre and width of input 1 and input 2 for ``option`` (0 = A, 1 = B)."""
    if option == FUZZY_INPUT_BETA_R:
        return BETA_OUTER_RAD, 0.5 * BETA_OUTER_RAD, R_OUTER_RADPS, 0.5 * R_OUTER_RADPS
    return X1_OUTER_M, 0.5 * X1_OUTER_M, X2_OUTER_MPS, 0.5 * X2_OUTER_MPS


@njit(cache=True, error_model="numpy")
def fuzzy_inputs(option, x1, x2, obs):
    """The fuzzy input pair z = (z1, z2): (x1 [m], x2 [m/s]) for option A, (beta [rad], r [rad/s]) for B."""
    if option == FUZZY_INPUT_BETA_R:
        vx = max(obs[Obs.VX_MPS], 1.0)
        return obs[Obs.VY_MPS] / vx, obs[Obs.R_RADPS]
    return x1, x2


@njit(cache=True, error_model="numpy")
def fuzzy_basis(z1, z2, r1, w1, r2, w2, out, off):
    """Write the 25 fuzzy basis functions xi(z) (eq. 3) into ``out[off:off + 25]``.

    Parameters
    ----------
    z1, z2 : float
        Fuzzy inputs (units of the chosen option); clipped to [-R1, R1] and [-R2, R2].
    r1, w1, r2, w2 : float
        Outer centre and Gaussian width of each input (same units as the input), see
        :func:`fuzzy_partition`. Centres are -R + i R/2, i = 0..4.
    out : float64 array
        Destination; ``out[off + 5 i + j]`` receives the rule (set i of z1, set j of z2).
    off : int
        Start index in ``out``.

    Returns
    -------
    float
        The centre-average denominator sum_k prod_j mu (> 0), for diagnostics.
    """
    if z1 > r1:
        z1 = r1
    elif z1 < -r1:
        z1 = -r1
    if z2 > r2:
        z2 = r2
    elif z2 < -r2:
        z2 = -r2
    step1 = 0.5 * r1
    step2 = 0.5 * r2
    # memberships of z2 go to the slots of row i = 0 first; rows 4..1 are filled from them, row 0 last
    s2 = 0.0
    for j in range(N_SETS):
        u = (z2 - (-r2 + j * step2)) / w2
        m2 = math.exp(-0.5 * u * u)
        out[off + j] = m2
        s2 += m2
    s1 = 0.0
    for ii in range(N_SETS):
        i = N_SETS - 1 - ii
        u = (z1 - (-r1 + i * step1)) / w1
        m1 = math.exp(-0.5 * u * u)
        s1 += m1
        for j in range(N_SETS):
            out[off + N_SETS * i + j] = m1 * out[off + j]
    den = s1 * s2
    inv = 1.0 / den
    for k in range(N_RULES):
        out[off + k] *= inv
    return den
