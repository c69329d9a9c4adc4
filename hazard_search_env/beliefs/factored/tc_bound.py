"""A rigorous, cheap upper bound on the shared-hazard term ``TC[Z_G | X]`` of a factored belief.

Pure math on arrays (numpy only).  Model and notation of
:mod:`~hazard_search_env.beliefs.factored.tc`
(eqs. 2, 3, 6 of Dames et al., CDC 2012): robot ``i`` of a shared-hazard component ``G`` works
(``W_i = 1``) with the joint law ``pi(W)`` of the working set (from the ``m_U``), marginals
``m_i``; given the targets a working robot reads ``z_i = 1`` with probability
``b_i = 1 - c a_i``, ``a_i = prod_j (1 - mu_ij)^{x_j}``, a failed one reads 0.

Derivation
----------
Given ``X = x`` the readings are independent channels ``z_i = W_i Y_i`` (``Y_i ~ Bern(b_i)``) of
the correlated ``W``; ``TC(x) = KL(P_x(Z) || prod_i P_x(z_i))``.  With ``Q = prod_i P_x(z_i)``
and two independent copies ``W, W'`` of the working set,

.. math::

    \\sum_z \\frac{P_x(z)^2}{Q(z)} = E_{W, W'} \\prod_i k_i(W_i, W'_i),\\qquad
    k_i(w, w') = \\sum_{z_i} \\frac{P(z_i | w) P(z_i | w')}{P_x(z_i)}
    = 1 + \\gamma_i (w - m_i)(w' - m_i),\\quad
    \\gamma_i = \\frac{b_i}{m_i (1 - m_i b_i)},

(``k_i(w, .)`` averages to 1 under ``Bern(m_i)`` for each ``w``, so it is ``1`` plus a multiple
of ``(w - m_i)(w' - m_i)``; the multiple is the coefficient of ``w w'``), hence the exact
identity

.. math::

    \\chi^2(P_x \\| Q) = \\sum_{T \\subseteq G, |T| \\geq 2} c_T^2 \\prod_{i \\in T}
    \\gamma_i(a_i),\\qquad c_T = E_\\pi \\prod_{i \\in T} (W_i - m_i)

(the singletons vanish: ``c_{i} = 0``).  ``KL <= log(1 + chi^2)`` and Jensen give
``TC[Z_G | X] = E_X TC(x) <= log(1 + E_X chi^2)``; generalized Hoelder bounds the joint moment
by one-robot ones, ``E prod_{i in T} gamma_i <= prod_{i in T} (E gamma_i^{|T|})^{1/|T|}``, and
each ``E gamma_i^k`` (``gamma_i`` decreases in ``a_i``) is bounded by

.. math::

    E g(a) = g(1) + \\int_0^1 |g'(t)| P(a \\le t) dt \\le g(1) + \\sum_l (g(t_l) - g(t_{l+1}))
    \\bar P(t_{l+1})

on a grid ``0 = t_0 < ... < t_L = 1`` with ``bar P(t) >= P(a <= t)``: the Chernoff bound
``min_theta exp(log E e^{theta u} - theta s)`` of ``P(u >= s)``, ``u = -log a = sum_j x_j l_ij``,
``s = -log t`` (zero beyond ``sum_j l_ij``), plus the probability that a cell with
``mu_ij = 1`` holds a target.  Every step is an inequality, so the result is an upper bound
(up to floating-point rounding of order ``1e-15`` relative); it costs ``O(M)`` per robot.

It is tight where the readings' correlation is weak, which is the common case: ``chi^2`` is
second order in the working indicators' covariances and carries the factor ``b_i (1 - m_i)``
of each robot, so a hazard that makes failures correlated but rare contributes little.
"""

from __future__ import annotations

import numpy as np

from hazard_search_env.beliefs.factored.subsets import members, moebius, work_moments

__all__ = ["component_tc_bound", "chi_square", "central_moments", "gamma_moment_bound"]

_THETA = 2.0 ** np.arange(-4, 9)  # Chernoff exponents
_S_GRID = np.geomspace(1e-4, 1.0, 120)  # fractions of sum l, plus s = 0 and s beyond
_ROUNDING = 1e-15
_DOOMED = 1e-9  # robots with m or 1 - m below this are bounded by h(m) (their W's entropy)


def central_moments(pw: np.ndarray, m1: np.ndarray) -> np.ndarray:
    """``c_T = E_pi prod_{i in T} (W_i - m_i)`` for every subset ``T`` (bitmask index).

    ``pw (2^n,)`` the law of the working set (bit ``i`` of the index = robot ``i`` works),
    ``m1 (n,)`` its marginals."""
    n = m1.shape[0]
    mem = members(n)  # (2^n, n): W's members
    dev = mem - m1[None, :]  # W_i - m_i
    tmask = members(n).astype(bool)  # (2^n subsets T, n)
    prods = np.prod(np.where(tmask[:, None, :], dev[None, :, :], 1.0), axis=-1)  # (T, W)
    return prods @ pw


