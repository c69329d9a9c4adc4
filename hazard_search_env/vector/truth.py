"""Ground truth of many environments: targets, hazards and robot starts at reset, and the
sampling of failures then detections at every step (eqs. 2-3 on the true points).

The same distributions as :class:`~hazard_search_env.world.World`: ``1..max_targets`` targets
(or ``n_targets``) uniform in the world at least ``max(target_min_separation,
min_leaf_size)`` apart, ``0..max_hazards`` hazards (or ``n_hazards``) at least
``hazard_base_clearance`` from the base and ``hazard_radius`` apart, accepted greedily from a
stream of uniform candidates; the robots start where :func:`.world.start_positions` puts them.
The draws are the counter-based ones of :mod:`.random`, not the single env's generator.
"""

from __future__ import annotations

import numpy as np
import torch

from hazard_search_env.core.world import start_positions
from hazard_search_env.vector.random import PURPOSE, uniform
from hazard_search_env.vector.spec import VecSpec

__all__ = ["draw_points", "draw_truth", "sense", "starts"]

_CANDIDATES = 64  # candidates per point to place (more than enough at the presets' densities)


def draw_points(spec: VecSpec, seed: int, env: torch.Tensor, episode: torch.Tensor,
                kind: str) -> tuple[torch.Tensor, torch.Tensor]:
    """Targets or hazards (``kind``) of the environments ``env``: points ``(B, k_max, 2)`` and
    their mask ``(B, k_max)``; ``ValueError`` if some cannot be placed."""
    c = spec.config
    k_max, fixed = ((c.max_targets, c.n_targets) if kind == "targets"
                    else (c.max_hazards, c.n_hazards))
    Bn = env.shape[0]
    dev, dt = spec.device, torch.float64  # the truth is float64 in every dtype
    if fixed is None:
        lo = 1 if kind == "targets" else 0
        u = uniform(seed, env, episode, 0, PURPOSE["n_" + kind], (1,))[:, 0]
        n = lo + torch.floor(u * (k_max + 1 - lo)).to(torch.int64)
    else:
        n = torch.full((Bn,), int(fixed), dtype=torch.int64, device=dev)
    n_cand = _CANDIDATES * max(k_max, 1)
    cand = uniform(seed, env, episode, 0, PURPOSE[kind], (n_cand, 2)).to(dt)
    cand = cand * spec.tensor([c.width, c.height], dt)
    pts = torch.zeros((Bn, k_max, 2), dtype=dt, device=dev)
    count = torch.zeros(Bn, dtype=torch.int64, device=dev)
    slots = torch.arange(k_max, device=dev)
    base = spec.tensor(spec.base, dt)
    for k in range(n_cand):
        p = cand[:, k]
        held = slots[None, :] < count[:, None]
        d = torch.linalg.vector_norm(pts - p[:, None, :], dim=-1)
        if kind == "targets":
            ok = ~(held & (d < spec.target_sep)).any(dim=1)
        else:
            ok = ((torch.linalg.vector_norm(p - base, dim=-1) >= c.hazard_base_clearance)
                  & ~(held & (d < c.hazard_radius)).any(dim=1))
        take = ok & (count < n)
        idx = torch.clamp(count, max=max(k_max - 1, 0))
        if k_max:
            cur = pts[torch.arange(Bn, device=dev), idx]
            pts[torch.arange(Bn, device=dev), idx] = torch.where(take[:, None], p, cur)
        count = count + take.to(torch.int64)
    if bool((count < n).any()):
        raise ValueError(f"could not place the true {kind} with the given spacing")
    return pts, slots[None, :] < count[:, None]


def starts(spec: VecSpec) -> torch.Tensor:
    """The robots' start positions ``(N, 2)`` (:func:`.world.start_positions`)."""
    return spec.tensor(np.asarray(start_positions(spec.config), dtype=np.float64), torch.float64)


def draw_truth(spec: VecSpec, seed: int, env: torch.Tensor, episode: torch.Tensor):
    """``(targets, target_mask, hazards, hazard_mask)`` of a fresh episode per environment."""
    t, tm = draw_points(spec, seed, env, episode, "targets")
    h, hm = draw_points(spec, seed, env, episode, "hazards")
    return t, tm, h, hm


def event_probability(q: torch.Tensor, pts: torch.Tensor, mask: torch.Tensor, peak: float,
                      sigma: float, radius: float, leak: float) -> torch.Tensor:
    """``1 - (1 - leak) prod_x (1 - g(q_i, x))`` over the true points (eqs. 2-3), ``(B, N)``."""
    diff = q[:, :, None, :] - pts[:, None, :, :]
    d2 = (diff * diff).sum(-1)
    g = torch.where(d2 <= radius ** 2, peak * torch.exp(-d2 / sigma ** 2), torch.zeros_like(d2))
    g = torch.where(mask[:, None, :], g, torch.zeros_like(g))
    return 1.0 - (1.0 - leak) * torch.prod(1.0 - g, dim=-1)


def sense(spec: VecSpec, q, targets, tmask, hazards, hmask, u) -> tuple[torch.Tensor, ...]:
    """Failures ``f`` then detections ``z`` (0 if failed) from the uniforms ``u (B, 2, N)``
    (:meth:`.World.sense`), both ``(B, N)`` bool."""
    c = spec.config
    pf = event_probability(q, hazards, hmask, 1.0 - c.hazard_p_s, c.hazard_sigma,
                           c.hazard_radius, c.p_f)
    pd = event_probability(q, targets, tmask, 1.0 - c.sensor_p_fn, c.sensor_sigma,
                           c.sensor_radius, c.p_fp)
    f = u[:, 0] < pf
    z = (u[:, 1] < pd) & ~f
    return f, z
