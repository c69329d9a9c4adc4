"""Mutual information of a clique's binary readings for a *factored* (product-Bernoulli) belief.

Pure math on arrays (numpy only, no environment state).  The belief is factored: targets
``x_j ~ Bernoulli(p_j)`` independent over the ``M`` target cells, hazards ``h_k ~ Bernoulli(r_k)``
independent over the ``K`` hazard cells, ``X`` independent of ``H``.  Model (eqs. 2, 3, 6 of
Dames et al., CDC 2012; the same as the exact engine :mod:`~hazard_search_env.beliefs.exact.mi`):
robot ``i``
works with probability ``w_i(H) = (1 - p_f) prod_k (1 - alpha_ik)^{h_k}`` (eq. 2); a failed robot
reads ``z_i = 0``; a working robot reads ``z_i = 0`` with probability ``c a_i(X)``,
``c = 1 - p_fp``, ``a_i(X) = prod_j (1 - mu_ij)^{x_j}`` (eq. 3), independently given ``X``.
Failures are marginalized: only ``Z`` is observed.

Method
------
The exact identity (``TC`` the total correlation of the readings given the targets)

.. math::

    I[X; Z] = H[Z] - \\sum_i H[z_i \\mid X] + TC[Z \\mid X]

splits the information into

* ``H[Z]``, exact in closed form: with ``m_U = P(all robots of U work)
  = (1 - p_f)^{|U|} prod_k (1 - r_k + r_k prod_{i in U} (1 - alpha_ik))`` and the joint moments
  ``E_V = E[prod_{i in V} a_i] = prod_j (1 - p_j + p_j prod_{i in V} (1 - mu_ij))``,
  ``P(Z = z) = sum_{T subset S0(z)} (-1)^{|T|} m_{S1 u T} sum_{V subset S1 u T} (-c)^{|V|} E_V``
  (inclusion-exclusion), ``O(4^n + 2^n n (M + K))``;
* the one-robot terms ``H[z_i | X] = E h(w_i (1 - c a_i))`` (``h`` the binary entropy,
  ``w_i = m_{{i}}``), which need ``E[f(a)]`` for two non-polynomial ``f``; both are written as
  linear functionals of the moments ``E[a^s] = prod_j (1 - p_j + p_j (1 - mu_j)^s)`` at a fixed
  set of (real and complex) exponents ``s`` plus closed forms, so the cost is
  ``O(N_s M)`` with ``N_s`` about 130 exponents, vectorized over robots, nodes and cells:

  - ``E[(1 - c a) log(1 - c a)] = -c E[a] + S``, ``S = sum_{k >= 2} g(k)``,
    ``g(t) = c^t E[a^t] / (t (t - 1))`` (positive terms, slow: ``c = 0.99``).  The sum is done by
    the **Abel-Plana formula** from ``K = 8``: ``sum_{k >= K} g(k) = g(K)/2 + int_K^inf g(t) dt
    - 2 int_0^inf Im g(K + iy) / (e^{2 pi y} - 1) dy`` (``g`` is analytic and bounded for
    ``Re t >= K``), the first integral by the trapezoid rule after ``t = K + exp(tau - e^{-tau})``
    (30 nodes, step 0.4, more when ``p_fp < 0.01``: the range ends where ``c^t <= e^{-40}``),
    the second by Gauss-Legendre on ``[0, 1.5], [1.5, 3], [3, 5.5]``
    (10 nodes each; the kernel is below ``2e-15`` beyond ``y = 5.5``);
  - ``E[(q0 + kappa a) log(1 + lambda a)]`` (``q0 = 1 - w``, ``kappa = w c``,
    ``lambda = kappa / q0``) ``= kappa E[a] + q0 E[phi(lambda a)]``,
    ``phi(x) = (1 + x) log(1 + x) - x``, whose **Mellin-Barnes** representation
    ``phi(x) = (1 / 2 pi i) int_{Re s = -3/2} pi / (s (s + 1) sin pi s) x^{-s} ds`` needs one
    complex moment per node.  The trapezoid rule (step ``h = 0.25``, ``|tau| <= 12``, 48
    nodes by conjugate symmetry) equals the exact integral plus its aliases
    ``sum_{m != 0} e^{-(1 + sigma) m P} phi(x e^{m P})``, ``P = 2 pi / h``; these are subtracted
    in closed form (``x log x - x`` for ``m >= 1``, the Taylor series of ``phi`` for
    ``m <= -1``, with ``E[a]``, ``E[a^2..4]`` and ``E[a log a]``), which leaves an error of order
    ``e^{-(1 + sigma) P} (log lambda + P + E[-log a])`` ``(< 1e-18)`` plus
    ``e^{-pi 12} lambda^{1/2}`` from the cut in ``tau``.

* ``TC[Z | X] = 0`` exactly when no hazard cell has ``alpha > 0`` for two robots of the clique
  (the robots' working indicators are then independent, and readings are independent given
  ``X``).  :func:`shared_hazard_robots` tells the caller whether that holds.  When hazards are
  shared, ``TC = sum_G TC[Z_G | X]`` over the connected components ``G`` of the shared-hazard
  graph (robots given ``X`` are independent across components), and each component's term is
  computed by :mod:`hazard_search_env.beliefs.factored.tc` (a characteristic-function quadrature in
  ``u = -log a``: windowed FFT of the smooth integrand, ``phi(w) = prod_j (1 - p_j + p_j
  e^{i w . l_j})`` factored by the set of robots that see each cell; analytic gradient; cost
  ``N^|G|`` with ``N`` about 50-200, linear in cells) when ``|G| <= TC_MAX_ROBOTS`` (2).
  :func:`clique_information` is then exact (to the documented truncation); a component of
  more robots is **omitted**, and the result is a lower bound (``I_fact`` plus the computed
  components), ``<= I <= result + TC[W]`` with :func:`hazard_correlation_bound`.
  :func:`total_correlation` computes ``TC`` for components of up to 3 robots with its error
  bound, and :func:`clique_information_with_bound` returns the value with a rigorous bound on
  what the omitted components contribute (:mod:`.factored_tc_bound`, a chi-square identity,
  ``O(n M)``).

Measured accuracy (against enumeration of all ``2^M`` target and ``2^K`` hazard configurations
with :func:`hazard_search_env.mi.mutual_information_and_gradient`; ``M <= 12``, ``K <= 4``,
``n = 1..4``, unshared hazards, 12 random cases each with ``p`` up to 0.99, ``mu`` up to 0.95,
``alpha`` up to 0.9, ``r`` up to 0.9): relative error of ``I`` at most ``7.5e-12`` (absolute
``<= 5.5e-13``); gradient error at most ``3.6e-10`` of the largest gradient entry.  The Abel-Plana
rule alone: ``3e-13`` relative on ``S`` (``M = 60``, 6 stress cases, against 4e5 series terms);
the alias-corrected Mellin-Barnes rule: ``<= 1e-11`` relative on ``E[phi(lambda a)]`` for
``lambda`` in ``[0.2, 5e4]`` (``2e-15`` for ``lambda >= 1``).  These rules' errors are measured,
not bounded a priori (the Gauss-Legendre panels and the step 0.4 were chosen by convergence).

Shared hazards: the omitted ``TC`` was, on the same stress generator with every ``alpha`` in
``[0, 0.9]``, 0.3 % - 12 % of ``I`` at ``n = 2``, 5 % - 88 % at ``n = 3`` and up to 100 % at
``n = 4``.  With :mod:`.factored_tc` (measured against enumeration, ``M <= 12``, ``K <= 4``,
hard regime, 30 cases at ``n = 2``, 12 at ``n = 3``): relative error of ``I`` at most
``1.8e-10`` (``n = 2``) and ``6e-12`` (``n = 3``), gradient error at most ``1.3e-8``
(``n = 2``) and ``2e-10`` (``n = 3``) of the largest entry; central differences (step
``1e-5``) agree to ``2e-10``; ``TC`` alone against enumeration of the target sets to
``2e-11`` relative.  The truncation bound of :mod:`.factored_tc` (rigorous Chernoff tail plus
an a-posteriori aliasing estimate, conservative by 10 - 1e6) is returned by
:func:`total_correlation`.  Components of 3 or more robots are not computed inside
:func:`clique_information` (``n = 3`` costs about 0.8 s per value and 2.3 s per gradient at
``M = 100`` against 6 ms and 16 ms for a pair; ``benchmarks/bench_factored_mi.py``); in the
paper world most cliques that share a hazard are one component of all 4 robots, which keep
``I_fact`` (there ``TC`` of pairs was below ``1.2e-7`` of ``I_fact``).

Cost: about 126 moment evaluations per robot and cell (8 integer, 30 real, 30 complex
Gauss-Legendre, 48 complex Mellin-Barnes computed by repeated multiplication), plus
``2^n`` joint moments for ``H[Z]``; see ``benchmarks/bench_factored_mi.py``.

References
----------
P. Dames, M. Schwager, V. Kumar, D. Rus, "A Decentralized Control Policy for Adaptive Information
Gathering in Hazardous Environments", IEEE CDC 2012, eqs. (2), (3), (6), (15).
"""

