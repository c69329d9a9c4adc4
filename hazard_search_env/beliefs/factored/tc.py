"""Total correlation ``TC[Z | X]`` of a clique's readings for a factored belief (shared hazards).

Pure math on arrays (numpy only).  The model and notation are those of
:mod:`~hazard_search_env.beliefs.factored.information` (eqs. 2, 3, 6 of Dames et al., CDC 2012):
targets
``x_j ~ Bern(p_j)``, hazards ``h_k ~ Bern(r_k)``, robot ``i`` works with probability
``w_i(H) = (1 - p_f) prod_k (1 - alpha_ik)^{h_k}`` and a working robot reads ``z_i = 0`` with
probability ``c a_i``, ``c = 1 - p_fp``, ``a_i = prod_j (1 - mu_ij)^{x_j}``.  This module computes
the last term of

.. math::

    I[X; Z] = H[Z] - \\sum_i H[z_i \\mid X] + TC[Z \\mid X],\\qquad
    TC[Z \\mid X] = E_X\\, D(a(X)),\\quad
    D(a) = \\sum_z P(z \\mid a) \\log \\frac{P(z \\mid a)}{\\prod_i P(z_i \\mid a_i)},

which is nonzero only when two robots can be destroyed by the same hazard cell.

Decomposition
-------------
Given ``X`` the readings of robots in different connected components of the *shared-hazard
graph* (``i ~ j`` iff ``alpha_ik > 0`` and ``alpha_jk > 0`` for some ``k``) are independent, so
``TC[Z | X] = sum_G TC[Z_G | X]`` over the components ``G`` with ``|G| >= 2``
(:func:`shared_hazard_components`), each a function of its own robots' rows only.

Method (one component of ``n`` robots)
--------------------------------------
With ``u_i = -log a_i = sum_j x_j l_ij``, ``l_ij = -log(1 - mu_ij)``, ``D`` is a smooth
(analytic in a strip) function of ``u``: ``P(z | a) = prod_{i in S1(z)} (1 - c a_i) Q_z(a)`` with
``Q_z(a) = sum_{V subset S0(z)} P_W(z u V) prod_{i in V} c a_i`` a polynomial with positive
coefficients (``P_W`` the law of the working set, from the ``m_U`` of
:mod:`~hazard_search_env.beliefs.factored.information` by Moebius inversion), and
``prod_i P(z_i | a_i) = prod_{S1} m_i (1 - c a_i) prod_{S0} (1 - m_i + m_i c a_i)``.

1. *Support*: ``u_i`` lies in ``[0, sum_j l_ij]``; a Chernoff cut
   ``U_i = min_t (log E[e^{t u_i}] - log tol) / t`` (``t`` in ``{1/4, ..., 8}``) gives
   ``P(u_i > U_i) <= tol`` when that is shorter.  ``l`` is capped at ``L_CAP = 40``
   (``mu > 1 - 4e-18``; its derivative is then taken as 0).
2. *Window and grid*: ``D~(u) = D(u) prod_i W_i(u_i)`` with the smooth window
   ``W_i = erfc(-(u + delta) / s) erfc((u - U_i - delta) / s) / 4`` (``s = WINDOW_WIDTH``,
   ``delta = WINDOW_MARGIN``; ``1 - W_i < 8e-13`` on ``[0, U_i]``), sampled on the periodic grid
   ``[-delta - 5, U_i + delta + 5)`` with ``N_i`` points of spacing at most ``GRID_STEP``.
3. *Characteristic function*: with the DFT ``D~(u) = sum_k C_k e^{i w_k . u}`` (the trigonometric
   interpolant of the samples), ``E[D~(u)] = sum_k C_k phi(w_k)``,
   ``phi(w) = E[e^{i w . u}] = prod_j (1 - p_j + p_j e^{i w . l_j})`` (the cells are
   independent).  Cells covered by the robot set ``S`` (``mu_ij > 0`` exactly for ``i in S``)
   give a factor that depends on ``w_S`` only, so ``phi = prod_S Phi_S(w_S)`` costs
   ``prod_{i in S} N_i`` per cell of class ``S``: the full ``N^n`` grid only for cells seen by
   all robots of the component, ``N`` per cell seen by one.  Equivalently
   ``E[F] ~ sum_grid F W rho`` with the band-limited density ``rho = DFT(phi)``, which is how
   the derivatives of ``D`` (below) are integrated.

Gradient (analytic)
-------------------
*mu*: ``dE/dl_ij = Re sum_k C_k d phi(w_k) / dl_ij``, ``d f_j / dl_ij = i w_i p_j e^{i w . l_j}``
times the leave-one-out product of the other cells of the class (prefix/suffix products, no
division) and the product of the other classes' factors, summed over the axes outside the
class first.  *alpha*: ``D`` depends on ``alpha`` only through the ``2^n`` numbers ``m_U``;
``dD/dP_W(W)`` and ``dD/dm_i`` are evaluated on the grid and integrated against ``rho``, then
chained through the Moebius matrix and ``dm_U / d alpha`` (leave-one-out products).  The grid
moves with ``mu`` (``U_i``); that dependence only changes the truncation error and is not
differentiated.

Error (documented bound)
------------------------
The computed value differs from ``TC[Z_G | X]`` by at most
``tail + alias``: ``tail = TC[W] sum_i P(u_i > U_i) <= n tol TC[W]`` (rigorous: ``0 <= D(a)
<= TC[W]`` by data processing, ``0 <= W <= 1``) and ``alias = sup |D~ - interpolant|``,
estimated a posteriori from the DFT coefficients: with ``S_1``, ``S_2`` the sums of ``|C_k|``
over the last two sixteenths of the band (on any axis) and ``rho = S_2 / S_1``, ``alias ~
2 S_2 rho / (1 - rho)`` (geometric decay beyond the Nyquist frequency; ``20 S_2`` if
``rho >= 0.9``).  It also picks up the rounding noise of ``D`` far left of the support
(``a`` up to ``e^11``, where the weights vanish), so it is conservative: measured 10 - 1e6
times the actual error.  Window edges add ``<= erfc(delta / s) / 2 = 8e-13`` relative.
Defaults (``GRID_STEP`` 0.45 for pairs, 0.4 for larger components, ``s = 1.2``,
``delta = 6``, 5 beyond the window, ``tol = 1e-12``) were chosen by convergence against
enumeration (``M <= 12``, ``K <= 4``, ``p`` up to 0.99, ``mu`` up to 0.95, ``alpha`` and ``r``
up to 0.9): relative error of ``I`` ``<= 1.8e-10`` for ``n = 2`` at step 0.45 (``1e-12`` at
0.35), ``<= 6e-12`` for ``n = 3`` at 0.4; the gradient to ``1.3e-8`` of its largest entry.

Cost: ``O(2^n 3^n N^n)`` for ``D`` and its derivatives plus ``O(N^|S|)`` per cell of class
``S``, i.e. linear in footprint cells and exponential in the component size only.

References
----------
P. Dames, M. Schwager, V. Kumar, D. Rus, "A Decentralized Control Policy for Adaptive Information
Gathering in Hazardous Environments", IEEE CDC 2012, eqs. (2), (3), (6).
"""

