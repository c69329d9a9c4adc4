"""The learned policy's inputs from the batched simulator's state, in torch.

:func:`learned_features`: the ``self`` features of
:meth:`~agents.learned.features.FeatureExtractor.self_features` for every robot of every
environment of a :class:`~hazard_search_env.vector.env.VecHazardSearchEnv` at once, from the
batched state and the observations; :func:`neighbour_features`: its neighbour rows, padded,
with a mask.  Equal to those from the views (``tests/test_vector_bridge.py``).
"""

from __future__ import annotations

import math

import numpy as np
import torch

from agents.learned.features import FeatureExtractor
from hazard_search_env.core.grids import RegularGrid
from hazard_search_env.vector.observe import spread

__all__ = ["learned_features", "neighbour_features"]


def _h_dh(p: torch.Tensor, clip: float = 1e-12):
    p = torch.clamp(p, clip, 1.0 - clip)
    lp, l1p = torch.log(p), torch.log1p(-p)
    return -(p * lp + (1.0 - p) * l1p), l1p - lp


def _h_into(p: torch.Tensor, out: torch.Tensor, clip: float = 1e-12) -> torch.Tensor:
    """:func:`_h_dh`'s ``h`` alone, written into ``out``, the same operations in the same order
    (bit for bit), with one temporary of ``p``'s size instead of six (``p`` a block of rows
    small enough to stay in cache: the belief of a large world is 6,400 cells per robot)."""
    q = torch.clamp(p, clip, 1.0 - clip)
    torch.log(q, out=out)
    out.mul_(q)  # p log p
    l1p = torch.neg(q).log1p_()
    l1p.mul_(torch.rsub(q, 1.0))  # (1 - p) log(1 - p)
    return out.add_(l1p).neg_()


def _unit_log(g: torch.Tensor, floor: float):
    """Unit direction ``(..., 2)`` (zero for zero) and ``log(floor + |g|)``."""
    n = torch.hypot(g[..., 0], g[..., 1])
    safe = torch.where(n > 0, n, torch.ones_like(n))
    u = torch.where((n > 0)[..., None], g / safe[..., None], torch.zeros_like(g))
    return u, torch.log(floor + n)


class _Constants:
    """Per env: the feature extractor's kernels and the target cells' centres as tensors."""

    def __init__(self, env) -> None:
        cfg = env.config
        dev = env.device
        self.extractor = FeatureExtractor()
        ks, dks, kh, dkh, h_ks, dh_ks = self.extractor.kernels(cfg)
        f = dict(dtype=torch.float64, device=dev)
        self.ks, self.dks = torch.as_tensor(ks, **f), torch.as_tensor(dks, **f)
        self.kh, self.dkh = torch.as_tensor(kh, **f), torch.as_tensor(dkh, **f)
        self.h_ks, self.dh_ks = torch.as_tensor(h_ks, **f), torch.as_tensor(dh_ks, **f)
        grid = RegularGrid.with_side(cfg.width, cfg.height, cfg.min_leaf_size,
                                     cfg.sample_spacing)
        self.centers = torch.as_tensor(np.array(grid.centers), **f)
        self.centers_x = self.centers[:, 0].contiguous()
        self.centers_y = self.centers[:, 1].contiguous()
        lay = env.observation_layout
        self.ego_lo = torch.as_tensor(np.arange(lay.ego_pixels) * lay.resolution
                                      - lay.ego_extent, **f)


def _constants(env) -> _Constants:
    got = getattr(env, "_bridge_constants", None)
    if got is None:
        got = env._bridge_constants = _Constants(env)
    return got


