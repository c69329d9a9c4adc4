"""``I[X; z_i]`` of each robot's coming reading under its own factored belief (eqs. 6, 15): the
reward, for every robot of every environment at once.

A torch transcription of :func:`.factored_mi.reading_information` (same method, same rules):
``I = h(w (1 - c E[a])) - H[z | X]`` with ``w = (1 - p_f) prod_k (1 - r_k alpha_k)`` (eq. 2),
``c = 1 - p_fp``, ``a = prod_j (1 - mu_j)^{x_j}`` (eq. 3) and ``H[z | X]`` written as linear
functionals of the moments ``E[a^s] = prod_j (1 - p_j + p_j (1 - mu_j)^s)``: the Abel-Plana rule
for ``E[(1 - c a) log(1 - c a)]`` and the alias-corrected Mellin-Barnes rule for
``E[phi(lambda a)]`` (see the module docstring of :mod:`.factored_mi`).

The Mellin-Barnes rule depends on the largest ``log lambda`` among the robots of a call; the
single env calls once per step for its whole team, so here the rule is chosen per environment
(over that environment's robots), padded to the longest rule of the batch with zero weights.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from hazard_search_env.beliefs.factored import information as fm
from hazard_search_env.beliefs.factored import quadrature as quad
from hazard_search_env.beliefs.factored.subsets import LOG_FLOOR

__all__ = ["InformationRule", "reading_information"]

#: Elements ``rows x window cells`` per block of the reward: the temporaries of one block
#: (about 100 moments per entry, complex) then stay near the cache instead of growing with
#: the number of environments (the per-env cost fell beyond 16 environments with 512 rows).
ROW_BLOCK = 8192


def row_chunk(width: int) -> int:
    """Rows per block of :func:`reading_information` for windows of ``width`` cells."""
    return max(1, ROW_BLOCK // max(width, 1))


class InformationRule:
    """The fixed quadrature constants of one ``(p_fp, p_f)`` as tensors."""

    def __init__(self, p_fp: float, p_f: float, device, dtype: torch.dtype) -> None:
        c = 1.0 - p_fp
        self.c, self.p_f = c, p_f
        self.dtype = dtype
        self.cdtype = torch.complex128 if dtype == torch.float64 else torch.complex64
        kk = quad.INT_K
        ck = c ** kk
        k_ap = quad.AP_K
        k2 = kk[1:k_ap - 1]
        wr_int = np.zeros(kk.shape)
        wr_int[1:k_ap - 1] = ck[1:k_ap - 1] / (k2 * (k2 - 1.0))
        wr_int[k_ap - 1] = 0.5 * c ** k_ap / (k_ap * (k_ap - 1.0))
        t, dt = quad.ap_rule(float(c))
        wr_t = dt * c ** t / (t * (t - 1.0))
        yc = k_ap + 1j * quad.AP_Y
        wc_y = 2j * quad.AP_YW * c ** yc / (yc * (yc - 1.0))
        # nodes whose terms are provably below TRUNC_TOL in all (|E[a^s]| <= E[a^Re s] <= 1,
        # the terms of S enter H times w <= 1): dropped (module docstring)
        keep_t = _keep(np.abs(wr_t))
        keep_y = _keep(np.abs(wc_y))
        self.dropped = {"ap_t": int((~keep_t).sum()), "ap_y": int((~keep_y).sum())}
        f = dict(device=device, dtype=dtype)
        cf = dict(device=device, dtype=self.cdtype)
        self.kk = torch.as_tensor(kk, **f)
        self.wr_int = torch.as_tensor(wr_int, **f)
        self.t = torch.as_tensor(t[keep_t], **f)
        self.wr_t = torch.as_tensor(wr_t[keep_t], **f)
        # the y nodes in _y_plan's order: cos/sin for the first y_direct, the others from
        # those by one complex product each with e^{i y_shift lg}
        y_shift, order, self.y_stages = _y_plan(quad.AP_Y[keep_y])
        self.y_shift = y_shift
        self.y_direct = len(order) - sum(b - a for a, b, _, _ in self.y_stages)
        self.y = torch.as_tensor(quad.AP_Y[keep_y][order], **f)
        self.wc_y = torch.as_tensor(wc_y[keep_y][order], **cf)
        # the longest Mellin-Barnes rule any robot can need: lambda <= c (1 - p_f) / p_f
        l_bound = max(math.log(c * (1.0 - p_f) / p_f), 0.0) + 1.0 if p_f > 0 else 60.0
        p_big = max(8.0 * np.pi, l_bound + 22.0)
        tmax = 12.0 + quad.MB_SIGMA * l_bound / np.pi
        n_full = int(math.ceil(tmax / (2.0 * np.pi / p_big))) + 1
        self.n_mb = min(n_full, _mb_nodes(2.0 * np.pi / p_big, max(p_f, fm.Q0_FLOOR)))
        self.dropped["mb"] = n_full - self.n_mb
        self.device = device


#: Bound on what the dropped quadrature nodes of each rule may contribute to ``H[z | X]``.
TRUNC_TOL = 1e-13


def _keep(mag: np.ndarray, tol: float = TRUNC_TOL) -> np.ndarray:
    """The nodes to keep: all but a prefix and a suffix of total magnitude ``<= tol``."""
    n = len(mag)
    keep = np.ones(n, dtype=bool)
    budget = tol
    lo, hi = 0, n - 1
    while lo <= hi and min(mag[lo], mag[hi]) <= budget:
        if mag[lo] <= mag[hi]:
            budget -= mag[lo]
            keep[lo] = False
            lo += 1
        else:
            budget -= mag[hi]
            keep[hi] = False
            hi -= 1
    return keep


def _mb_nodes(h_min: float, q0_min: float, tol: float = TRUNC_TOL) -> int:
    """Nodes ``k < n`` of the Mellin-Barnes trapezoid rule that leave out at most ``tol`` of
    ``q0 B`` for every spacing ``h >= h_min``.

    A node's term in ``q0 B`` is ``q0 w_k lambda^{-s_k} E[a^{-s_k}]`` with ``|E[a^{-s}]| <=
    E[a^{1 + sigma}] <= 1``, ``q0 lambda^{1 + sigma} = (w c)^{1.5} / sqrt(q0) <= 1 /
    sqrt(q0_min)`` (``q0 >= p_f``, and ``q0 >= Q0_FLOOR`` where ``B`` is used) and ``|w_k| =
    h / (|s_k| |s_k + 1| cosh(pi tau_k))`` (``s = -1.5 + i tau``), decreasing in ``tau``: the
    tail from node ``n`` is at most ``int_{(n - 1) h_min}^inf |w(tau)| / h dtau / sqrt(q0)``.
    """
    sg = quad.MB_SIGMA
    tau = np.linspace(0.0, 40.0, 40001)
    f = 1.0 / (np.sqrt((1.0 + sg) ** 2 + tau ** 2) * np.sqrt(sg ** 2 + tau ** 2)
               * np.cosh(np.pi * tau))
    # tail integrals by the trapezoid rule from the right (f is convex here: an upper bound)
    seg = 0.5 * (f[1:] + f[:-1]) * np.diff(tau)
    tail = np.concatenate([np.cumsum(seg[::-1])[::-1], [0.0]]) / math.sqrt(q0_min)
    ok = np.nonzero(tail <= tol)[0]
    tau_star = tau[ok[0]] if ok.size else tau[-1]
    return int(math.ceil(tau_star / h_min)) + 1


def _moments(p: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
    """``prod_j (1 - p_j + p_j z_sj)`` for ``p (R, W)``, ``z (R, S, W)``: ``(R, S)``."""
    return torch.prod((1.0 - p)[:, None, :] + p[:, None, :] * z, dim=-1)


def _xlogx(x: torch.Tensor) -> torch.Tensor:
    return torch.where(x > 0, x * torch.log(torch.where(x > 0, x, torch.ones_like(x))),
                       torch.zeros_like(x))


def _mb_rule(rule: InformationRule, l_max: torch.Tensor):
    """Per environment ``(E,)``: the node spacing ``h (E,)``, weights ``(E, K)`` (0 beyond
    the rule) and the alias period ``P (E,)`` of :func:`.quadrature.mb_rule` (nodes
    ``s_k = -1 - sigma + i k h``)."""
    sg = quad.MB_SIGMA
    pi = math.pi
    P = torch.clamp(l_max + 22.0, min=8.0 * pi)
    h = 2.0 * pi / P
    tmax = 12.0 + sg * torch.clamp(l_max, min=0.0) / pi
    k = torch.arange(rule.n_mb, device=l_max.device, dtype=l_max.dtype)
    count = torch.ceil(tmax / h)
    tau = k[None, :] * h[:, None]
    s = torch.complex(torch.full_like(tau, -1.0 - sg), tau)
    w = (h / pi)[:, None] * (pi / (s * (s + 1.0) * torch.sin(pi * s)))
    w = torch.where(k[None, :] < count[:, None], w, torch.zeros_like(w))
    w[:, 0] = w[:, 0] * 0.5
    return h, w, P


def _complex(re: torch.Tensor, im: torch.Tensor) -> torch.Tensor:
    """``re + i im`` (filling a complex tensor's real view: faster than ``torch.complex``)."""
    dt = torch.complex128 if re.dtype == torch.float64 else torch.complex64
    out = torch.empty(re.shape, dtype=dt, device=re.device)
    v = torch.view_as_real(out)
    v[..., 0] = re
    v[..., 1] = im
    return out


def _affine(q: torch.Tensor, pz: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
    """``q + pz z`` for ``q, pz (R, W)`` and ``z (R, S, W)`` (one fused ``addcmul``; real
    ``q, pz`` are promoted to ``z``'s complex type first, on the small ``(R, W)`` tensors)."""
    if z.is_complex():
        q, pz = q.to(z.dtype), pz.to(z.dtype)
    return torch.addcmul(q[:, None, :], pz[:, None, :], z)


def _mb_moments(q: torch.Tensor, pm: torch.Tensor, lg: torch.Tensor, h: torch.Tensor,
                n: int) -> torch.Tensor:
    """``E[a^{-s_k}] = prod_j (q_j + pm_j e^{-i k h lg_j})``, ``k = 0..n-1``: ``(R, n)``,
    for ``q = 1 - p``, ``pm = p (1 - mu)^{1 + sigma}``, ``lg (R, W)`` and the row's spacing
    ``h (R,)``.  ``e^{-i k h lg} = v^j u^l`` (``k = 8 j + l``) with ``u = e^{-i h lg}``,
    ``v = u^8``, both by repeated multiplication, as
    :func:`.factored.information._moments_arith` does (relative rounding ``<= 16 eps``, no
    complex exponential per node); the factors are ``(pm v^j) u^l`` (one broadcast complex
    product) plus the real ``q`` added to their real part in place (a complex ``addcmul``
    with broadcasting takes no vectorized path in torch: ~20 ns per entry against ~2)."""
    R, W = lg.shape
    dt = torch.complex128 if lg.dtype == torch.float64 else torch.complex64
    ang = h[:, None] * lg
    # u^l (l < 8) and v^j (v = u^8), each power written into its slot of one buffer
    lo = torch.empty((R, 8, W), dtype=dt, device=lg.device)
    lo[:, 0] = 1.0
    lr = torch.view_as_real(lo)
    torch.cos(ang, out=lr[:, 1, :, 0])
    torch.sin(ang, out=lr[:, 1, :, 1])
    lr[:, 1, :, 1].neg_()
    u = lo[:, 1]
    for k in range(2, 8):
        torch.mul(lo[:, k - 1], u, out=lo[:, k])
    n_hi = -(-n // 8)
    pm_hi = torch.empty((R, n_hi, W), dtype=dt, device=lg.device)
    pm_hi[:, 0] = 1.0
    if n_hi > 1:
        torch.mul(lo[:, 7], u, out=pm_hi[:, 1])
        v = pm_hi[:, 1]
        for j in range(2, n_hi):
            torch.mul(pm_hi[:, j - 1], v, out=pm_hi[:, j])
    torch.view_as_real(pm_hi).mul_(pm[:, None, :, None])
    f = pm_hi[:, :, None, :] * lo[:, None, :, :]
    torch.view_as_real(f)[..., 0].add_(q[:, None, None, :])
    return torch.prod(f, dim=-1).reshape(R, n_hi * 8)[:, :n]


def _y_plan(y: np.ndarray) -> tuple[float, np.ndarray, list]:
    """How to get every ``e^{i y_k lg}`` of the Abel-Plana ``y`` nodes with few cos/sin.

    The nodes are Gauss-Legendre panels, symmetric (``y_k + y_{n-1-k}`` the same for a panel)
    and shifted copies of each other (``[1.5, 3]`` is ``[0, 1.5] + 1.5``): with ``C`` the most
    common pairwise sum or difference of nodes (1.5 for the presets), a node ``C - y_j`` is
    ``e^{iC lg} conj(e^{i y_j lg})`` and ``C + y_j`` is ``e^{iC lg} e^{i y_j lg}``, one complex
    product instead of a cos and a sin (the identities hold to an ulp of the nodes: the phase
    differs from the direct one by ``|lg| ulp(y)``, as the direct ``y lg`` is rounded anyway).

    Returns ``C``, the node order (direct ones first) and the stages after them, each a list
    of ``(start, stop, source positions, conj)`` in that order.
    """
    n = len(y)
    tol = 8.0 * np.finfo(np.float64).eps * max(float(np.abs(y).max()), 1.0)
    cand: dict[float, int] = {}
    for i in range(n):
        for j in range(i + 1, n):
            for v in (y[i] + y[j], y[j] - y[i]):
                key = round(float(v), 12)
                cand[key] = cand.get(key, 0) + 1
    if not cand:
        return 0.0, np.arange(n), []
    C = max(cand, key=lambda k: (cand[k], -k))
    stage = np.full(n, -1)
    src = np.full(n, -1)
    conj = np.zeros(n, dtype=bool)
    for i in np.argsort(y, kind="stable"):
        for j in np.nonzero(stage >= 0)[0]:
            for cj, target in ((True, C - y[j]), (False, C + y[j])):
                if abs(y[i] - target) <= tol:
                    stage[i], src[i], conj[i] = stage[j] + 1, j, cj
                    break
            if stage[i] >= 0:
                break
        if stage[i] < 0:
            stage[i] = 0
    order = []
    groups = []
    for s in range(int(stage.max()) + 1):
        for cj in ((False,) if s == 0 else (True, False)):
            members = [i for i in range(n) if stage[i] == s and (s == 0 or conj[i] == cj)]
            if members:
                groups.append((s, cj, members))
                order += members
    pos = {node: k for k, node in enumerate(order)}
    stages = []
    for s, cj, members in groups:
        if s == 0:
            continue
        start = pos[members[0]]
        stages.append((start, start + len(members), [pos[int(src[i])] for i in members], cj))
    return float(C), np.array(order), stages


def _y_moments(rule: InformationRule, q: torch.Tensor, pz: torch.Tensor,
               lg: torch.Tensor) -> torch.Tensor:
    """``prod_j (q_j + pz_j e^{i y_k lg_j})`` for ``q, pz, lg (R, W)``: ``(R, S)``, the nodes in
    the order of ``rule.y`` (:func:`_y_plan`'s: direct cos/sin first, then the derived ones);
    the complex factors written straight into a complex buffer's real view."""
    R, W = lg.shape
    S, D = rule.y.shape[0], rule.y_direct
    dt = torch.complex128 if lg.dtype == torch.float64 else torch.complex64
    # nodes outermost: every stage reads and writes whole contiguous (R, W) planes
    e = torch.empty((S, R, W), dtype=dt, device=lg.device)
    v = torch.view_as_real(e)
    ang = rule.y[:D, None, None] * lg
    v[:D, ..., 0] = torch.cos(ang)
    v[:D, ..., 1] = torch.sin(ang)
    if rule.y_stages:
        ac = rule.y_shift * lg
        es = _complex(torch.cos(ac), torch.sin(ac))
        for start, stop, src, cj in rule.y_stages:
            s = e[src[0]:src[0] + len(src)] if _run(src) else e[src]
            torch.mul(torch.conj_physical(s) if cj else s, es, out=e[start:stop])
    e.mul_(pz)
    v[..., 0].add_(q)
    return torch.prod(e, dim=-1).transpose(0, 1)


def _run(idx: list) -> bool:
    """Whether ``idx`` is a run of consecutive increasing integers."""
    return all(b == a + 1 for a, b in zip(idx, idx[1:], strict=False))


def _block_moments(rule: InformationRule, p: torch.Tensor, lg: torch.Tensor,
                   h_row: torch.Tensor, n_mb: int) -> tuple[torch.Tensor, ...]:
    """The moments of rows ``p, lg (R, W)`` (``h_row (R,)`` their Mellin-Barnes spacing):
    ``e_int (R, 8)``, ``e_t (R, T)``, ``e_y (R, Y)`` (complex), ``e_mb (R, n_mb)`` (complex)
    and ``E[a log a] (R,)``, the only parts of the reward with a window axis."""
    R, W = p.shape
    b = torch.exp(lg)
    q = 1.0 - p
    # real exponents: 1..8 by repeated multiplication of (1 - mu) into one buffer, then the
    # Abel-Plana nodes t; the factors q + p b^s formed in place
    K = len(rule.kk)
    pw = torch.empty((R, K, W), dtype=p.dtype, device=p.device)
    pw[:, 0] = b
    for k in range(1, K):
        torch.mul(pw[:, k - 1], b, out=pw[:, k])
    pz = p * pw[:, K - 1]
    e_int = torch.prod(pw.mul_(p[:, None, :]).add_(q[:, None, :]), dim=-1)
    x = torch.mul(rule.t[None, :, None], lg[:, None, :])
    e_t = torch.prod(x.exp_().mul_(p[:, None, :]).add_(q[:, None, :]), dim=-1)
    # complex exponents: 8 + i y (Abel-Plana, imaginary part), and the Mellin-Barnes nodes
    # -s_k: (1 - mu)^{-s} = (1 - mu)^{1 + sigma} e^{-i tau_k log(1 - mu)}
    e_y = _y_moments(rule, q, pz, lg)
    mag = torch.exp((1.0 + quad.MB_SIGMA) * lg)
    e_mb = _mb_moments(q, p * mag, lg, h_row, n_mb)
    f1 = q + p * b
    ealog = torch.prod(f1, dim=-1) * (p * b * lg / f1).sum(-1)
    return e_int, e_t, e_y, e_mb, ealog


def _cond_entropy(rule: InformationRule, moments, w, h_row, w_row, P_row):
    """``H[z_i | X]`` per row (the factored belief's conditional entropy, ``_cond_entropy`` of
    :mod:`~hazard_search_env.beliefs.factored.information`, without gradients) from the rows'
    :func:`_block_moments`; ``h_row, w_row, P_row`` the row's Mellin-Barnes spacing, weights
    and alias period."""
    e_int, e_t, e_y, e_mb, ealog = moments
    c = rule.c
    q0 = 1.0 - w
    kappa = w * c
    small = q0 < fm.Q0_FLOOR
    dead = kappa <= 0.0
    one = torch.ones_like(w)
    q0s = torch.where(small, one, q0)
    lam = torch.where(small | dead, one, kappa / q0s)
    L = torch.log(lam)
    k = torch.arange(w_row.shape[1], device=w.device, dtype=w.dtype)
    s_rows = torch.complex(torch.full_like(w_row.real, -1.0 - quad.MB_SIGMA),
                           k[None, :] * h_row[:, None])
    wmb = w_row * torch.exp(-s_rows * L[:, None])
    e1 = e_int[:, 0]
    S = e_int @ rule.wr_int + e_t @ rule.wr_t + (e_y @ rule.wc_y).real
    sg = quad.MB_SIGMA
    Pr = P_row
    g1 = sum(torch.exp(-sg * m * Pr) for m in (1, 2, 3))
    g1m = sum((m * Pr - 1.0) * torch.exp(-sg * m * Pr) for m in (1, 2, 3))
    tay = (0.5, -1.0 / 6.0, 1.0 / 12.0)
    img = g1 * lam * (L * e1 + ealog) + g1m * lam * e1
    for j, kk in enumerate((2, 3, 4)):
        gk = sum(torch.exp(-(kk - 1.0 - sg) * m * Pr) for m in (1, 2, 3))
        img = img + lam ** float(kk) * e_int[:, kk - 1] * (tay[j] * gk)
    B = (wmb * e_mb).sum(-1).real - img
    wlogw = _xlogx(w)
    logq0 = torch.log(q0s)
    H = -wlogw * (1.0 - c * e1) - w * S
    h_fail = -(q0 + kappa * e1) * logq0 - q0 * B
    kl = _xlogx(kappa)
    h_lim = -kl * e1 - kappa * ealog + kappa * e1
    return torch.where(dead, torch.zeros_like(H), H + torch.where(small, h_lim, h_fail))


#: Beyond one block, rows are cut to their own number of seen cells rounded up to a multiple
#: of this instead of the longest row's (paper: 36 seen cells on average, 64 at most).
WIDTH_STEP = 8


def _moments(rule: InformationRule, p: torch.Tensor, lg: torch.Tensor, count: torch.Tensor,
             h_row: torch.Tensor, n_mb: int) -> tuple[torch.Tensor, ...]:
    """:func:`_block_moments` of every row of ``p, lg (R, W)`` (seen cells first, ``count
    (R,)`` of them), the rows grouped by their width (``count`` rounded up to
    :data:`WIDTH_STEP`) and each group in blocks of :func:`row_chunk` rows (one host read of
    the group sizes); rows that fit one block stay one block of width ``W``."""
    R, W = p.shape
    width = torch.clamp(-(-count // WIDTH_STEP) * WIDTH_STEP, min=1, max=W)
    if row_chunk(W) >= R or bool((width == W).all()):
        groups = [(None, W, R)]
    else:
        perm = torch.argsort(width, stable=True)
        ws, n = torch.unique_consecutive(width[perm], return_counts=True)
        groups = [(perm, wd, m) for wd, m in zip(ws.tolist(), n.tolist(), strict=True)]
    parts = []
    start = 0
    for perm, wd, m in groups:
        ch = row_chunk(wd)
        for i in range(start, start + m, ch):
            j = min(i + ch, start + m)
            if perm is None:
                pb, lb, hb = p[i:j, :wd], lg[i:j, :wd], h_row[i:j]
            else:
                rows = perm[i:j]
                pb, lb, hb = p[rows, :wd], lg[rows, :wd], h_row[rows]
            parts.append(_block_moments(rule, pb, lb, hb, n_mb))
        start += m
    out = tuple(torch.cat(x) if len(parts) > 1 else x[0] for x in zip(*parts, strict=True))
    if groups[0][0] is None:
        return out
    inv = torch.empty_like(groups[0][0])
    inv[groups[0][0]] = torch.arange(R, device=p.device)
    return tuple(x[inv] for x in out)


def reading_information(rule: InformationRule, p: torch.Tensor, mu: torch.Tensor,
                        r: torch.Tensor, alpha: torch.Tensor) -> torch.Tensor:
    """``I[X; z_i]`` for ``p, mu (E, N, W)`` (target window occupancies and ``mu`` of eq. 8,
    0 where padded) and ``r, alpha (E, N, K)`` (hazard window, eq. 7): ``(E, N)`` nats."""
    E, N, W = p.shape
    c = rule.c
    # only the cells a reading sees matter (a factor 1 otherwise): keep those, cut to the
    # longest row (one host read of that length); each row's moments then on its own width
    nz = mu > 0.0
    count = nz.sum(dim=-1)
    k = max(int(count.max()), 1) if nz.numel() else 1
    if k < W:
        order = torch.argsort((~nz).to(torch.int8), dim=-1, stable=True)[..., :k]
        p, mu = torch.gather(p, -1, order), torch.gather(mu, -1, order)
        W = k
    w = (1.0 - rule.p_f) * torch.prod(1.0 - r * alpha, dim=-1)  # (E, N)
    lg = torch.clamp(torch.log1p(-mu), min=LOG_FLOOR)
    q0 = 1.0 - w
    small = q0 < fm.Q0_FLOOR
    dead = w * c <= 0.0
    q0s = torch.where(small, torch.ones_like(q0), q0)
    lam = torch.where(small | dead, torch.ones_like(w), w * c / q0s)
    L = torch.where(small, torch.zeros_like(w), torch.log(lam))
    h_mb, w_mb, P = _mb_rule(rule, L.max(dim=1).values)
    h_r = h_mb.repeat_interleave(N)
    w_r = w_mb.repeat_interleave(N, dim=0)
    P_r = P.repeat_interleave(N)
    pf, lgf, wf = p.reshape(E * N, W), lg.reshape(E * N, W), w.reshape(E * N)
    moments = _moments(rule, pf, lgf, count.reshape(E * N), h_r, w_r.shape[1])
    hcond = _cond_entropy(rule, moments, wf, h_r, w_r, P_r).reshape(E, N)
    e1 = torch.prod(1.0 - p * mu, dim=-1)
    p1 = w * (1.0 - c * e1)
    return torch.clamp(-(_xlogx(p1) + _xlogx(1.0 - p1)) - hcond, min=0.0)