from __future__ import annotations

import numpy as np
from scipy.special import erfc

from hazard_search_env.beliefs.factored.subsets import loo_prod, moebius, work_moments

__all__ = [
    "shared_hazard_components",
    "component_total_correlation",
    "GRID_STEP",
    "WINDOW_WIDTH",
    "WINDOW_MARGIN",
    "TAIL_TOL",
    "L_CAP",
]

GRID_STEP = {2: 0.45}  # largest grid spacing in u per component size (0.4 otherwise)
_STEP_DEFAULT = 0.4
WINDOW_WIDTH = 1.2  # s of the erfc window
WINDOW_MARGIN = 6.0  # delta: 1 - W <= erfc(delta / s) / 2 = 8e-13 on [0, U_i]
WINDOW_OUTER = 5.0 / 1.2  # the grid extends 5 beyond the window edges
TAIL_TOL = 1e-12  # Chernoff cut: P(u_i > U_i) <= TAIL_TOL
L_CAP = 40.0  # l = -log(1 - mu) capped here (a = e^{-40} = 4e-18)
_N_MIN = 16
_CHUNK = 1 << 19  # complex entries per block of the cell-class products
_KEEP = 1 << 21  # at most this many entries of a class's products are kept for the gradient
_T_CHERNOFF = np.array([0.25, 0.5, 1.0, 2.0, 4.0, 8.0])


