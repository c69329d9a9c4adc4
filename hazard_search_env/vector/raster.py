"""Global belief rasters kept up to date by the changes of the beliefs (the large grids).

A global raster pixel is the sum of the occupancies of its block of whole cells
(:func:`.observe.spread_global`).  Recomputing every robot's rasters each step reads every
belief (432 MB per step for ``large`` at 256 environments, out of every cache), and so does
recomputing the pixels the step's windows overlap (a scattered gather, bound by memory
latency: slower still).  A step changes a node's belief only at the entries its updates write
(Alg. 1's deliveries: eq. 10 for no-event readings, the group update for events, a failure
notice on the hazard grid), where the old and new values are at hand: :class:`GlobalRaster`
adds those differences to the pixels (float64, in the updates' order: an environment's rasters
depend on its own history only), and recomputes an environment's rasters at its reset.  The
sums then differ from a recomputation by rounding (below 1e-15 per pixel over an episode of
the presets, far inside the observations' float32 rounding).
"""

from __future__ import annotations

import torch

from hazard_search_env.vector.spec import GridSpec

__all__ = ["GlobalRaster", "block_shape"]


def block_shape(grid: GridSpec, pixels: tuple[int, int]) -> tuple[int, int] | None:
    """``(bx, by)`` cells per pixel if the ``pixels`` raster tiles ``grid`` with whole cells,
    else ``None`` (the global rasters' overlaps are then not block sums)."""
    (nx, ny), (gx, gy) = grid.shape, pixels
    if nx % gx or ny % gy:
        return None
    return nx // gx, ny // gy


class GlobalRaster:
    """Every node's global raster of one grid, ``value (E, M, gx * gy)`` float64, kept equal
    (to rounding) to the block sums of the beliefs.

    Parameters
    ----------
    grid : GridSpec
        The beliefs' grid (``block_shape`` must not be ``None``).
    pixels : (gx, gy)
        The raster's shape (:data:`.observation.GLOBAL_SHAPE`).
    num_envs, n_nodes : int
    device
        The beliefs'.
    """

    def __init__(self, grid: GridSpec, pixels: tuple[int, int], num_envs: int, n_nodes: int,
                 device: torch.device) -> None:
        blocks = block_shape(grid, pixels)
        if blocks is None:
            raise ValueError(f"a {pixels} raster does not tile the {grid.shape} grid")
        self.grid, self.pixels, self.blocks = grid, pixels, blocks
        gx, gy = pixels
        self.value = torch.zeros((num_envs, n_nodes, gx * gy), dtype=torch.float64,
                                 device=device)
        nx, ny = grid.shape
        cell = torch.arange(nx * ny, device=device)
        ix = torch.div(cell, ny, rounding_mode="floor")
        iy = cell - ix * ny
        #: the pixel of each cell
        self.pixel = (torch.div(ix, blocks[0], rounding_mode="floor") * gy
                      + torch.div(iy, blocks[1], rounding_mode="floor"))

    def full(self, belief: torch.Tensor, envs: torch.Tensor | None = None) -> None:
        """Recompute the rasters of ``envs`` (all if ``None``) from ``belief (E, M, m)``."""
        bx, by = self.blocks
        nx, ny = self.grid.shape
        gx, gy = self.pixels
        occ = (belief if envs is None else belief[envs]).to(torch.float64)
        B, M, _ = occ.shape
        t = occ.reshape(B, M, nx * gy, by).sum(-1).view(B * M * gx, bx, gy)
        acc = t[:, 0]
        for k in range(1, bx):
            acc = acc + t[:, k]
        if envs is None:
            self.value.copy_(acc.view(B, M, gx * gy))
        else:
            self.value[envs] = acc.view(B, M, gx * gy)

    def add(self, flat: torch.Tensor, delta: torch.Tensor) -> None:
        """Add ``delta (K,)`` at the flat belief entries ``flat (K,)`` (``node * m + cell``,
        each written once by the update that calls this)."""
        m = self.grid.n_cells
        node = torch.div(flat, m, rounding_mode="floor")
        npix = self.pixels[0] * self.pixels[1]
        self.value.view(-1).index_add_(0, node * npix + self.pixel[flat - node * m],
                                       delta.to(torch.float64))

    def copy_nodes(self, env: torch.Tensor, dst: torch.Tensor, src: int) -> None:
        """Nodes ``dst`` of environments ``env`` take node ``src``'s rasters (a replaced
        robot starts from a copy of the base station's belief)."""
        if env.numel():
            self.value[env, dst] = self.value[env, src]
