"""The observation rasters of every robot of every environment, in the single env's layout
(:class:`~hazard_search_env.observation.ObservationLayout`).

A pixel of a belief raster holds the expected number of targets (hazards) in it: each cell's
occupancy spread uniformly over the cell (``_spread_regular`` of :mod:`.factored`: the column
and row overlaps of the pixels with the cells, ``ox @ (occ / area) @ oy.T``).

**Kept global rasters** (:class:`GlobalRaster`, the grids updated in rounds).  A global raster
pixel is the sum of the occupancies of its block of whole cells (:func:`spread_global`).
Recomputing every robot's rasters each step reads every belief (432 MB per step for ``large``
at 256 environments, out of every cache), and so does recomputing the pixels the step's windows
overlap (a scattered gather, bound by memory latency: slower still).  A step changes a node's
belief only at the entries its updates write (Alg. 1's deliveries: the exact update of no-event
readings, the group update for events, a failure notice on the hazard grid), where the old and
new values are at hand: :class:`GlobalRaster` adds those differences to the pixels (float64, in
the updates' order: an environment's rasters depend on its own history only), and recomputes
an environment's rasters at its reset.  The sums then differ from a recomputation by rounding
(a few 1e-15 over an episode, tested to 1e-13; far inside the observations' float32 rounding).
"""

from __future__ import annotations

import torch

from hazard_search_env.vector.spec import GridSpec, VecSpec

__all__ = ["GlobalRaster", "block_shape", "observe", "spread", "spread_global"]


def _overlaps(e0: torch.Tensor, e1: torch.Tensor, side: float, n: int, k: int):
    """First cell ``(...)``, overlaps ``(..., P, k)`` of the pixel edges ``e0, e1 (..., P)``
    with ``k`` cells from the first one (:func:`.factored._axis_overlaps`; cells past the grid
    get 0)."""
    lo = torch.clamp(torch.floor(e0.min(dim=-1).values / side), min=0).to(torch.int64)
    lo = torch.clamp(lo, max=max(n - k, 0))
    idx = lo[..., None] + torch.arange(k, device=e0.device)
    c0 = idx.to(e0.dtype) * side
    ov = torch.clamp(torch.minimum(e1[..., :, None], (c0 + side)[..., None, :])
                     - torch.maximum(e0[..., :, None], c0[..., None, :]), min=0.0)
    ov = torch.where((idx < n)[..., None, :], ov, torch.zeros_like(ov))
    return lo, ov


def spread(grid: GridSpec, occ: torch.Tensor, ex0, ex1, ey0, ey1, kx: int, ky: int
           ) -> torch.Tensor:
    """Expected count per pixel from occupancies ``occ (B, N, m)`` on ``grid`` for pixel
    edges ``(B, N, P)`` per axis: ``(B, N, Px * Py)``."""
    B, N, _ = occ.shape
    nx, ny = grid.shape
    lox, ox = _overlaps(ex0, ex1, grid.cell[0], nx, kx)
    loy, oy = _overlaps(ey0, ey1, grid.cell[1], ny, ky)
    ix = torch.clamp(lox[..., None] + torch.arange(kx, device=occ.device), max=nx - 1)
    iy = torch.clamp(loy[..., None] + torch.arange(ky, device=occ.device), max=ny - 1)
    flat = (ix[..., :, None] * ny + iy[..., None, :]).reshape(B, N, kx * ky)
    w = torch.gather(occ, 2, flat).reshape(B, N, kx, ky) / grid.area
    return torch.matmul(torch.matmul(ox, w), oy.transpose(-1, -2)).reshape(B, N, -1)


def _blocks(ov: torch.Tensor, side: float) -> int:
    """``b`` if the overlaps ``ov (P, n)`` of ``P`` pixels with ``n`` cells are whole cells in
    consecutive blocks of ``b`` (pixel ``p`` covers cells ``p b .. p b + b - 1`` exactly), else
    0."""
    P, n = ov.shape
    if n % P:
        return 0
    b = n // P
    want = torch.zeros_like(ov)
    for p in range(P):
        want[p, p * b:(p + 1) * b] = side
    return b if torch.equal(ov, want) else 0


def spread_global(grid: GridSpec, occ: torch.Tensor, ex0, ex1, ey0, ey1,
                  n: int | None = None) -> torch.Tensor:
    """:func:`spread` for pixel edges shared by every node, ``(P,)`` per axis, covering the
    whole grid (the global rasters): the overlaps are computed once and the cells need no
    gather (all of them, in order).  ``occ (B, M, m)`` contiguous; the rasters of its first
    ``n`` nodes (all if ``None``), ``(B, n, Px * Py)``.

    Where every pixel is a block of whole cells (the presets: 8 x 8 pixels over 16 x 16 or
    80 x 80 cells) a pixel's count is the sum of its cells' occupancies (overlap = area):
    the ``by`` cells of each row block summed on the nodes' own slice of ``occ`` (one read of
    their beliefs, no copy), then the ``bx`` rows of a block added on that ``1 / by``
    smaller result; otherwise two matrix products with the overlaps (``1 / area`` folded
    in)."""
    B, M, _ = occ.shape
    n = M if n is None else n
    nx, ny = grid.shape
    _, ox = _overlaps(ex0[None], ex1[None], grid.cell[0], nx, nx)  # (1, Px, nx)
    _, oy = _overlaps(ey0[None], ey1[None], grid.cell[1], ny, ny)
    ox, oy = ox[0], oy[0]
    bx, by = _blocks(ox, grid.cell[0]), _blocks(oy, grid.cell[1])
    if bx and by:
        px, py = nx // bx, ny // by
        t = occ.view(B, M, nx * py, by)[:, :n].sum(-1).view(B * n * px, bx, py)
        acc = t[:, 0]
        for k in range(1, bx):
            acc = acc + t[:, k]
        return acc.reshape(B, n, px * py)
    occ = occ[:, :n].reshape(B * n * nx, ny)
    t = torch.matmul(occ, oy.transpose(0, 1))  # (B n nx, Py)
    return torch.matmul(ox / grid.area, t.reshape(B * n, nx, -1)).reshape(B, n, -1)