def shared_hazard_components(alpha: np.ndarray) -> list[np.ndarray]:
    """Connected components of the shared-hazard graph of the rows of ``alpha (n, K)``.

    Robots ``i ~ j`` iff some hazard cell has ``alpha > 0`` for both.  Returns the components as
    sorted index arrays, in order of their smallest robot; singletons included.
    """
    alpha = np.asarray(alpha, dtype=float)
    n = alpha.shape[0]
    on = (alpha > 0.0).astype(float)
    adj = (on @ on.T) > 0.0
    label = -np.ones(n, dtype=int)
    comps = []
    for i in range(n):
        if label[i] >= 0:
            continue
        stack, members = [i], []
        label[i] = len(comps)
        while stack:
            a = stack.pop()
            members.append(a)
            for b in np.flatnonzero(adj[a] & (label < 0)):
                label[b] = len(comps)
                stack.append(int(b))
        comps.append(np.array(sorted(members), dtype=int))
    return comps


def _nice(n: int) -> int:
    """Smallest ``m >= n`` of the form ``2^a 3^b 5^c`` (fast FFT sizes), even."""
    m = max(n, 2)
    while True:
        k = m
        for f in (2, 3, 5):
            while k % f == 0:
                k //= f
        if k == 1 and m % 2 == 0:
            return m
        m += 1


def _chernoff_cut(p: np.ndarray, l_i: np.ndarray, tol: float) -> float:
    """Smallest ``U`` over the ``t`` grid with ``e^{-t U} E[e^{t u}] <= tol`` (``u = sum x l``)."""
    with np.errstate(over="ignore"):
        lg = np.log1p(p[None, :] * np.expm1(_T_CHERNOFF[:, None] * l_i[None, :])).sum(-1)
    return float(np.min((lg - np.log(tol)) / _T_CHERNOFF))


def _d_on_grid(a, pw, m1, c, grad):
    """``D`` on the grid (``a`` a list of broadcastable arrays, one per robot) and, with
    ``grad``, ``dD/dP_W(W)`` (list of ``2^n`` arrays) and ``dD/dm_i`` (list of ``n``)."""
    n = len(a)
    full = (1 << n) - 1
    shape = np.broadcast_shapes(*[x.shape for x in a])
    ca = [c * x for x in a]
    beta = [1.0 - x for x in ca]
    mono = [np.ones(shape)]
    for v in range(1, 1 << n):  # prod_{i in V} c a_i, built from a smaller subset
        i = (v & -v).bit_length() - 1
        mono.append(mono[v & ~(1 << i)] * ca[i])
    den0 = [1.0 - m1[i] + m1[i] * ca[i] for i in range(n)]
    D = np.zeros(shape)
    g_pw = [np.zeros(shape) for _ in range(1 << n)] if grad else None
    g_m = [np.zeros(shape) for _ in range(n)] if grad else None
    for z in range(1 << n):
        s0 = full & ~z
        q = np.zeros(shape)
        v = s0
        while True:
            if pw[z | v] != 0.0:
                q = q + pw[z | v] * mono[v]
            if v == 0:
                break
            v = (v - 1) & s0
        pre = np.ones(shape)
        logden = 0.0
        for i in range(n):
            if z >> i & 1:
                pre = pre * beta[i]
                logden = logden + (np.log(m1[i]) if m1[i] > 0 else -np.inf)
            else:
                logden = logden + np.log(den0[i])
        pos = q > 0.0
        logr = np.where(pos, np.log(np.where(pos, q, 1.0)) - logden, 0.0)
        pq = pre * q
        D += pq * logr
        if not grad:
            continue
        t = pre * (logr + 1.0)
        v = s0
        while True:
            g_pw[z | v] += t * mono[v]
            if v == 0:
                break
            v = (v - 1) & s0
        for i in range(n):
            if z >> i & 1:
                if m1[i] > 0:
                    g_m[i] -= pq / m1[i]
            else:
                g_m[i] -= pq * (ca[i] - 1.0) / den0[i]
    return D, g_pw, g_m