def learned_features(env, obs: torch.Tensor, rows_per_block: int = 64) -> torch.Tensor:
    """The learned policy's ``self`` features of every robot, ``(E, N, self_size)`` float64
    (``FeatureExtractor.self_features`` of each robot's view and observation, which returns
    them in float32), from the batched beliefs and ``obs (E, N, obs_dim)``, the observations
    the env returned for the current state."""
    cfg = env.config
    spec = env.spec
    k = _constants(env)
    lay = env.observation_layout
    E, N = env.num_envs, env.n_robots
    obs64 = obs.to(torch.float64)
    q = env.q.to(torch.float64)
    phi = env.P[:, :N].to(torch.float64)
    h = torch.empty(phi.shape, dtype=torch.float64, device=phi.device)
    if phi.device.type != "cpu":  # one kernel per operation: no cache to stay in
        _h_into(phi, h)
    else:  # phi is a strided view of the beliefs: blocks of it, never a copy
        for e in range(E):
            for a in range(0, N, rows_per_block):
                _h_into(phi[e, a:a + rows_per_block], h[e, a:a + rows_per_block])
    hf = h.reshape(E * N, -1)
    res = lay.resolution
    x0 = k.ego_lo + q[..., 0, None]
    y0 = k.ego_lo + q[..., 1, None]
    kx, ky = spec.ego_cells(spec.target)
    ego_h = spread(spec.target, h, x0, x0 + res, y0, y0 + res, kx, ky)
    sl = lay.channels
    rho_t = torch.clamp(obs64[..., sl["ego_targets"].slice], 0.0, 1.0)
    psi = obs64[..., sl["ego_hazards"].slice]
    h_pm, dh_pm = _h_dh(rho_t * k.ks)
    info = h_pm.sum(-1) - rho_t @ k.h_ks
    u_info, l_info = _unit_log((rho_t * (dh_pm - k.dh_ks)) @ k.dks, 1e-6)
    seen = ego_h @ k.ks
    u_seen, l_seen = _unit_log(ego_h @ k.dks, 1e-6)
    rho = -math.log1p(-cfg.p_f) + psi @ k.kh
    u_risk, l_risk = _unit_log(psi @ k.dkh, 1e-9)
    # the goal block, in blocks of rows (the (rows, cells, 2) offsets stay small)
    qf = q.reshape(E * N, 2)
    to_best = torch.zeros((E * N, 2), dtype=torch.float64, device=q.device)
    best = torch.zeros(E * N, dtype=torch.float64, device=q.device)
    dbest = torch.zeros(E * N, dtype=torch.float64, device=q.device)
    pull = torch.zeros((E * N, 2), dtype=torch.float64, device=q.device)
    for a in range(0, E * N, rows_per_block):
        sl_ = slice(a, a + rows_per_block)
        # the offsets' x and y as contiguous planes (torch's vectorized hypot; its distances
        # may differ from numpy's, the views', in the last bit, as the pull's sum order does)
        cx = k.centers_x[None] - qf[sl_, 0, None]
        cy = k.centers_y[None] - qf[sl_, 1, None]
        d = torch.hypot(cx, cy)
        score = hf[sl_] / (d + cfg.sensor_radius)
        j = torch.argmax(score, dim=1)
        r_ = torch.arange(j.numel(), device=q.device)
        dj = d[r_, j]
        cj = torch.stack((cx[r_, j], cy[r_, j]), dim=-1)
        far = dj > 1e-9
        to_best[sl_] = torch.where(far[:, None], cj / torch.where(far, dj, 1.0)[:, None],
                                   torch.zeros_like(cj))
        best[sl_] = score[r_, j]
        dbest[sl_] = dj
        w = score.div_(torch.clamp(d, min=1e-9))
        pull[sl_] = _unit_log(torch.stack(((w * cx).sum(-1), (w * cy).sum(-1)), dim=-1),
                              1e-9)[0]
    extra = torch.cat([
        torch.log(1e-6 + info)[..., None], u_info, l_info[..., None],
        torch.log(1e-6 + seen)[..., None], u_seen, l_seen[..., None],
        torch.log(1e-9 + rho)[..., None], u_risk, l_risk[..., None],
        to_best.reshape(E, N, 2), torch.log(1e-9 + best).reshape(E, N, 1),
        (dbest / cfg.sensor_radius).reshape(E, N, 1), pull.reshape(E, N, 2),
        h.max(dim=-1).values[..., None], (h.sum(-1) / 10.0)[..., None],
        (phi.sum(-1) / cfg.max_targets)[..., None]], dim=-1)
    return torch.cat([obs64, ego_h, extra], dim=-1)


def neighbour_features(env) -> tuple[torch.Tensor, torch.Tensor]:
    """The neighbour rows of every robot, padded: ``(E, N, N, 4)`` float64 (row ``k`` of robot
    ``i`` for robot ``k``) and the mask ``(E, N, N)`` of the robots ``i`` knows of (within
    ``R_c``); ``FeatureExtractor.neighbours`` gives the masked rows in index order."""
    cfg = env.config
    q = env.q.to(torch.float64)
    off = q[:, None, :, :] - q[:, :, None, :]  # (E, i, k, 2): q_k - q_i
    d = torch.linalg.vector_norm(q[:, :, None, :] - q[:, None, :, :], dim=-1)
    known = d <= cfg.comm_radius
    known &= ~torch.eye(env.n_robots, dtype=torch.bool, device=q.device)
    dd = torch.hypot(off[..., 0], off[..., 1])
    rows = torch.cat([off / cfg.comm_radius, (dd / cfg.comm_radius)[..., None],
                      (dd / (2.0 * cfg.sensor_radius))[..., None]], dim=-1)
    return rows, known
