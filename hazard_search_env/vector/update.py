"""The factored belief's batch update (the module docstring of :mod:`.factored`) on many
beliefs at once, stored flat as ``(nodes, cells)``.

* **No-event readings** (``z = 0`` of a working robot, ``f = 0``): per node and cell the product
  of ``1 - v`` over the batch's no-event readings (a sum of ``log1p(-v)``), then
  ``p' = p b / (1 - p + p b)``, exact and order-free.
* **Events** (``z = 1``, ``f = 1``): in groups of :data:`.factored.EVENT_GROUP` consecutive
  events of a node's batch in key order, the exact marginals of
  ``prod_j Bern(p_j) prod_i (1 - c prod_j (1 - v_ij)^{x_j})`` by the expansion over the ``2^g``
  subsets of the group (:func:`.factored._joint_events`), a group whose signed sum cancels
  (``Z < 1e-8 sum |terms|``) split in halves, one after the other.
"""

from __future__ import annotations

import torch

from hazard_search_env.beliefs.factored.belief import EVENT_GROUP
from hazard_search_env.vector.spec import GridSpec

__all__ = ["quiet_update", "quiet_update_by_readings", "quiet_update_in_rounds", "event_update"]


def quiet_update(belief: torch.Tensor, scratch: torch.Tensor, node: torch.Tensor,
                 cells: torch.Tensor, values: torch.Tensor, mask: torch.Tensor | None = None,
                 logs: torch.Tensor | None = None) -> None:
    """Apply no-event readings in place: reading ``k`` of node ``node[k]`` with window
    ``cells[k]`` (``-1`` outside) and values ``values[k]``, only where ``mask[k]`` (all if
    ``None``); ``logs`` optionally ``log1p(-values)`` already (where ``values > 0``; computed
    once per reading by the caller instead of once per delivery).

    ``belief`` is ``(nodes, m)``; ``scratch`` a zero ``(nodes * m + 1,)`` buffer (the last
    slot takes the window entries outside the grid, with ``v = 0`` or masked out), left zero.
    The sums of ``log1p(-v)`` are one ``index_add_`` in reading order either way; they are
    then applied densely (every cell, keeping the untouched ones as they are) when the beliefs
    have fewer cells than the readings have window entries, else at the touched entries only.
    Both give the same bits.
    """
    if node.numel() == 0:
        return
    n_nodes, m = belief.shape
    dummy = n_nodes * m
    ok = (cells >= 0) & (values > 0.0)
    if mask is not None:
        ok &= mask[:, None]
    if logs is None:
        logs = torch.log1p(-values)
    if belief.numel() <= ok.numel():
        flat = torch.where(ok, node[:, None] * m + cells, torch.full_like(cells, dummy))
        lv = torch.where(ok, logs, torch.zeros_like(values))
        scratch.index_add_(0, flat.reshape(-1), lv.reshape(-1))
        s = scratch[:dummy].view(n_nodes, m)
        b = torch.exp(s)
        new = belief * b / (1.0 - belief + belief * b)
        belief.copy_(torch.where(s != 0.0, new, belief))
        scratch.zero_()
        return
    flat = (node[:, None] * m + cells)[ok]
    scratch.index_add_(0, flat, logs[ok])
    b = torch.exp(scratch[flat])
    view = belief.view(-1)
    pj = view[flat]
    view[flat] = pj * b / (1.0 - pj + pj * b)
    scratch[flat] = 0.0


def quiet_update_by_readings(belief: torch.Tensor, env_r: torch.Tensor, local: torch.Tensor,
                             n_local: int, cells: torch.Tensor, values: torch.Tensor,
                             env: torch.Tensor, node: torch.Tensor, src: torch.Tensor,
                             mask: torch.Tensor | None) -> None:
    """:func:`quiet_update` from a table of distinct readings: reading ``r`` of environment
    ``env_r[r]`` (its ``local[r]``-th, ``< n_local``) with window ``cells[r]``, ``values[r]``
    (all ``< 1``); delivery ``k`` brings reading ``src[k]`` to node ``node[k]`` of ``env[k]``
    (where ``mask[k]``, all if ``None``; a node gets a reading at most once).  ``belief`` is
    ``(E, M, m)``.

    The sums of ``log1p(-v)`` per node and cell are ``A_e @ L_e`` per environment (``A``
    the 0/1 deliveries ``(M, n_local)``, ``L`` the readings' logs on the whole grid ``(n_local,
    m)``): one ``log1p`` per reading instead of per delivery and no scatter per window entry
    of every delivery; the rest is :func:`quiet_update`'s dense update (cells no reading
    touches keep their bits: their sum is an exact 0)."""
    E, M, m = belief.shape
    ok = (cells >= 0) & (values > 0.0)
    lv = torch.where(ok, torch.log1p(-values), torch.zeros_like(values))
    col = torch.where(ok, cells, torch.full_like(cells, m))  # off-grid or v = 0: spare column
    logs = torch.zeros((E, n_local, m + 1), dtype=belief.dtype, device=belief.device)
    # a window's cells are distinct: one flat scatter (not a three-index put)
    row = (env_r * n_local + local) * (m + 1)
    logs.view(-1).scatter_(0, (row[:, None] + col).reshape(-1), lv.reshape(-1))
    a = torch.zeros((E, M, n_local), dtype=belief.dtype, device=belief.device)
    one = torch.ones_like(src, dtype=belief.dtype) if mask is None else mask.to(belief.dtype)
    a.view(-1).scatter_(0, (env * M + node) * n_local + local[src], one)
    s = torch.bmm(a, logs[..., :m])
    touched = s != 0.0
    # p b / (1 - p + p b) in place on the (E, M, m) temporaries
    b = s.exp_()
    pb = b.mul_(belief)
    new = pb.div_((1.0 - belief).add_(pb))
    belief.copy_(torch.where(touched, new, belief))