def component_total_correlation(p, r, mu, alpha, c: float, p_f: float, grad: bool = False,
                                tol: float | None = None, step: float | None = None):
    """``TC[Z_G | X]`` of one shared-hazard component (rows of ``mu (n, M)``, ``alpha (n, K)``).

    Inputs are assumed valid (probabilities, ``p (M,)``, ``r (K,)``, ``c = 1 - p_fp``).
    Returns ``(tc, err)`` with ``err`` the error bound of the module docstring (the rigorous
    tail part plus the a-posteriori aliasing estimate), and with ``grad`` also
    ``dtc/dmu (n, M)`` and ``dtc/dalpha (n, K)`` (computed on the entries ``mu > 0``,
    ``alpha > 0``; zero elsewhere).  ``n = 1`` or no shared hazard gives 0 (to rounding).
    """
    tol = TAIL_TOL if tol is None else tol
    n, m_cells = mu.shape
    k_cells = alpha.shape[1]
    zero = (0.0, 0.0) + ((np.zeros((n, m_cells)), np.zeros((n, k_cells))) if grad else ())
    if n < 2:
        return zero
    step = GRID_STEP.get(n, _STEP_DEFAULT) if step is None else step
    # ---- working-set law
    m_u, dm_u = work_moments(r, alpha, p_f, grad)
    amat = moebius(n)
    pw = amat @ m_u
    m1 = m_u[1 << np.arange(n)]
    # ---- cells: l = -log(1 - mu), capped; classes by covering set
    cols = np.flatnonzero(np.any(mu > 0.0, axis=0))
    with np.errstate(divide="ignore"):
        l_raw = -np.log1p(-mu[:, cols])
    capped = l_raw > L_CAP
    lmat = np.minimum(l_raw, L_CAP)
    pc = p[cols]
    # ---- grid per robot
    s, dlt = WINDOW_WIDTH, WINDOW_MARGIN
    axes_u, axes_w, axes_win, ns = [], [], [], []
    tail = 0.0
    for i in range(n):
        u_hi = float(lmat[i].sum())
        if pc.size:
            cut = _chernoff_cut(pc, lmat[i], tol)
            if cut < u_hi:
                u_hi, tail = cut, tail + tol
        lo = -dlt - WINDOW_OUTER * s
        span = u_hi + 2.0 * (dlt + WINDOW_OUTER * s)
        n_i = _nice(max(_N_MIN, int(np.ceil(span / step))))
        du = span / n_i
        u = lo + du * np.arange(n_i)
        axes_u.append(u)
        axes_win.append(0.25 * erfc(-(u + dlt) / s) * erfc((u - u_hi - dlt) / s))
        axes_w.append(2.0 * np.pi * np.fft.fftfreq(n_i, d=du))
        ns.append(n_i)

    def bshape(i, size):
        sh = [1] * n
        sh[i] = size
        return sh

    a = [np.exp(-axes_u[i]).reshape(bshape(i, ns[i])) for i in range(n)]
    win = np.ones(ns)
    for i in range(n):
        win = win * axes_win[i].reshape(bshape(i, ns[i]))
    d_val, g_pw, g_m = _d_on_grid(a, pw, m1, c, grad)
    dt = d_val * win
    ntot = float(np.prod(ns))
    # C'_k = DFT(D~)_k e^{-i w_k lo} / N: then E[D~] = Re sum_k C'_k phi(w_k)
    coef = np.fft.fftn(dt) / ntot
    for i in range(n):
        coef = coef * np.exp(-1j * axes_w[i] * axes_u[i][0]).reshape(bshape(i, ns[i]))
    # ---- characteristic function by cell classes
    cover = lmat > 0.0  # (n, M')
    keys = (cover * (1 << np.arange(n))[:, None]).sum(0)
    classes = []  # (robots, cell indices, Phi_S on the full broadcast grid)
    for key in np.unique(keys):
        rob = [i for i in range(n) if key >> i & 1]
        js = np.flatnonzero(keys == key)
        phi_s, kept = _class_factor(pc[js], lmat[np.ix_(rob, js)], [axes_w[i] for i in rob],
                                    keep=grad)
        sh = [1] * n
        for i in rob:
            sh[i] = ns[i]
        classes.append((rob, js, phi_s.reshape(sh), kept))
    phi = np.ones(ns, dtype=complex)
    for _, _, f, _ in classes:
        phi = phi * f
    tc = float(np.real(np.sum(coef * phi)))
    # ---- a-posteriori aliasing estimate: the coefficients' decay over the last two
    # sixteenths of the band (any axis), extrapolated geometrically beyond the Nyquist frequency
    band = np.zeros(ns, dtype=int)
    for i in range(n):
        kk = np.abs(np.fft.fftfreq(ns[i]))
        b_i = np.where(kk >= 0.4375, 2, np.where(kk >= 0.375, 1, 0))
        band = np.maximum(band, b_i.reshape(bshape(i, ns[i])))
    ac = np.abs(coef)
    s1, s2 = float(ac[band == 1].sum()), float(ac[band == 2].sum())
    ratio = s2 / s1 if s1 > 0.0 else 1.0
    alias = 2.0 * s2 * (ratio / (1.0 - ratio) if ratio < 0.9 else 10.0)
    tcw = _tc_w(pw, m1)
    err = alias + tail * tcw
    if not grad:
        return tc, err
    # ---- d/dalpha: E[dD/dP_W] and E[dD/dm_i] against rho = DFT(phi e^{-i w lo}) / N
    rho = phi.copy()
    for i in range(n):
        rho = rho * np.exp(-1j * axes_w[i] * axes_u[i][0]).reshape(bshape(i, ns[i]))
    rho = np.real(np.fft.fftn(rho)) / ntot  # rho_g = (1/N) sum_k phi_k e^{-i w_k u_g}
    wr = win * rho
    e_pw = np.array([np.sum(g * wr) for g in g_pw])
    e_m = np.array([np.sum(g * wr) for g in g_m])
    d_m = amat.T @ e_pw
    d_m[1 << np.arange(n)] += e_m
    d_alpha = np.einsum("u,uik->ik", d_m, dm_u) * (alpha > 0.0)
    # ---- d/dmu: per class, the other classes' product summed over the axes outside the class
    d_l = np.zeros_like(lmat)
    for ci, (rob, js, _, kept) in enumerate(classes):
        others = coef.copy()
        for cj, (_, _, f, _) in enumerate(classes):
            if cj != ci:
                others = others * f
        out_axes = tuple(i for i in range(n) if i not in rob)
        r_s = others.sum(axis=out_axes) if out_axes else others
        d_l[np.ix_(rob, js)] = _class_grad(pc[js], lmat[np.ix_(rob, js)],
                                           [axes_w[i] for i in rob], r_s, kept)
    d_l = np.where(capped, 0.0, d_l)
    d_mu = np.zeros((n, m_cells))
    keep_l = (lmat > 0.0) & ~capped
    d_mu[:, cols] = np.where(keep_l, d_l / np.where(keep_l, 1.0 - mu[:, cols], 1.0), 0.0)
    return tc, err, d_mu, d_alpha


