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

_ROW_CHUNK = 512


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
        f = dict(device=device, dtype=dtype)
        cf = dict(device=device, dtype=self.cdtype)
        self.kk = torch.as_tensor(kk, **f)
        self.wr_int = torch.as_tensor(wr_int, **f)
        self.t = torch.as_tensor(t, **f)
        self.wr_t = torch.as_tensor(wr_t, **f)
        self.y = torch.as_tensor(quad.AP_Y, **f)
        self.wc_y = torch.as_tensor(wc_y, **cf)
        # the longest Mellin-Barnes rule any robot can need: lambda <= c (1 - p_f) / p_f
        l_bound = max(math.log(c * (1.0 - p_f) / p_f), 0.0) + 1.0
        p_big = max(8.0 * np.pi, l_bound + 22.0)
        tmax = 12.0 + quad.MB_SIGMA * l_bound / np.pi
        self.n_mb = int(math.ceil(tmax / (2.0 * np.pi / p_big))) + 1
        self.device = device


def _moments(p: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
    """``prod_j (1 - p_j + p_j z_sj)`` for ``p (R, W)``, ``z (R, S, W)``: ``(R, S)``."""
    return torch.prod((1.0 - p)[:, None, :] + p[:, None, :] * z, dim=-1)


def _xlogx(x: torch.Tensor) -> torch.Tensor:
    return torch.where(x > 0, x * torch.log(torch.where(x > 0, x, torch.ones_like(x))),
                       torch.zeros_like(x))


def _mb_rule(rule: InformationRule, l_max: torch.Tensor):
    """Per environment ``(E,)``: nodes ``s (E, K)``, weights ``(E, K)`` (0 beyond the rule)
    and the alias period ``P (E,)`` of :func:`.quadrature.mb_rule`."""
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
    return s, w, P


def _cond_entropy(rule: InformationRule, p, lg, w, env_of_row, s_mb, w_mb, P):
    """``H[z_i | X]`` per row (the factored belief's conditional entropy, ``_cond_entropy`` of
    :mod:`~hazard_search_env.beliefs.factored.information`, without gradients)."""
    c = rule.c
    b = torch.exp(lg)
    # integer exponents 1..8 by repeated multiplication of (1 - mu)
    powers = [b]
    for _ in range(len(rule.kk) - 1):
        powers.append(powers[-1] * b)
    e_int = _moments(p, torch.stack(powers, dim=1))
    e_t = _moments(p, torch.exp(rule.t[None, :, None] * lg[:, None, :]))
    ylg = rule.y[None, :, None] * lg[:, None, :]
    b8 = powers[-1][:, None, :]
    e_y = _moments(p.to(rule.cdtype), torch.complex(b8 * torch.cos(ylg), b8 * torch.sin(ylg)))
    q0 = 1.0 - w
    kappa = w * c
    small = q0 < fm.Q0_FLOOR
    dead = kappa <= 0.0
    one = torch.ones_like(w)
    q0s = torch.where(small, one, q0)
    lam = torch.where(small | dead, one, kappa / q0s)
    L = torch.log(lam)
    s_rows = s_mb[env_of_row]  # (R, K)
    wmb = w_mb[env_of_row] * torch.exp(-s_rows * L[:, None])
    # (1 - mu)^{-s} = (1 - mu)^{1 + sigma} e^{-i tau log(1 - mu)} (real exp, cos, sin)
    mag = torch.exp((1.0 + quad.MB_SIGMA) * lg)[:, None, :]
    ang = s_rows.imag[:, :, None] * lg[:, None, :]
    e_mb = _moments(p.to(rule.cdtype), torch.complex(mag * torch.cos(ang), -mag * torch.sin(ang)))
    f1 = 1.0 - p + p * b
    ealog = torch.prod(f1, dim=-1) * (p * b * lg / f1).sum(-1)
    e1 = e_int[:, 0]
    S = e_int @ rule.wr_int + e_t @ rule.wr_t + (e_y @ rule.wc_y).real
    sg = quad.MB_SIGMA
    Pr = P[env_of_row]
    g1 = sum(torch.exp(-sg * m * Pr) for m in (1, 2, 3))
    g1m = sum((m * Pr - 1.0) * torch.exp(-sg * m * Pr) for m in (1, 2, 3))
    tay = (0.5, -1.0 / 6.0, 1.0 / 12.0)
    img = g1 * lam * (L * e1 + ealog) + g1m * lam * e1
    for j, k in enumerate((2, 3, 4)):
        gk = sum(torch.exp(-(k - 1.0 - sg) * m * Pr) for m in (1, 2, 3))
        img = img + lam ** float(k) * e_int[:, k - 1] * (tay[j] * gk)
    B = (wmb * e_mb).sum(-1).real - img
    wlogw = _xlogx(w)
    logq0 = torch.log(q0s)
    H = -wlogw * (1.0 - c * e1) - w * S
    h_fail = -(q0 + kappa * e1) * logq0 - q0 * B
    kl = _xlogx(kappa)
    h_lim = -kl * e1 - kappa * ealog + kappa * e1
    return torch.where(dead, torch.zeros_like(H), H + torch.where(small, h_lim, h_fail))


def reading_information(rule: InformationRule, p: torch.Tensor, mu: torch.Tensor,
                        r: torch.Tensor, alpha: torch.Tensor) -> torch.Tensor:
    """``I[X; z_i]`` for ``p, mu (E, N, W)`` (target window occupancies and ``mu`` of eq. 8,
    0 where padded) and ``r, alpha (E, N, K)`` (hazard window, eq. 7): ``(E, N)`` nats."""
    E, N, W = p.shape
    c = rule.c
    # only the cells a reading sees matter (a factor 1 otherwise): keep those, cut to the
    # longest row (one host read of that length)
    nz = mu > 0.0
    k = max(int(nz.sum(dim=-1).max()), 1) if nz.numel() else 1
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
    s_mb, w_mb, P = _mb_rule(rule, L.max(dim=1).values)
    env_of_row = torch.arange(E, device=p.device).repeat_interleave(N)
    pf, lgf, wf = p.reshape(E * N, W), lg.reshape(E * N, W), w.reshape(E * N)
    hcond = torch.cat([
        _cond_entropy(rule, pf[i:i + _ROW_CHUNK], lgf[i:i + _ROW_CHUNK], wf[i:i + _ROW_CHUNK],
                      env_of_row[i:i + _ROW_CHUNK], s_mb, w_mb, P)
        for i in range(0, E * N, _ROW_CHUNK)]).reshape(E, N)
    e1 = torch.prod(1.0 - p * mu, dim=-1)
    p1 = w * (1.0 - c * e1)
    return torch.clamp(-(_xlogx(p1) + _xlogx(1.0 - p1)) - hcond, min=0.0)