from __future__ import annotations

import numpy as np

from hazard_search_env.beliefs.factored import tc as factored_tc
from hazard_search_env.beliefs.factored import tc_bound as factored_tc_bound
from hazard_search_env.beliefs.factored.quadrature import AP_K as _AP_K
from hazard_search_env.beliefs.factored.quadrature import AP_Y as _AP_Y
from hazard_search_env.beliefs.factored.quadrature import AP_YW as _AP_YW
from hazard_search_env.beliefs.factored.quadrature import INT_K as _INT_K
from hazard_search_env.beliefs.factored.quadrature import MB_SIGMA as _MB_SIGMA
from hazard_search_env.beliefs.factored.quadrature import ap_rule as _ap_rule
from hazard_search_env.beliefs.factored.quadrature import mb_rule as _mb_rule
from hazard_search_env.beliefs.factored.subsets import LOG_FLOOR as _LOG_FLOOR
from hazard_search_env.beliefs.factored.subsets import (
    loo_prod,
    members,
    subset_moments,
    subset_tables,
)
from hazard_search_env.core._validation import as_float_array, check_probability_array, check_scalar

__all__ = [
    "reading_information",
    "reading_information_and_gradient",
    "clique_information",
    "clique_information_and_gradient",
    "pair_correlation_and_gradient",
    "shared_hazard_robots",
    "hazard_correlation_bound",
    "total_correlation",
    "clique_information_with_bound",
    "TC_MAX_ROBOTS",
]

