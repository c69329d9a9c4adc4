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

__all__ = ["Rows", "local_rows"]


@dataclass
class Rows:
    """Rows of ``...`` readings: ``ix0, iy0`` the window's first cell (``...``), ``cells``
    ``(..., w)`` flat labels (-1 outside), ``values`` ``(..., w)``."""

    ix0: torch.Tensor
    iy0: torch.Tensor
    cells: torch.Tensor
    values: torch.Tensor


def local_rows(grid: GridSpec, q: torch.Tensor, pattern: torch.Tensor) -> Rows:
    """Cell averages of ``grid``'s model around points ``q (..., 2)`` on their windows.

    The arithmetic of :meth:`.RegularGrid.local_average` (corner ``+`` pattern, ``d^2`` as a sum
    of squares, ``peak exp(-d^2 / sigma^2)`` inside ``R``, the mean over the samples).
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
    # corners of the window cells (x0 = ix * sx, as RegularGrid.bounds)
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
    return Rows(ix0, iy0, cells, g.mean(dim=-1))