def observe(spec: VecSpec, P: torch.Tensor, R: torch.Tensor, q: torch.Tensor, t: torch.Tensor,
            birth: torch.Tensor, out_dtype: torch.dtype = torch.float32,
            global_rasters: tuple = (None, None)) -> torch.Tensor:
    """Observations ``(B, N, size)`` of robots at ``q (B, N, 2)`` with beliefs ``P (B, N, m_t)``
    and ``R (B, N, m_h)`` (or ``(B, M > N, m)`` with the robots first, e.g. the env's ``P``
    with the base station last: no copy of the robots' slice), clipped to ``[0, max_targets +
    n_robots + 1]`` like the single env's (computed in the spec's dtype, returned in
    ``out_dtype``).  ``global_rasters``: the target and hazard global rasters ``(B, M, gx *
    gy)`` where kept up to date (:class:`GlobalRaster`), ``None`` to compute them."""
    c = spec.config
    lay = spec.layout
    B, N, _ = q.shape
    dev, dt = q.device, q.dtype
    P_ = lay.ego_pixels
    ar = torch.arange(P_, device=dev, dtype=dt) * lay.resolution
    x0 = (q[..., 0] - lay.ego_extent)[..., None] + ar
    y0 = (q[..., 1] - lay.ego_extent)[..., None] + ar
    x1, y1 = x0 + lay.resolution, y0 + lay.resolution
    names = ("ego_targets", "ego_hazards", "ego_outside", "ego_robots", "global_targets",
             "global_hazards", "state")
    covered = sum(len(range(lay.size)[lay[k].slice]) for k in names) == lay.size
    # every entry is written below when these channels tile the layout
    out = (torch.empty if covered else torch.zeros)((B, N, lay.size), dtype=dt, device=dev)
    P_all, R_all = P.contiguous(), R.contiguous()
    P, R = P[:, :N], R[:, :N]
    kx, ky = spec.ego_cells(spec.target)
    out[..., lay["ego_targets"].slice] = spread(spec.target, P, x0, x1, y0, y1, kx, ky)
    kx, ky = spec.ego_cells(spec.hazard)
    out[..., lay["ego_hazards"].slice] = spread(spec.hazard, R, x0, x1, y0, y1, kx, ky)
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    ox = (cx < 0) | (cx > c.width)
    oy = (cy < 0) | (cy > c.height)
    out[..., lay["ego_outside"].slice] = (ox[..., :, None] | oy[..., None, :]).reshape(
        B, N, -1).to(dt)
    # other robots known within R_c, counted per egocentric pixel
    diff = q[:, None, :, :] - q[:, :, None, :]  # (B, i, k, 2): q_k - q_i
    known = torch.linalg.vector_norm(diff, dim=-1) <= c.comm_radius
    known &= ~torch.eye(N, dtype=torch.bool, device=dev)
    ij = torch.floor((diff + lay.ego_extent) / lay.resolution).to(torch.int64)
    ok = known & ((ij >= 0) & (ij < P_)).all(dim=-1)
    pix = torch.where(ok, ij[..., 0] * P_ + ij[..., 1], torch.zeros_like(ij[..., 0]))
    rob = torch.zeros((B, N, P_ * P_), dtype=dt, device=dev)
    rob.scatter_add_(2, pix, ok.to(dt))
    out[..., lay["ego_robots"].slice] = rob
    gx, gy = spec.global_shape
    sx, sy = c.width / gx, c.height / gy
    gx0 = torch.arange(gx, device=dev, dtype=dt) * sx
    gy0 = torch.arange(gy, device=dev, dtype=dt) * sy
    for name, grid, occ, kept in (("global_targets", spec.target, P_all, global_rasters[0]),
                                  ("global_hazards", spec.hazard, R_all, global_rasters[1])):
        out[..., lay[name].slice] = (kept[:, :N] if kept is not None else
                                     spread_global(grid, occ, gx0, gx0 + sx, gy0, gy0 + sy, N))
    st = out[..., lay["state"].slice]
    st[..., 0] = q[..., 0] / c.width
    st[..., 1] = q[..., 1] / c.height
    tt = t.to(dt)[:, None]
    st[..., 2] = tt.expand(B, N) / c.max_cycles
    st[..., 3] = (tt - birth.to(dt)) / c.max_cycles
    res = out.to(out_dtype)
    return torch.clamp(res, 0.0, spec.obs_high)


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