_MAX_ROBOTS = 6
#: Largest shared-hazard component whose ``TC[Z_G | X]`` :func:`clique_information` computes
#: (cost ``N^n`` with ``N`` about 60-200 grid points per robot; see the module docstring).
TC_MAX_ROBOTS = 2
#: Largest component :func:`total_correlation` accepts.
TC_LIMIT_ROBOTS = 3
Q0_FLOOR = 1e-13  # below this P(failure) the q0 -> 0 limit is used (error <= q0 (1 + |log q0|))

# ---------------------------------------------------------------------------------------------
# moments E[a^s] = prod_j (1 - p_j + p_j (1 - mu_j)^s) and their derivatives in mu
# ---------------------------------------------------------------------------------------------


def _moments(p: np.ndarray, lg: np.ndarray, s: np.ndarray, grad: bool = False):
    """``E[a_i^s]`` for rows ``i`` of ``p, lg (n, M)`` and exponents ``s (N,)``: ``(n, N)``.

    With ``grad`` also ``d E / d mu_ij`` as ``(n, N, M)`` (leave-one-out products, no division).
    """
    z = np.exp(s[None, :, None] * lg[:, None, :])  # (1 - mu)^s
    f = (1.0 - p)[:, None, :] + p[:, None, :] * z
    if not grad:
        return np.prod(f, axis=-1)
    e, loo = loo_prod(f)
    # d/dmu (1 - mu)^s = -s (1 - mu)^{s - 1}
    dz = -s[None, :, None] * np.exp((s[None, :, None] - 1.0) * lg[:, None, :])
    return e, loo * (p[:, None, :] * dz)


def _moments_arith(p: np.ndarray, lg: np.ndarray, s: np.ndarray) -> np.ndarray:
    """:func:`_moments` for equally spaced exponents ``s_k = s_0 + k d`` (the Mellin-Barnes
    nodes): ``(1 - mu)^{s_k}`` by repeated multiplication with ``(1 - mu)^d`` instead of a
    complex exponential per node (relative rounding ``<= k eps``)."""
    n_s = s.shape[0]
    if n_s < 2:
        return _moments(p, lg, s)
    z = np.exp(s[0] * lg)
    step = np.exp((s[1] - s[0]) * lg)
    q = 1.0 - p
    out = np.empty((p.shape[0], n_s), dtype=np.result_type(s, float))
    for k in range(n_s):
        out[:, k] = np.prod(q + p * z, axis=-1)
        z = z * step
    return out


def _a_log_a(p, lg, grad=False):
    """``E[a log a] = E[a] sum_j p_j (1 - mu_j) log(1 - mu_j) / (1 - p_j mu_j)`` and d/dmu."""
    b = np.exp(lg)  # 1 - mu
    f = 1.0 - p + p * b
    rho = p * b * lg / f
    if not grad:
        return np.prod(f, axis=-1) * rho.sum(-1)
    e1, loo = loo_prod(f)
    de1 = -p * loo
    srho = rho.sum(-1)
    # d rho / d mu = p [ -(1 + lg) / f + b lg p / f^2 ]
    drho = p * (-(1.0 + lg) / f + b * lg * p / f**2)
    return e1 * srho, de1 * srho[:, None] + e1[:, None] * drho


# ---------------------------------------------------------------------------------------------
# one robot: H[z_i | X] = E h(w_i (1 - c a_i))
# ---------------------------------------------------------------------------------------------