def chi_square(b: np.ndarray, pw: np.ndarray, m1: np.ndarray) -> float:
    """``chi^2(P_x(Z) || prod_i P_x(z_i))`` given ``b (n,)`` (the exact identity above)."""
    n = m1.shape[0]
    gam = b / (m1 * (1.0 - m1 * b))
    ct = central_moments(pw, m1)
    tmask = members(n).astype(bool)
    big = tmask.sum(1) >= 2
    g_t = np.prod(np.where(tmask, gam[None, :], 1.0), axis=1)
    return float(np.sum((ct**2 * g_t)[big]))


def _log_mgf(p: np.ndarray, l_row: np.ndarray) -> np.ndarray:
    """``log E[e^{theta u}]`` for every ``theta`` of :data:`_THETA`, ``u = sum_j x_j l_j``."""
    with np.errstate(divide="ignore"):
        lp, lq = np.log(p), np.log1p(-p)
    return np.logaddexp(lq[None, :], lp[None, :] + _THETA[:, None] * l_row[None, :]).sum(-1)


def gamma_moment_bound(p: np.ndarray, mu_row: np.ndarray, m: float, c: float,
                       kmax: int) -> np.ndarray:
    """Upper bounds on ``E[gamma^k]``, ``k = 0..kmax``, for one robot (see the module notes).

    ``p (M,)`` target probabilities, ``mu_row (M,)`` the robot's detection probabilities,
    ``m`` its working probability (``0 < m < 1``), ``c = 1 - p_fp``."""
    sure = mu_row >= 1.0
    p_inf = 1.0 - float(np.prod(1.0 - p[sure]))  # a = 0 with at least this probability
    fin = (~sure) & (mu_row > 0.0) & (p > 0.0)
    l_row = -np.log1p(-mu_row[fin])
    u_max = float(l_row.sum())
    # s from beyond the support (bar P = p_inf) down to 0 (t = 1)
    s = np.concatenate([[u_max * (1.0 + 1e-9) + 1e-12], u_max * _S_GRID[::-1], [0.0]])
    t = np.exp(-s)  # ascending, t[-1] = 1
    t = np.concatenate([[0.0], t])  # t_0 = 0
    if fin.any():
        lm = _log_mgf(p[fin], l_row)
        with np.errstate(over="ignore"):
            cher = np.exp(np.min(lm[:, None] - _THETA[:, None] * s[None, :], axis=0))
        cher = np.where(s > u_max, 0.0, cher)
    else:
        cher = np.zeros_like(s)
    pbar = np.minimum(1.0, p_inf + cher)  # bar P(t_{l+1}) for l = 0..L-1
    pbar[-1] = 1.0
    b = 1.0 - c * t
    gam = b / (m * (1.0 - m * b))
    out = np.empty(kmax + 1)
    for k in range(kmax + 1):
        g = gam**k
        out[k] = g[-1] + float(np.sum((g[:-1] - g[1:]) * pbar))
    return out * (1.0 + _ROUNDING)


def component_tc_bound(p, r, mu, alpha, c: float, p_f: float) -> float:
    """Upper bound on ``TC[Z_G | X]`` (nats) of one shared-hazard component, ``O(n M + 4^n)``.

    Rows ``mu (n, M)``, ``alpha (n, K)`` of the component's robots, ``p (M,)``, ``r (K,)``;
    inputs assumed valid.  ``log(1 + sum_{|T| >= 2} c_T^2 prod_{i in T}
    (E gamma_i^{|T|})^{1/|T|})`` (module notes)."""
    n = mu.shape[0]
    if n < 2:
        return 0.0
    m_u, _ = work_moments(r, alpha, p_f, False)
    m1 = m_u[1 << np.arange(n)]
    doomed = (m1 < _DOOMED) | (m1 > 1.0 - _DOOMED)
    if doomed.any():  # gamma ~ 1/m or 1/(1 - m) overflows.  TC(Z_G) = TC(Z_rest) +
        # I(z_i; Z_rest) and, given X, I(z_i; Z_rest) <= I(W_i; Z_rest) <= H(W_i) = h(m_i)
        md = np.clip(m1[doomed], 0.0, 1.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            hb = -np.where(md > 0, md * np.log(md), 0.0) - np.where(md < 1, (1 - md)
                                                                    * np.log1p(-md), 0.0)
        extra = float(np.sum(hb))
        keep = ~doomed
        rest = component_tc_bound(p, r, mu[keep], alpha[keep], c, p_f) if keep.sum() > 1 else 0.0
        return rest + extra * (1.0 + _ROUNDING)
    pw = moebius(n) @ m_u
    ct = central_moments(pw, m1)
    # rounding of the Moebius sums (2^n alternating terms) and of the 2^n-term moment sums
    ct = np.abs(ct) + 4.0 ** n * 8.0 * np.finfo(float).eps
    eg = np.stack([gamma_moment_bound(p, mu[i], float(m1[i]), c, n) for i in range(n)])
    tmask = members(n).astype(bool)
    size = tmask.sum(1).astype(int)
    total = 0.0
    for t_idx in np.flatnonzero(size >= 2):
        k = size[t_idx]
        who = np.flatnonzero(tmask[t_idx])
        total += ct[t_idx] ** 2 * float(np.prod(eg[who, k] ** (1.0 / k)))
    return float(np.log1p(total)) * (1.0 + _ROUNDING) + _ROUNDING * total