def _tc_w(pw, m1):
    """``TC[W] = sum_i H[W_i] - H[W]`` from the working-set law (bounds ``D``)."""
    def xlx(x):
        x = np.asarray(x, dtype=float)
        return np.where(x > 0, x * np.log(np.where(x > 0, x, 1.0)), 0.0)
    return float(max(-(xlx(m1) + xlx(1.0 - m1)).sum() + xlx(np.maximum(pw, 0.0)).sum(), 0.0))


def _axis_phases(lmat_s, ws):
    """``e^{i w_i l_ij}`` per class robot: list of ``(N_i, J)`` arrays."""
    return [np.exp(1j * w[:, None] * lmat_s[t][None, :]) for t, w in enumerate(ws)]


def _blocks(shape, cells):
    """Slices of the first grid axis with at most ``_CHUNK`` entries of ``(grid, cells)``."""
    rest = int(np.prod(shape[1:])) * max(cells, 1)
    rows = max(1, _CHUNK // rest)
    return [slice(a, min(a + rows, shape[0])) for a in range(0, shape[0], rows)]


def _class_terms(p_s, phases, sl):
    """``p_j prod_i e^{i w_i l_ij}`` on the block ``sl`` of the class grid: ``(..., J)``."""
    s = len(phases)
    out = None
    for t, e in enumerate(phases):
        e = e[sl] if t == 0 else e
        sh = [1] * s + [e.shape[-1]]
        sh[t] = e.shape[0]
        e = e.reshape(sh)
        out = e if out is None else out * e
    return p_s * out


def _class_factor(p_s, lmat_s, ws, keep: bool = False):
    """``Phi_S(w_S) = prod_{j in class} (1 - p_j + p_j e^{i w_S . l_j})``, shape ``(N_S...)``.

    ``e^{i w_S . l_j}`` is the outer product of the per-axis phases (no exponential on the
    class grid).  With ``keep`` also the blocks' ``(terms, leave-one-out products)`` for
    :func:`_class_grad` (``None`` where they would exceed ``_KEEP`` entries)."""
    shape = [w.size for w in ws]
    phases = _axis_phases(lmat_s, ws)
    out = np.empty(shape, dtype=complex)
    keep = keep and int(np.prod(shape)) * max(p_s.size, 1) <= _KEEP
    kept = [] if keep else None
    for sl in _blocks(shape, p_s.size):
        term = _class_terms(p_s, phases, sl)
        if keep:
            out[sl], loo = loo_prod((1.0 - p_s) + term)
            kept.append((term, loo))
        else:
            out[sl] = np.prod((1.0 - p_s) + term, axis=-1)
    return out, kept


def _class_grad(p_s, lmat_s, ws, r_s, kept=None):
    """``Re sum_w r_s(w) d Phi_S(w) / d l_ij`` for the class robots ``i`` and cells ``j``:
    ``d f_j / d l_ij = i w_i p_j e^{i w_S . l_j}`` times the leave-one-out product."""
    shape = [w.size for w in ws]
    s = len(ws)
    phases = None if kept else _axis_phases(lmat_s, ws)
    out = np.zeros(lmat_s.shape)
    for b, sl in enumerate(_blocks(shape, p_s.size)):
        if kept:
            term, loo = kept[b]
        else:
            term = _class_terms(p_s, phases, sl)
            _, loo = loo_prod((1.0 - p_s) + term)
        t = r_s[sl][..., None] * term * loo  # (block..., J)
        for a in range(s):
            marg = t.sum(axis=tuple(c for c in range(s) if c != a))  # (N_a or block, J)
            w = ws[a][sl] if a == 0 else ws[a]
            out[a] += np.real(1j * (w @ marg))
    return out