def quiet_update_in_rounds(belief: torch.Tensor, node: torch.Tensor, cells: torch.Tensor,
                           values: torch.Tensor, on_change=None) -> None:
    """:func:`quiet_update` as one Bayes step per delivery, ``p' = p b / (1 - p + p b)``
    with ``b = 1 - v``, for grids much larger than a window (``large``'s 80 x 80 cells).

    ``node (K,)`` sorted (each node's deliveries consecutive), ``cells, values (K, w)`` as in
    :func:`quiet_update`.  Round ``r`` applies every node's ``r``-th delivery: within a round
    no two entries share a (node, cell), so each is one gather and one scatter of the belief,
    with no ``(nodes, m)`` scratch (whose index-add, read-back and clearing were three more
    passes over scattered memory).  The steps compose to the product of the ``1 - v`` (the
    exact no-event update of the readings of eqs. 2-3), to rounding; the order is the
    deliveries', so an environment's result depends on its own deliveries only.
    ``on_change(flat, delta)``, if given, gets every changed entry once with its change (for
    :class:`.observe.GlobalRaster`).
    """
    K, w = cells.shape
    if K == 0:
        return
    m = belief.shape[1]
    view = belief.view(-1)
    # entries off the grid or with v = 0 stand in for an on-grid entry of their row (the
    # row's largest label, the robot's own cell at worst): duplicates then write equal values
    used = (cells >= 0) & (values > 0.0)
    rep = torch.argmax(cells, dim=1, keepdim=True).expand(K, w)
    col = torch.where(used, torch.arange(w, device=cells.device).expand(K, w), rep)
    flat = node[:, None] * m + torch.gather(cells, 1, col)
    v = torch.gather(values, 1, col)
    new_node = torch.ones(K, dtype=torch.bool, device=node.device)
    new_node[1:] = node[1:] != node[:-1]
    ar = torch.arange(K, device=node.device)
    rank = ar - torch.cummax(torch.where(new_node, ar, torch.zeros_like(ar)), 0).values
    # the rows in round order once: each round is then a contiguous slice
    order = torch.argsort(rank, stable=True)
    flat, v, used = flat[order].reshape(-1), v[order].reshape(-1), used[order].reshape(-1)
    start = 0
    for n in torch.bincount(rank).tolist():
        sl = slice(start * w, (start + n) * w)
        start += n
        f, vr = flat[sl], v[sl]
        pj = view[f]
        b = 1.0 - vr
        new = torch.where(vr > 0.0, pj * b / (1.0 - pj + pj * b), pj)
        view.scatter_(0, f, new)
        if on_change is not None:  # the substituted duplicates counted once (their own)
            on_change(f, torch.where(used[sl], new - pj, torch.zeros_like(pj)))


_SUBSETS = {g: torch.tensor([[(s >> i) & 1 for i in range(g)] for s in range(1 << g)],
                            dtype=torch.float64) for g in range(1, EVENT_GROUP + 1)}


