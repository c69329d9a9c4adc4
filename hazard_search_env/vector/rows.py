"""Local model rows (eqs. 7-8) of many readings at once: :meth:`.RegularGrid.local_average`
in torch.

A reading at ``q`` sees the fixed ``wx x wy`` block of cells whose lower-left cell is
``floor((q - R) / s)``; its row holds, per window cell, the mean of the truncated Gaussian
``g(q, e)`` over the cell's sample points ``e`` (``mu`` of eq. 8 on the target grid, ``alpha``
of eq. 7 on the hazard grid), 0 outside the world (label ``-1``).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from hazard_search_env.vector.spec import GridSpec

__all__ = ["Rows", "block_rows", "local_rows", "READING_BLOCK"]


@dataclass
class Rows:
    """Rows of ``...`` readings: ``ix0, iy0`` the window's first cell (``...``), ``cells``
    ``(..., w)`` flat labels (-1 outside), ``values`` ``(..., w)``."""

    ix0: torch.Tensor
    iy0: torch.Tensor
    cells: torch.Tensor
    values: torch.Tensor


def _lattice(pattern: torch.Tensor):
    """``(xs, ys)`` if ``pattern (S, 2)`` is the x-major product ``xs x ys`` (as
    :func:`.models.lattice_samples` makes it), else ``None``."""
    xs = torch.unique(pattern[:, 0])
    ys = torch.unique(pattern[:, 1])
    if xs.numel() * ys.numel() != pattern.shape[0]:
        return None
    prod = torch.stack([xs[:, None].expand(-1, ys.numel()), ys[None, :].expand(xs.numel(), -1)],
                       dim=-1).reshape(-1, 2)
    return (xs, ys) if torch.equal(prod, pattern) else None


#: Readings per block of :func:`local_rows`: the ``(readings, wx, wy, S)`` temporaries of one
#: block stay in the cache, whatever the number of environments.
READING_BLOCK = 1024


def local_rows(grid: GridSpec, q: torch.Tensor, pattern: torch.Tensor) -> Rows:
    """:func:`block_rows` of ``q (..., 2)`` in blocks of :data:`READING_BLOCK` readings."""
    lead = q.shape[:-1]
    flat = q.reshape(-1, 2)
    n = flat.shape[0]
    if n <= READING_BLOCK:
        return block_rows(grid, q, pattern)
    parts = [block_rows(grid, flat[i:i + READING_BLOCK], pattern)
             for i in range(0, n, READING_BLOCK)]
    w = parts[0].cells.shape[-1]
    return Rows(torch.cat([r.ix0 for r in parts]).reshape(lead),
                torch.cat([r.iy0 for r in parts]).reshape(lead),
                torch.cat([r.cells for r in parts]).reshape(*lead, w),
                torch.cat([r.values for r in parts]).reshape(*lead, w))


def block_rows(grid: GridSpec, q: torch.Tensor, pattern: torch.Tensor) -> Rows:
    """Cell averages of ``grid``'s model around points ``q (..., 2)`` on their windows.

    The arithmetic of :meth:`.RegularGrid.local_average`: sample points ``corner + pattern``,
    ``d^2 = dx dx + dy dy`` (bit for bit, so the cut ``d^2 <= R^2`` is the same), ``peak
    exp(-d^2 / sigma^2)`` inside ``R``, the mean over the samples.  Where the pattern is a
    product lattice (always, for :func:`.models.lattice_samples`) the Gaussian is evaluated
    per axis, ``peak exp(-dx^2 / sigma^2) exp(-dy^2 / sigma^2)`` (within 3 ulp of the joint
    exponential), on ``(wx, Sx) + (wy, Sy)`` instead of ``wx wy S`` points.
    """
    lead = q.shape[:-1]
    wx, wy = grid.window
    sx, sy = grid.cell
    nx, ny = grid.shape
    r = grid.radius
    ix0 = torch.floor((q[..., 0] - r) / sx).to(torch.int64)
    iy0 = torch.floor((q[..., 1] - r) / sy).to(torch.int64)
    ax = torch.arange(wx, device=q.device)
    ay = torch.arange(wy, device=q.device)
    ix = ix0[..., None] + ax  # (..., wx)
    iy = iy0[..., None] + ay
    okx = (ix >= 0) & (ix < nx)
    oky = (iy >= 0) & (iy < ny)
    ok = (okx[..., :, None] & oky[..., None, :]).reshape(*lead, wx * wy)
    cells = (ix[..., :, None] * ny + iy[..., None, :]).reshape(*lead, wx * wy)
    cells = torch.where(ok, cells, torch.full_like(cells, -1))
    zero = torch.zeros((), dtype=q.dtype, device=q.device)
    lat = _lattice(pattern)
    if lat is None:
        return Rows(ix0, iy0, cells, _joint_values(grid, q, ix, iy, ok, pattern))
    xs, ys = lat
    # per axis: d = q - (corner + offset), corner = i * s (RegularGrid.bounds)
    dx = q[..., 0, None, None] - ((ix.to(q.dtype) * sx)[..., :, None] + xs)  # (..., wx, Sx)
    dy = q[..., 1, None, None] - ((iy.to(q.dtype) * sy)[..., :, None] + ys)  # (..., wy, Sy)
    dx2, dy2 = dx * dx, dy * dy
    s2 = grid.sigma ** 2
    gx = grid.peak * torch.exp(-dx2 / s2)
    gy = torch.exp(-dy2 / s2)
    # (..., wx, Sx, wy * Sy): the long axis innermost
    nsx, nsy = xs.numel(), ys.numel()
    dy2f = dy2.reshape(*lead, 1, 1, wy * nsy)
    d2 = dx2[..., :, :, None] + dy2f
    g = torch.where(d2 <= r * r, gx[..., :, :, None] * gy.reshape(*lead, 1, 1, wy * nsy), zero)
    # the mean over the samples as sums of slices (contiguous adds, not a strided reduction)
    acc = g[..., 0, :]
    for k in range(1, nsx):
        acc = acc + g[..., k, :]
    acc = acc.reshape(*lead, wx, wy, nsy)
    vals = acc[..., 0]
    for k in range(1, nsy):
        vals = vals + acc[..., k]
    vals = vals.reshape(*lead, wx * wy) / float(nsx * nsy)
    return Rows(ix0, iy0, cells, torch.where(ok, vals, zero))


def _joint_values(grid: GridSpec, q, ix, iy, ok, pattern) -> torch.Tensor:
    """The general case of :func:`local_rows` (any sample pattern)."""
    lead = q.shape[:-1]
    wx, wy = grid.window
    sx, sy = grid.cell
    r = grid.radius
    cx = (ix.to(q.dtype) * sx)[..., :, None].expand(*lead, wx, wy).reshape(*lead, wx * wy)
    cy = (iy.to(q.dtype) * sy)[..., None, :].expand(*lead, wx, wy).reshape(*lead, wx * wy)
    px = cx[..., None] + pattern[:, 0]  # (..., w, S)
    py = cy[..., None] + pattern[:, 1]
    dx = q[..., 0, None, None] - px
    dy = q[..., 1, None, None] - py
    d2 = dx * dx + dy * dy
    g = torch.where(d2 <= r * r, grid.peak * torch.exp(-d2 / grid.sigma ** 2),
                    torch.zeros((), dtype=q.dtype, device=q.device))
    g = torch.where(ok[..., None], g, torch.zeros((), dtype=q.dtype, device=q.device))
    return g.mean(dim=-1)