def _cond_entropy(p, lg, w, c, grad=False):
    """``H[z_i | X]`` of each row (``p, lg = log(1 - mu) (n, M)``, ``w (n,)`` P(work)).

    Returns ``H (n,)`` and with ``grad`` also ``dH/dmu (n, M)`` and ``dH/dw (n,)``.
    """
    kk = _INT_K
    ck = c**kk
    # ---- E[(1 - c a) log(1 - c a)] = -c E1 + S, S by Abel-Plana (linear in moments)
    k2 = kk[1:_AP_K - 1]  # 2..K-1
    wr_int = np.zeros(kk.shape)
    wr_int[1:_AP_K - 1] = ck[1:_AP_K - 1] / (k2 * (k2 - 1.0))
    wr_int[_AP_K - 1] = 0.5 * c**_AP_K / (_AP_K * (_AP_K - 1.0))
    t, dt = _ap_rule(float(c))
    wr_t = dt * c**t / (t * (t - 1.0))
    yc = _AP_K + 1j * _AP_Y
    # -2 Im(c^t E / (t (t-1))) w  ->  Re( 2 i c^t / (t(t-1)) w E )
    wc_y = 2j * _AP_YW * c**yc / (yc * (yc - 1.0))
    # ---- E[phi(lambda a)] by Mellin-Barnes (weights depend on lambda per robot)
    q0 = 1.0 - w
    kappa = w * c
    small = q0 < Q0_FLOOR
    dead = kappa <= 0.0  # the robot never works (or always reads 0): H = 0
    q0s = np.where(small, 1.0, q0)
    lam = np.where(small | dead, 1.0, kappa / q0s)
    L = np.log(lam)
    mb_sv, mb_w, P = _mb_rule(float(np.max(np.where(small, 0.0, L))))
    mb_s = -mb_sv  # exponents of a
    wmb = mb_w[None, :] * np.exp(-mb_sv[None, :] * L[:, None])  # (n, N)

    if grad:
        e_int, de_int = _moments(p, lg, kk, True)
        e_t, de_t = _moments(p, lg, t, True)
        e_y, de_y = _moments(p, lg, yc, True)
        e_mb, de_mb = _moments(p, lg, mb_s, True)
        ealog, dealog = _a_log_a(p, lg, True)
    else:
        e_int = _moments(p, lg, kk)
        e_t = _moments(p, lg, t)
        e_y = _moments(p, lg, yc)
        e_mb = _moments_arith(p, lg, mb_s)
        ealog = _a_log_a(p, lg)
    e1 = e_int[:, 0]
    S = e_int @ wr_int + e_t @ wr_t + (e_y @ wc_y).real
    # images of the trapezoid rule, subtracted in closed form
    sg = _MB_SIGMA
    g1 = sum(np.exp(-sg * m * P) for m in (1, 2, 3))
    g1m = sum((m * P - 1.0) * np.exp(-sg * m * P) for m in (1, 2, 3))
    tay = np.array([0.5, -1.0 / 6.0, 1.0 / 12.0])  # phi(y) = y^2/2 - y^3/6 + y^4/12 - ...
    gk = np.array([sum(np.exp(-(k - 1.0 - sg) * m * P) for m in (1, 2, 3)) for k in (2, 3, 4)])
    # E[x log x] = lam (L E1 + E[a log a]),  x = lam a
    img = g1 * lam * (L * e1 + ealog) + g1m * lam * e1
    lamk = lam[:, None] ** np.array([2.0, 3.0, 4.0])[None, :]
    img = img + (lamk * e_int[:, 1:4] * (tay * gk)[None, :]).sum(-1)
    B = np.einsum("in,in->i", wmb, e_mb).real - img
    # ---- assemble H = -w log w (1 - c E1) - w S - (q0 + kappa E1) log q0 - q0 B
    wlogw = np.where(w > 0, w * np.log(np.where(w > 0, w, 1.0)), 0.0)
    logq0 = np.log(q0s)
    H = -wlogw * (1.0 - c * e1) - w * S
    h_fail = -(q0 + kappa * e1) * logq0 - q0 * B
    kl = np.where(kappa > 0, kappa * np.log(np.where(kappa > 0, kappa, 1.0)), 0.0)
    h_lim = -kl * e1 - kappa * ealog + kappa * e1  # q0 -> 0 limit of -E[P0 log P0] + kappa E1
    H = np.where(dead, 0.0, H + np.where(small, h_lim, h_fail))
    if not grad:
        return H

    # ---- gradient: d/dmu through the moments, d/dw through the weights
    dS = (np.einsum("k,ikm->im", wr_int, de_int) + np.einsum("k,ikm->im", wr_t, de_t)
          + np.einsum("k,ikm->im", wc_y, de_y).real)
    dB_mu = (np.einsum("in,inm->im", wmb, de_mb).real
             - (g1 * lam)[:, None] * (L[:, None] * de_int[:, 0] + dealog)
             - (g1m * lam)[:, None] * de_int[:, 0]
             - np.einsum("ik,ikm->im", lamk * (tay * gk)[None, :], de_int[:, 1:4]))
    de1 = de_int[:, 0]
    dH_mu = wlogw[:, None] * c * de1 - w[:, None] * dS
    dfail_mu = -(kappa * logq0)[:, None] * de1 - q0[:, None] * dB_mu
    dlim_mu = (kappa - kl)[:, None] * de1 - kappa[:, None] * dealog
    dH_mu = dH_mu + np.where(small[:, None], dlim_mu, dfail_mu)
    # d/dw: q0 = 1 - w, kappa = c w, lam = c w / (1 - w), dL/dw = 1/w + 1/(1 - w)
    dlogw = np.where(w > 0, np.log(np.where(w > 0, w, 1.0)) + 1.0, 0.0)
    dH_w = -dlogw * (1.0 - c * e1) - S
    # B depends on w through lam: dB/dL = sum -s wmb E  - d img / dL
    dL = np.where(small, 0.0, 1.0 / np.where(w > 0, w, 1.0) + 1.0 / q0s)
    dwmb_dL = -mb_sv[None, :] * wmb
    dimg_dL = (g1 * lam * (L * e1 + ealog) + g1 * lam * e1 + g1m * lam * e1
               + (lamk * e_int[:, 1:4] * (tay * gk)[None, :] * np.array([2.0, 3.0, 4.0])).sum(-1))
    dB_dL = np.einsum("in,in->i", dwmb_dL, e_mb).real - dimg_dL
    # h_fail = -(q0 + kappa e1) log q0 - q0 B
    dfail_w = (-(-1.0 + c * e1) * logq0 + (q0 + kappa * e1) / q0s + B - q0 * dB_dL * dL)
    dlim_w = -c * np.log(np.where(kappa > 0, kappa, 1.0)) * e1 - c * ealog
    dH_w = np.where(dead, 0.0, dH_w + np.where(small, dlim_w, dfail_w))
    dH_mu = np.where(dead[:, None], 0.0, dH_mu)
    return H, dH_mu, dH_w


# ---------------------------------------------------------------------------------------------
# the joint distribution P(Z) (exact, inclusion-exclusion)
# ---------------------------------------------------------------------------------------------