def _joint(belief: torch.Tensor, grid: GridSpec, node: torch.Tensor, ix0: torch.Tensor,
           iy0: torch.Tensor, cells: torch.Tensor, vals: torch.Tensor, c: float,
           on_change=None) -> None:
    """Groups of exactly ``g`` events: ``node (G,)``, windows ``ix0, iy0 (G, g)``,
    ``cells, vals (G, g, w)``; in place (:func:`.factored._joint_events`)."""
    G, g, w = cells.shape
    if G == 0:
        return
    wx, wy = grid.window
    ny = grid.shape[1]
    # the signed sum over the 2^g subsets cancels: float64 whatever the belief's dtype
    dt = torch.float64
    vals = vals.to(dt)
    ent = cells.reshape(G, g * w)  # every window entry of the group
    lx = torch.div(ent, ny, rounding_mode="floor")
    ly = ent - lx * ny
    ox = lx[:, None, :] - ix0[:, :, None]  # (G, g, g*w): offset in event k's window
    oy = ly[:, None, :] - iy0[:, :, None]
    inside = (ox >= 0) & (ox < wx) & (oy >= 0) & (oy < wy) & (ent >= 0)[:, None, :]
    pos = torch.where(inside, ox * wy + oy, torch.zeros_like(ox))
    v = torch.gather(vals, 2, pos)
    v = torch.where(inside, v, torch.zeros_like(v))
    has = v > 0.0
    logb = torch.where(has, torch.log1p(-v), torch.zeros_like(v))  # (G, g, g*w)
    label = has.any(dim=1)  # the cell is one of the group's labels
    src = torch.arange(g, device=cells.device).repeat_interleave(w)  # event of each entry
    earlier = torch.arange(g, device=cells.device)[:, None] < src[None, :]  # (g, g*w)
    dup = (inside & earlier[None]).any(dim=1)
    rep = label & ~dup  # one entry per label
    sub = _SUBSETS[g].to(device=cells.device, dtype=dt)  # (2^g, g)
    log_big_b = torch.matmul(sub, logb)  # (G, 2^g, g*w)
    flat = node[:, None] * belief.shape[1] + torch.clamp(ent, min=0)
    pj = belief.view(-1)[flat].to(dt)  # (G, g*w)
    big_b = torch.exp(log_big_b)
    t = torch.log1p(-pj[:, None, :] * (1.0 - big_b))
    t = torch.where(rep[:, None, :], t, torch.zeros_like(t))
    size = sub.sum(dim=1)
    coef = (-1.0) ** size * c ** size * torch.exp(t.sum(dim=2))  # (G, 2^g)
    z = coef.sum(dim=1)
    split = (z < 1e-8 * coef.abs().sum(dim=1)) if g > 1 else torch.zeros_like(z, dtype=bool)
    num = torch.einsum("gs,gse->ge", coef, torch.exp(log_big_b - t))
    new = torch.clamp(pj * num / z[:, None], 0.0, 1.0)
    write = rep & ~split[:, None]
    at, val = flat[write], new[write].to(belief.dtype)
    if on_change is not None:
        on_change(at, val - belief.view(-1)[at])
    belief.view(-1)[at] = val
    if bool(split.any()):
        k = torch.nonzero(split).reshape(-1)
        half = g // 2
        for sl in (slice(0, half), slice(half, g)):
            _joint(belief, grid, node[k], ix0[k, sl], iy0[k, sl], cells[k, sl], vals[k, sl], c,
                   on_change)


def event_update(belief: torch.Tensor, grid: GridSpec, node: torch.Tensor, ix0: torch.Tensor,
                 iy0: torch.Tensor, cells: torch.Tensor, vals: torch.Tensor, c: float,
                 on_change=None) -> None:
    """Apply event readings in place, ``node (K,)`` sorted so that each node's events are
    consecutive and in key order; windows ``ix0, iy0 (K,)``, ``cells, vals (K, w)``.

    Round ``r`` applies every node's ``r``-th group of :data:`EVENT_GROUP` events; within a
    round, groups are bucketed by their size ``g`` (``2^g`` subsets each).
    ``on_change(flat, delta)``, if given, gets every write with its change
    (:class:`.observe.GlobalRaster`).
    """
    K = node.numel()
    if K == 0:
        return
    new_node = torch.ones(K, dtype=torch.bool, device=node.device)
    new_node[1:] = node[1:] != node[:-1]
    start = torch.cummax(torch.where(new_node, torch.arange(K, device=node.device),
                                     torch.zeros_like(node)), dim=0).values
    rank = torch.arange(K, device=node.device) - start
    _, inverse, counts = torch.unique_consecutive(node, return_inverse=True, return_counts=True)
    n_here = counts[inverse]
    group = torch.div(rank, EVENT_GROUP, rounding_mode="floor")
    gsize = torch.clamp(n_here - group * EVENT_GROUP, max=EVENT_GROUP)
    first = (rank % EVENT_GROUP) == 0
    n_rounds = int(group.max()) + 1
    for rnd in range(n_rounds):
        for g in range(1, EVENT_GROUP + 1):
            heads = torch.nonzero(first & (group == rnd) & (gsize == g)).reshape(-1)
            if heads.numel() == 0:
                continue
            idx = heads[:, None] + torch.arange(g, device=node.device)[None, :]
            _joint(belief, grid, node[heads], ix0[idx], iy0[idx], cells[idx], vals[idx], c,
                   on_change)
