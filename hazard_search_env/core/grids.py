"""Fixed regular grids and their local cell averages (eqs. 7-8) for the factored belief.

A :class:`RegularGrid` tiles ``[0, W] x [0, H]`` with ``nx x ny`` equal cells, labelled in
``[ix, iy]`` (C) order: label ``ix * ny + iy``.  Every cell holds the same centred lattice of
sample points (the lattice of :func:`~hazard_search_env.models.lattice_samples` for one cell),
so the cell average of a point model truncated at radius ``R`` around ``q`` only involves the
window of cells within ``R`` of ``q``: :meth:`RegularGrid.local_average` evaluates that window,
a fixed ``wx x wy`` block whatever the grid's size, which keeps a robot's model rows linear in
the cells it can see and independent of the world's size.

Cells of the window that lie outside the world are marked with label ``-1`` and value 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from hazard_search_env.core.models import TruncatedGaussian, lattice_samples

__all__ = ["RegularGrid", "LocalRows", "window_shape"]


def window_shape(cell_size: tuple[float, float], radius: float) -> tuple[int, int]:
    """``(wx, wy)``: the fixed block of cells of sides ``cell_size`` that holds every point
    within ``radius`` of any centre, ``floor(2 R / s) + 2`` cells along each axis."""
    sx, sy = cell_size
    return math.floor(2 * radius / sx) + 2, math.floor(2 * radius / sy) + 2


@dataclass(frozen=True)
class LocalRows:
    """Model rows of ``n`` robots on their windows of a grid.

    Attributes
    ----------
    cells : ndarray of int, shape (n, w)
        The window's cell labels per robot, ``-1`` outside the world.
    values : ndarray, shape (n, w)
        Cell averages (eq. 7 or 8) on those cells (0 on ``-1`` entries).
    gradients : ndarray, shape (n, w, 2) or None
        Their gradients with respect to the robot's position.
    """

    cells: np.ndarray
    values: np.ndarray
    gradients: np.ndarray | None

    def dense(self, n_cells: int) -> np.ndarray:
        """The rows as a dense ``(n, n_cells)`` array."""
        n = self.cells.shape[0]
        out = np.zeros((n, n_cells))
        ok = self.cells >= 0  # a window lists each cell once
        rows = np.broadcast_to(np.arange(n)[:, None], self.cells.shape)
        out[rows[ok], self.cells[ok]] = self.values[ok]
        return out

    def dense_gradients(self, n_cells: int) -> np.ndarray:
        """The gradients as a dense ``(n, n_cells, 2)`` array."""
        if self.gradients is None:
            raise ValueError("these rows were computed without gradients")
        n = self.cells.shape[0]
        out = np.zeros((n, n_cells, 2))
        ok = self.cells >= 0
        rows = np.broadcast_to(np.arange(n)[:, None], self.cells.shape)
        out[rows[ok], self.cells[ok]] = self.gradients[ok]
        return out


class RegularGrid:
    """``nx x ny`` equal cells over ``[0, width] x [0, height]`` with a shared sample lattice.

    Parameters
    ----------
    width, height : float
        World size in metres.
    shape : (int, int)
        Number of cells along x and y.
    sample_spacing : float
        Largest lattice spacing of the sample points in a cell (eqs. 7-8).
    """

    def __init__(self, width: float, height: float, shape: tuple[int, int],
                 sample_spacing: float) -> None:
        self.width = float(width)
        self.height = float(height)
        self.shape = (int(shape[0]), int(shape[1]))
        self.sample_spacing = float(sample_spacing)
        self.cell_size = (self.width / self.shape[0], self.height / self.shape[1])
        sx, sy = self.cell_size
        pattern = lattice_samples(np.array([[0.0, 0.0, sx, sy]]), self.sample_spacing).points
        pattern.flags.writeable = False
        self.pattern = pattern  # (S, 2) sample offsets from a cell's lower-left corner
        self._windows: dict[float, tuple[int, int]] = {}

    @classmethod
    def with_side(cls, width: float, height: float, side: float,
                  sample_spacing: float) -> RegularGrid:
        """The grid whose cells have side at most ``side``: ``ceil(W / side)`` cells along x."""
        nx = max(1, math.ceil(width / side - 1e-9))
        ny = max(1, math.ceil(height / side - 1e-9))
        return cls(width, height, (nx, ny), sample_spacing)

    @property
    def n_cells(self) -> int:
        """Number of cells ``nx * ny``."""
        return self.shape[0] * self.shape[1]

    @property
    def key(self) -> tuple:
        """A hashable key: equal keys, equal cells and sample points."""
        return ("regular", self.width, self.height, self.shape, self.sample_spacing)

    @cached_property
    def bounds(self) -> np.ndarray:
        """``(m, 4)`` cell bounds ``[x0, y0, x1, y1]`` in label order (read-only)."""
        ix, iy = np.meshgrid(np.arange(self.shape[0]), np.arange(self.shape[1]), indexing="ij")
        sx, sy = self.cell_size
        x0 = ix.ravel() * sx
        y0 = iy.ravel() * sy
        b = np.column_stack([x0, y0, x0 + sx, y0 + sy])
        b.flags.writeable = False
        return b

    @cached_property
    def centers(self) -> np.ndarray:
        """``(m, 2)`` cell centres (read-only)."""
        b = self.bounds
        c = 0.5 * (b[:, :2] + b[:, 2:])
        c.flags.writeable = False
        return c

    @cached_property
    def area(self) -> float:
        """The area of one cell."""
        return self.cell_size[0] * self.cell_size[1]

    def locate(self, points) -> np.ndarray:
        """The label of the cell holding each point ``(P, 2)`` (points on the world's edge go
        to the last cell); ``-1`` outside the world."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        ix = np.floor(p[:, 0] / self.cell_size[0]).astype(np.intp)
        iy = np.floor(p[:, 1] / self.cell_size[1]).astype(np.intp)
        ix = np.where(p[:, 0] == self.width, self.shape[0] - 1, ix)
        iy = np.where(p[:, 1] == self.height, self.shape[1] - 1, iy)
        inside = (ix >= 0) & (ix < self.shape[0]) & (iy >= 0) & (iy < self.shape[1])
        return np.where(inside, ix * self.shape[1] + iy, -1)

    def _window_shape(self, radius: float) -> tuple[int, int]:
        w = self._windows.get(radius)
        if w is None:
            w = window_shape(self.cell_size, radius)
            self._windows[radius] = w
        return w

    def window(self, q: np.ndarray, radius: float) -> np.ndarray:
        """``(n, wx * wy)`` labels of the cells that can hold a point within ``radius`` of each
        ``q_i`` (a fixed-size block, ``-1`` where it leaves the world)."""
        q = np.asarray(q, dtype=np.float64).reshape(-1, 2)
        wx, wy = self._window_shape(radius)
        sx, sy = self.cell_size
        ix0 = np.floor((q[:, 0] - radius) / sx).astype(np.intp)
        iy0 = np.floor((q[:, 1] - radius) / sy).astype(np.intp)
        ix = ix0[:, None] + np.arange(wx)[None, :]  # (n, wx)
        iy = iy0[:, None] + np.arange(wy)[None, :]
        ok = (((ix >= 0) & (ix < self.shape[0]))[:, :, None]
              & ((iy >= 0) & (iy < self.shape[1]))[:, None, :])
        labels = ix[:, :, None] * self.shape[1] + iy[:, None, :]
        return np.where(ok, labels, -1).reshape(len(q), wx * wy)

    def local_average(self, model: TruncatedGaussian, q, gradient: bool = False) -> LocalRows:
        """Cell averages of ``model`` around each robot (eqs. 7-8) on its window.

        ``values[i, w] = mean_s g(q_i, e_s)`` over the sample points ``e_s`` of window cell
        ``w``; cells beyond the model's radius get exactly 0, as in the dense average.
        """
        q = np.asarray(q, dtype=np.float64).reshape(-1, 2)
        cells = self.window(q, model.radius)
        ok = cells >= 0
        safe = np.where(ok, cells, 0)
        corner = self.bounds[safe, :2]  # (n, w, 2)
        pts = corner[:, :, None, :] + self.pattern[None, None, :, :]  # (n, w, S, 2)
        diff = q[:, None, None, :] - pts
        d2 = np.einsum("nwsc,nwsc->nws", diff, diff)
        g = np.where(ok[:, :, None], model.of_sq_dist(d2), 0.0)
        values = g.mean(axis=2)
        grads = None
        if gradient:
            grads = model.gradient_of(g, diff).mean(axis=2)
        return LocalRows(cells, values, grads)