def _joint_pz(p, r, mu, alpha, c, p_f, grad):
    """``P(Z = z)`` for all ``2^n`` readings (bit ``i`` of ``z`` = robot ``i`` reads 1).

    With ``grad`` also ``dP/dmu (2^n, n, M)`` and ``dP/dalpha (2^n, n, K)``.
    """
    n = mu.shape[0]
    mem = members(n)
    a, b, cv, pop = subset_tables(n, c)
    lead = (1.0 - p_f) ** pop
    if grad:
        ev, dev = subset_moments(p, _log_floored(1.0 - mu), mem, True)
        gv, dgv = subset_moments(r, _log_floored(1.0 - alpha), mem, True)
    else:
        ev = subset_moments(p, _log_floored(1.0 - mu), mem, False)
        gv = subset_moments(r, _log_floored(1.0 - alpha), mem, False)
    m = lead * gv
    d = b @ (cv * ev)
    pz = a @ (m * d)
    if not grad:
        return pz
    # dP/dE_V = A diag(m) B diag(cv); dP/dm_U = A diag(d)
    dp_de = (a * m[None, :]) @ b * cv[None, :]
    dp_dm = a * d[None, :]
    dpz_mu = np.einsum("zv,vim->zim", dp_de, dev)
    dpz_al = np.einsum("zu,uik->zik", dp_dm * lead[None, :], dgv)
    return pz, dpz_mu, dpz_al


def _xlogx(x):
    return np.where(x > 0, x * np.log(np.where(x > 0, x, 1.0)), 0.0)


def _safe_log(x):
    return np.log(np.where(x > 0, x, 1.0))


# ---------------------------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------------------------


def _check_prob(name, x, ndim):
    x = as_float_array(name, x, ndim=ndim)
    check_probability_array(name, x)
    return x


def _check_common(p, r, mu, alpha, p_fp, p_f, *, rowwise):
    nd = 2 if rowwise else 1
    p = _check_prob("p", p, nd)
    r = _check_prob("r", r, nd)
    mu = _check_prob("mu", mu, 2)
    alpha = _check_prob("alpha", alpha, 2)
    n = mu.shape[0]
    if alpha.shape[0] != n:
        raise ValueError(f"alpha must have one row per robot ({n}), got shape {alpha.shape}")
    if rowwise:
        if p.shape != mu.shape:
            raise ValueError(f"p must have the shape of mu {mu.shape}, got {p.shape}")
        if r.shape != alpha.shape:
            raise ValueError(f"r must have the shape of alpha {alpha.shape}, got {r.shape}")
    else:
        if p.shape != (mu.shape[1],):
            raise ValueError(f"p must have shape ({mu.shape[1]},) (columns of mu), got {p.shape}")
        if r.shape != (alpha.shape[1],):
            raise ValueError(
                f"r must have shape ({alpha.shape[1]},) (columns of alpha), got {r.shape}")
        if not 1 <= n <= _MAX_ROBOTS:
            raise ValueError(f"a clique has 1 to {_MAX_ROBOTS} robots (rows of mu), got {n}")
    p_fp = check_scalar("p_fp", p_fp, low=0.0, high=1.0)
    p_f = check_scalar("p_f", p_f, low=0.0, high=1.0)
    return p, r, mu, alpha, p_fp, p_f


def _check_grads(mu, alpha, dmu, dalpha):
    dmu = as_float_array("dmu", dmu, ndim=3)
    dalpha = as_float_array("dalpha", dalpha, ndim=3)
    if dmu.shape != (*mu.shape, 2):
        raise ValueError(f"dmu must have shape {(*mu.shape, 2)}, got {dmu.shape}")
    if dalpha.shape != (*alpha.shape, 2):
        raise ValueError(f"dalpha must have shape {(*alpha.shape, 2)}, got {dalpha.shape}")
    return dmu, dalpha


def _log_floored(one_minus):
    """``log(1 - x)`` from ``one_minus = 1 - x``, floored at :data:`.subsets.LOG_FLOOR`."""
    with np.errstate(divide="ignore"):
        lo = np.log(one_minus)  # may be -inf
    return np.maximum(lo, _LOG_FLOOR)


def _log1m(mu):
    with np.errstate(divide="ignore"):
        return np.maximum(np.log1p(-mu), _LOG_FLOOR)


def _work_prob(r, alpha, p_f, grad):
    """``w_i = (1 - p_f) prod_k (1 - r_ik alpha_ik)`` row-wise (``r`` broadcast), and d/dalpha."""
    f = 1.0 - np.broadcast_to(r, alpha.shape) * alpha
    if not grad:
        return (1.0 - p_f) * np.prod(f, axis=-1)
    w, loo = loo_prod(f)
    return (1.0 - p_f) * w, -(1.0 - p_f) * np.broadcast_to(r, alpha.shape) * loo


# ---------------------------------------------------------------------------------------------
# public API
# ---------------------------------------------------------------------------------------------


def shared_hazard_robots(alpha) -> bool:
    """Whether some hazard cell has ``alpha > 0`` for two or more robots (rows of ``alpha``).

    When it is ``False`` the robots' working indicators are independent, ``TC[Z | X] = 0`` and
    :func:`clique_information` is exact (to the quadrature error documented in the module);
    when ``True`` it adds ``TC`` of the shared-hazard components of at most ``TC_MAX_ROBOTS``
    robots (see :func:`hazard_correlation_bound` for the rest).
    """
    alpha = as_float_array("alpha", alpha, ndim=2)
    return bool(np.any(np.count_nonzero(alpha > 0.0, axis=0) >= 2))


