"""Products over cells and over subsets of robots, shared by the factored belief's information
(:mod:`~hazard_search_env.beliefs.factored.information`), its total correlation
(:mod:`~hazard_search_env.beliefs.factored.tc`) and the certificate
(:mod:`~hazard_search_env.beliefs.factored.tc_bound`).  Subsets of ``n`` robots are bitmasks
``U`` in ``0 .. 2^n - 1`` (bit ``i``: robot ``i``)."""

from __future__ import annotations

import numpy as np

__all__ = ["LOG_FLOOR", "loo_prod", "members", "moebius", "subset_moments", "subset_tables",
           "work_moments"]

#: ``log(1 - x)`` at ``x = 1``: ``e^{-700 s}`` is 0 to double precision for ``Re s >= 1``.
LOG_FLOOR = -700.0


def loo_prod(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Product over the last axis and the leave-one-out products (prefix times suffix)."""
    m = f.shape[-1]
    if m == 0:
        return np.ones(f.shape[:-1], f.dtype), f.copy()
    pre = np.empty_like(f)
    suf = np.empty_like(f)
    pre[..., 0] = 1.0
    suf[..., -1] = 1.0
    if m > 1:
        np.cumprod(f[..., :-1], axis=-1, out=pre[..., 1:])
        np.cumprod(f[..., :0:-1], axis=-1, out=suf[..., -2::-1])
    total = pre[..., -1] * f[..., -1]
    pre *= suf
    return total, pre


def members(n: int) -> np.ndarray:
    """``(2^n, n)`` 0/1 membership of robot ``i`` in bitmask subset ``U``."""
    idx = np.arange(1 << n)
    return ((idx[:, None] >> np.arange(n)[None, :]) & 1).astype(float)


def moebius(n: int) -> np.ndarray:
    """``A[W, U] = [W subset U] (-1)^{|U| - |W|}``: ``P_W = A @ m``."""
    idx = np.arange(1 << n)
    sub = (idx[:, None] & ~idx[None, :]) == 0  # sub[W, U]: W subset U
    pop = members(n).sum(1)
    return sub * (-1.0) ** (pop[None, :] - pop[:, None])


def subset_tables(n: int, c: float):
    """Matrices of ``P = A @ (m * (B @ (cv * E)))`` over bitmask subsets of ``n`` robots.

    ``B[U, V] = [V subset U]``, ``cv[V] = (-c)^{|V|}``, ``A[z, U] = (-1)^{|U - z|} [z subset U]``
    (``z`` the set of robots reading 1).
    """
    size = 1 << n
    idx = np.arange(size)
    sub = (idx[None, :] & ~idx[:, None]) == 0  # sub[U, V]: V subset U
    pop = np.array([bin(v).count("1") for v in idx])
    b = sub.astype(float)
    cv = (-c) ** pop
    a = sub.T * (-1.0) ** (pop[None, :] - pop[:, None])  # a[z, U] = [z subset U] (-1)^{|U|-|z|}
    return a, b, cv, pop


def subset_moments(q, log_one_minus, mem, grad):
    """``prod_j (1 - q_j + q_j prod_{i in U} (1 - x_ij))`` for every subset ``U``: ``(2^n,)``,
    from ``log_one_minus = log(1 - x)`` ``(n, M)`` (floored by the caller; how it is taken,
    ``log(1 - x)`` or ``log1p(-x)``, is the caller's rule, on which its bits depend).

    With ``grad`` also the derivative w.r.t. ``x_ij`` as ``(2^n, n, M)``.
    """
    lo = log_one_minus
    prod_u = np.exp(mem @ lo)  # (2^n, M)
    f = 1.0 - q[None, :] + q[None, :] * prod_u
    if not grad:
        return np.prod(f, axis=-1)
    e, loo = loo_prod(f)  # (2^n,), (2^n, M)
    n = lo.shape[0]
    d = np.zeros((mem.shape[0], n, lo.shape[1]))
    for i in range(n):
        # d prod_{i' in U} (1 - x_i'j) / d x_ij = -[i in U] prod_{i' in U, i' != i}
        others = mem.copy()
        others[:, i] = 0.0
        po = np.exp(others @ lo)
        d[:, i, :] = -mem[:, i:i + 1] * q[None, :] * po * loo
    return e, d


def work_moments(r, alpha, p_f, grad):
    """The joint working probabilities ``m_U = (1 - p_f)^{|U|} prod_k (1 - r_k + r_k prod_{i in
    U} (1 - alpha_ik))`` (eq. 2: every robot of ``U`` works) and, with ``grad``, ``d m_U / d
    alpha_ik`` as ``(2^n, n, K)`` (else ``None``)."""
    n, _ = alpha.shape
    mem = members(n)
    lead = (1.0 - p_f) ** mem.sum(1)
    with np.errstate(divide="ignore"):
        lo = np.maximum(np.log1p(-alpha), LOG_FLOOR)
    if not grad:
        return lead * subset_moments(r, lo, mem, False), None
    g, d = subset_moments(r, lo, mem, True)
    return lead * g, lead[:, None, None] * d