def hazard_correlation_bound(r, alpha, *, p_f) -> float:
    """``TC[W] = sum_i H[W_i] - H[W]`` of the working indicators (nats), exact.

    ``0 <= TC[Z | X] <= TC[W]`` (readings are per-robot channels of ``W``), so
    ``I_fact <= I[X; Z] <= I_fact + TC[W]`` with ``I_fact = H[Z] - sum_i H[z_i | X]``.
    Zero iff no hazard cell is shared.  ``r (K,)``, ``alpha (n, K)``.
    """
    r = _check_prob("r", r, 1)
    alpha = _check_prob("alpha", alpha, 2)
    if r.shape != (alpha.shape[1],):
        raise ValueError(f"r must have shape ({alpha.shape[1]},), got {r.shape}")
    p_f = check_scalar("p_f", p_f, low=0.0, high=1.0)
    n = alpha.shape[0]
    mem = members(n)
    _, _, _, pop = subset_tables(n, 0.0)
    m = (1.0 - p_f) ** pop * subset_moments(r, _log_floored(1.0 - alpha), mem, False)
    # P(W = w) = sum_{T subset not w} (-1)^|T| m_{w u T}: the same Moebius table with c = 0
    a, _, _, _ = subset_tables(n, 0.0)
    pw = a @ m
    marg = m[1 << np.arange(n)]
    hm = -(_xlogx(marg) + _xlogx(1.0 - marg)).sum()
    return float(max(hm + _xlogx(pw).sum(), 0.0))


def reading_information(p, r, mu, alpha, *, p_fp, p_f) -> np.ndarray:
    """``I[X; z_i]`` of each robot's reading alone (eqs. 6, 15), row-wise and independent (nats).

    ``I = h(w_i (1 - c E[a_i])) - H[z_i | X]`` with ``h`` the binary entropy, ``c = 1 - p_fp``,
    ``w_i = (1 - p_f) prod_k (1 - r_ik alpha_ik)`` and ``H[z_i | X]`` by the Abel-Plana and
    Mellin-Barnes rules of the module docstring (measured relative error ``<= 2e-13`` on
    ``H[z_i | X]`` against enumeration, ``q0 = 1 - w_i`` down to ``1e-9``; for
    ``q0 < 1e-13`` the ``q0 -> 0`` limit is used, error ``<= q0 (1 + |log q0|)``).

    Parameters
    ----------
    p : array_like, shape (n, M)
        Row ``i``: target probabilities of robot ``i``'s own footprint cells.
    r : array_like, shape (n, K)
        Row ``i``: hazard probabilities of its own hazard cells.
    mu : array_like, shape (n, M)
        ``mu[i, j] = P(z_i = 1 | works, x_j = 1)`` contribution (eq. 8); padded columns are 0.
    alpha : array_like, shape (n, K)
        ``alpha[i, k] = P(robot fails | h_k = 1)`` (eq. 7); padded columns are 0.
    p_fp, p_f : float
        False-positive (eq. 3) and background failure (eq. 2) probabilities, in ``[0, 1]``.

    Returns
    -------
    numpy.ndarray, shape (n,)
        ``I[X; z_i] >= 0`` per row.  Columns with ``mu = 0`` (resp. ``alpha = 0``) do not change
        it (their factor of every moment is exactly 1).
    """
    p, r, mu, alpha, p_fp, p_f = _check_common(p, r, mu, alpha, p_fp, p_f, rowwise=True)
    return _reading(p, r, mu, alpha, None, None, p_fp, p_f)


def reading_information_and_gradient(p, r, mu, alpha, dmu, dalpha, *, p_fp, p_f
                                     ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`reading_information` and ``d I[X; z_i] / d q_i`` as ``(n, 2)``.

    ``dmu (n, M, 2)`` and ``dalpha (n, K, 2)`` are the derivatives of robot ``i``'s rows with
    respect to its position; the chain rule goes through every moment of the quadrature rules
    (differentiated exactly, leave-one-out products) and ``w_i``.
    """
    p, r, mu, alpha, p_fp, p_f = _check_common(p, r, mu, alpha, p_fp, p_f, rowwise=True)
    dmu, dalpha = _check_grads(mu, alpha, dmu, dalpha)
    return _reading(p, r, mu, alpha, dmu, dalpha, p_fp, p_f)


def _reading(p, r, mu, alpha, dmu, dalpha, p_fp, p_f):
    c = 1.0 - p_fp
    grad = dmu is not None
    n = mu.shape[0]
    if n == 0:
        return (np.zeros(0), np.zeros((0, 2))) if grad else np.zeros(0)
    lg = _log1m(mu)
    if not grad:
        w = _work_prob(r, alpha, p_f, False)
        hcond = _cond_entropy(p, lg, w, c)
        e1 = np.prod(1.0 - p * mu, axis=-1)
        p1 = w * (1.0 - c * e1)
        return np.maximum(-(_xlogx(p1) + _xlogx(1.0 - p1)) - hcond, 0.0)
    w, dw = _work_prob(r, alpha, p_f, True)
    hcond, dh_mu, dh_w = _cond_entropy(p, lg, w, c, grad=True)
    e1, loo = loo_prod(1.0 - p * mu)
    de1 = -p * loo
    p1 = w * (1.0 - c * e1)
    val = -(_xlogx(p1) + _xlogx(1.0 - p1)) - hcond
    dh = _safe_log(1.0 - p1) - _safe_log(p1)  # h'(p1)
    di_mu = (dh * w * -c)[:, None] * de1 - dh_mu
    di_w = dh * (1.0 - c * e1) - dh_w
    di_al = di_w[:, None] * dw
    g = np.einsum("im,imc->ic", di_mu, dmu) + np.einsum("ik,ikc->ic", di_al, dalpha)
    return np.maximum(val, 0.0), g


def clique_information(p, r, mu, alpha, *, p_fp, p_f, tc_max_robots: int = TC_MAX_ROBOTS
                       ) -> float:
    """``I[X; Z_C]`` of the ``n`` robots' joint readings (eqs. 6, 15), in nats.

    ``I = H[Z] - sum_i H[z_i | X] + TC[Z | X]`` with ``H[Z]`` exact (inclusion-exclusion) and
    the one-robot terms as in :func:`reading_information`.  ``TC[Z | X] = 0`` exactly unless
    :func:`shared_hazard_robots` is true; then ``TC`` is the sum over the shared-hazard
    components, each computed by :mod:`.factored_tc` if it has at most ``TC_MAX_ROBOTS`` (2)
    robots (exact ``I`` when all do) and **omitted** otherwise, which leaves a lower bound
    ``L`` (``L <= I <= L + hazard_correlation_bound(r, alpha)``).

    Parameters
    ----------
    p : array_like, shape (M,)
        Target probabilities of the cells of the union of the footprints.
    r : array_like, shape (K,)
        Hazard probabilities of the union of the hazard footprints.
    mu : array_like, shape (n, M)
    alpha : array_like, shape (n, K)
        As in :func:`reading_information`, ``1 <= n <= 6``.
    p_fp, p_f : float
    tc_max_robots : int
        Largest shared-hazard component whose ``TC`` is computed (default
        :data:`TC_MAX_ROBOTS`; at most :data:`TC_LIMIT_ROBOTS`).
    """
    p, r, mu, alpha, p_fp, p_f = _check_common(p, r, mu, alpha, p_fp, p_f, rowwise=False)
    return _clique(p, r, mu, alpha, None, None, p_fp, p_f, tc_max_robots)


def clique_information_and_gradient(p, r, mu, alpha, dmu, dalpha, *, p_fp, p_f,
                                    tc_max_robots: int = TC_MAX_ROBOTS
                                    ) -> tuple[float, np.ndarray]:
    """:func:`clique_information` and its gradient with respect to every robot position, ``(n, 2)``.

    ``dmu (n, M, 2)``, ``dalpha (n, K, 2)``; exact derivative of the computed value (of the
    lower bound where a shared-hazard component has more than ``TC_MAX_ROBOTS`` robots).  The
    ``TC`` part differentiates the entries ``mu > 0`` and ``alpha > 0`` only (the caller's
    ``dmu``, ``dalpha`` vanish outside the footprints), with its grid held fixed.
    """
    p, r, mu, alpha, p_fp, p_f = _check_common(p, r, mu, alpha, p_fp, p_f, rowwise=False)
    dmu, dalpha = _check_grads(mu, alpha, dmu, dalpha)
    return _clique(p, r, mu, alpha, dmu, dalpha, p_fp, p_f, tc_max_robots)


def _clique(p, r, mu, alpha, dmu, dalpha, p_fp, p_f, tc_max_robots):
    c = 1.0 - p_fp
    grad = dmu is not None
    lg = _log1m(mu)
    pb = np.broadcast_to(p, mu.shape)
    comps = [g for g in factored_tc.shared_hazard_components(alpha)
             if 2 <= g.size <= tc_max_robots]
    if not grad:
        pz = _joint_pz(p, r, mu, alpha, c, p_f, False)
        w = _work_prob(r, alpha, p_f, False)
        hz = -_xlogx(pz).sum()
        tc = sum(factored_tc.component_total_correlation(p, r, mu[g], alpha[g], c, p_f)[0]
                 for g in comps)
        return float(max(hz - _cond_entropy(pb, lg, w, c).sum() + tc, 0.0))
    pz, dpz_mu, dpz_al = _joint_pz(p, r, mu, alpha, c, p_f, True)
    w, dw = _work_prob(r, alpha, p_f, True)
    hcond, dh_mu, dh_w = _cond_entropy(pb, lg, w, c, grad=True)
    gz = -_safe_log(pz)  # dH[Z]/dP(z) up to the constant, which sums to zero
    di_mu = np.einsum("z,zim->im", gz, dpz_mu) - dh_mu
    di_al = np.einsum("z,zik->ik", gz, dpz_al) - dh_w[:, None] * dw
    tc = 0.0
    for g in comps:
        t, _, t_mu, t_al = factored_tc.component_total_correlation(
            p, r, mu[g], alpha[g], c, p_f, grad=True)
        tc += t
        di_mu[g] += t_mu
        di_al[g] += t_al
    g = np.einsum("im,imc->ic", di_mu, dmu) + np.einsum("ik,ikc->ic", di_al, dalpha)
    val = -_xlogx(pz).sum() - hcond.sum() + tc
    return float(max(val, 0.0)), g


def total_correlation(p, r, mu, alpha, *, p_fp, p_f) -> tuple[float, float]:
    """``TC[Z | X]`` of the clique's readings (nats) and the bound on its truncation error.

    ``TC[Z | X] = sum_G TC[Z_G | X]`` over the shared-hazard components ``G`` (see
    :func:`hazard_search_env.factored_tc.shared_hazard_components`), each by the
    characteristic-function quadrature of :mod:`hazard_search_env.beliefs.factored.tc`; the returned
    error is the sum of the components' bounds (rigorous Chernoff tail plus the a-posteriori
    aliasing estimate).  Zero when :func:`shared_hazard_robots` is false.  Components of
    more than ``TC_LIMIT_ROBOTS`` (3) robots are refused (``N^n`` cost).  Arguments as in
    :func:`clique_information`.
    """
    p, r, mu, alpha, p_fp, p_f = _check_common(p, r, mu, alpha, p_fp, p_f, rowwise=False)
    comps = [g for g in factored_tc.shared_hazard_components(alpha) if g.size >= 2]
    if any(g.size > TC_LIMIT_ROBOTS for g in comps):
        raise ValueError(f"alpha: a shared-hazard component has more than {TC_LIMIT_ROBOTS} "
                         f"robots ({max(g.size for g in comps)}); TC is not computed for it")
    tc = err = 0.0
    for g in comps:
        t, e = factored_tc.component_total_correlation(p, r, mu[g], alpha[g], 1.0 - p_fp, p_f)
        tc, err = tc + t, err + e
    return max(tc, 0.0), err


def clique_information_with_bound(p, r, mu, alpha, *, p_fp, p_f,
                                  tc_max_robots: int = TC_MAX_ROBOTS) -> tuple[float, float]:
    """:func:`clique_information` ``L`` and a bound ``B`` on what it omits: ``L <= I <= L + B``.

    ``B`` sums, over the shared-hazard components of more than ``TC_MAX_ROBOTS`` robots (whose
    ``TC[Z_G | X]`` ``L`` omits), the rigorous bound of
    :func:`hazard_search_env.factored_tc_bound.component_tc_bound` (the readings' chi-square
    identity with Hoelder and Chernoff bounds, ``O(n M + 4^n)``); ``B = 0`` when nothing is
    omitted.  The inequalities hold up to ``L``'s own quadrature error, which ``B`` does not
    include: measured at most about ``1e-9`` of ``I`` (module docstring; tested for ``p_fp``
    from ``1e-9`` to ``0.3`` and ``p_f`` from ``1e-12`` to ``0.1``), not bounded a priori.
    Arguments as in :func:`clique_information`.
    """
    p, r, mu, alpha, p_fp, p_f = _check_common(p, r, mu, alpha, p_fp, p_f, rowwise=False)
    value = _clique(p, r, mu, alpha, None, None, p_fp, p_f, tc_max_robots)
    bound = sum(factored_tc_bound.component_tc_bound(p, r, mu[g], alpha[g], 1.0 - p_fp, p_f)
                for g in factored_tc.shared_hazard_components(alpha) if g.size > tc_max_robots)
    return value, float(bound)


def pair_correlation_and_gradient(p, r, mu, alpha, dmu, dalpha, *, p_fp, p_f
                                  ) -> tuple[float, np.ndarray]:
    """``I[z_0; z_1]`` of two robots' readings (the PW approximation's pair term) and d/dq.

    ``sum_z P(z) log(P(z) / (P(z_0) P(z_1)))`` from the exact ``P(Z)`` (inclusion-exclusion over
    ``m_T`` and the joint moments), ``O(M + K)``, no quadrature; equals
    :func:`hazard_search_env.mi.measurement_information` (mi.py's ``"tc"`` objective).
    Arguments as in :func:`clique_information_and_gradient` with ``n = 2``.
    """
    p, r, mu, alpha, p_fp, p_f = _check_common(p, r, mu, alpha, p_fp, p_f, rowwise=False)
    if mu.shape[0] != 2:
        raise ValueError(f"pair_correlation needs exactly 2 robots (rows of mu), got {mu.shape[0]}")
    dmu, dalpha = _check_grads(mu, alpha, dmu, dalpha)
    c = 1.0 - p_fp
    pz, dpz_mu, dpz_al = _joint_pz(p, r, mu, alpha, c, p_f, True)
    pz = np.maximum(pz, 0.0)
    # z bit 0 = robot 0, bit 1 = robot 1
    t = pz.reshape(2, 2)  # t[z1, z0]
    m0 = t.sum(axis=0)  # P(z0)
    m1 = t.sum(axis=1)  # P(z1)
    lz = (_safe_log(t) - _safe_log(m0)[None, :] - _safe_log(m1)[:, None]).reshape(-1)
    lz = np.where(pz > 0, lz, 0.0)
    val = float(pz @ lz)
    di_mu = np.einsum("z,zim->im", lz, dpz_mu)
    di_al = np.einsum("z,zik->ik", lz, dpz_al)
    g = np.einsum("im,imc->ic", di_mu, dmu) + np.einsum("ik,ikc->ic", di_al, dalpha)
    return max(val, 0.0), g
