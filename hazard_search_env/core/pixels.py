"""Regular pixel grids and the spreading of cell occupancies over pixels (pure geometry).

A pixel of a belief raster holds the expected number of targets (hazards) in it: each cell's
occupancy ``phi(j in X)`` (``psi(k in H)``) is spread uniformly over the cell's area, so a pixel
gets ``sum_j phi(j in X) |cell_j ∩ pixel| / |cell_j|``.  Beliefs draw their rasters on these
grids; the env's observation layout (``env/observation.py``) places them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

__all__ = ["GLOBAL_SHAPE", "PixelGrid", "Spreader", "ego_pixels", "pixel_bounds",
           "spread_over_pixels"]

#: Coarse global pixels of every observation, whatever the world and the grids (8 x 8: the
#: paper scenario's hazard grid), so one trained policy runs in every scenario.
GLOBAL_SHAPE = (8, 8)


def ego_pixels(sensor_radius: float, resolution: float = 1.0) -> int:
    """Pixels along each side of the egocentric rasters over ``+-R``."""
    return int(np.ceil(2 * sensor_radius / resolution - 1e-9))


@dataclass(frozen=True)
class PixelGrid:
    """A regular ``nx x ny`` pixel grid from ``origin`` with pixel sides ``size``.

    Pixels are flattened in ``[ix, iy]`` (C) order, as :func:`pixel_bounds` orders them.
    """

    origin: tuple[float, float]
    size: tuple[float, float]
    shape: tuple[int, int]

    @cached_property
    def edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Pixel column edges ``x0, x1 (nx,)`` and row edges ``y0, y1 (ny,)``."""
        x0 = self.origin[0] + np.arange(self.shape[0]) * self.size[0]
        y0 = self.origin[1] + np.arange(self.shape[1]) * self.size[1]
        edges = (x0, x0 + self.size[0], y0, y0 + self.size[1])
        for e in edges:
            e.flags.writeable = False
        return edges

    def bounds(self) -> np.ndarray:
        """``(nx * ny, 4)`` pixel bounds, equal to :func:`pixel_bounds` of the same grid."""
        return pixel_bounds(np.asarray(self.origin), self.size, self.shape)

    def centres_outside(self, width: float, height: float) -> np.ndarray:
        """``(nx * ny,)`` bool: pixel centre outside ``[0, width] x [0, height]``."""
        x0, x1, y0, y1 = self.edges
        cx = 0.5 * (x0 + x1)
        cy = 0.5 * (y0 + y1)
        out_x = (cx < 0) | (cx > width)
        out_y = (cy < 0) | (cy > height)
        return (out_x[:, None] | out_y[None, :]).ravel()

    def spread(self, leaf_bounds: np.ndarray, occupancy: np.ndarray) -> np.ndarray:
        """:func:`spread_over_pixels` on this grid, through the separable overlaps (equal up to
        rounding: the sums run in a different order).

        The overlap of pixel ``(ix, iy)`` with leaf ``j`` is ``ox[ix, j] oy[iy, j]``, the
        overlaps of its column and its row, so the raster is the ``(nx, ny)`` matrix product
        ``(ox * w) @ oy.T`` with ``w_j = occ_j / |leaf_j|``: no ``(nx * ny, m)`` matrix.
        """
        return self.spread_many([leaf_bounds], [occupancy])[0]

    def spread_many(self, bounds: list[np.ndarray], occupancies: list[np.ndarray]
                    ) -> list[np.ndarray]:
        """:meth:`spread` of several leaf sets (e.g. the target and hazard grids) at once."""
        lb = np.concatenate(bounds) if len(bounds) > 1 else bounds[0]
        ox, oy = self._overlaps(lb)
        area = (lb[:, 2] - lb[:, 0]) * (lb[:, 3] - lb[:, 1])
        w = np.concatenate(occupancies) if len(occupancies) > 1 else np.asarray(occupancies[0])
        w = w / area
        out = []
        lo = 0
        for b in bounds:
            hi = lo + b.shape[0]
            out.append(((ox[:, lo:hi] * w[lo:hi]) @ oy[:, lo:hi].T).ravel())
            lo = hi
        return out

    def _overlaps(self, lb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Column overlaps ``(nx, m)`` and row overlaps ``(ny, m)`` with the leaves ``lb``."""
        x0, x1, y0, y1 = self.edges
        ox = np.clip(np.minimum(x1[:, None], lb[None, :, 2])
                     - np.maximum(x0[:, None], lb[None, :, 0]), 0.0, None)
        oy = np.clip(np.minimum(y1[:, None], lb[None, :, 3])
                     - np.maximum(y0[:, None], lb[None, :, 1]), 0.0, None)
        return ox, oy

    def spreader(self, leaf_bounds: np.ndarray) -> Spreader:
        """The linear map of :func:`spread_over_pixels` for these leaves, as a matrix, to
        reuse while the leaves stay put (bit for bit the general raster)."""
        lb = leaf_bounds
        ox, oy = self._overlaps(lb)
        overlap = (ox[:, None, :] * oy[None, :, :]).reshape(-1, lb.shape[0])
        area = (lb[:, 2] - lb[:, 0]) * (lb[:, 3] - lb[:, 1])
        for a in (overlap, area):
            a.flags.writeable = False
        return Spreader(overlap, area)


@dataclass(frozen=True, eq=False)
class Spreader:
    """``occupancy -> overlap @ (occupancy / area)``: leaf occupancies to expected counts per
    pixel, with ``overlap[p, j] = |pixel_p ∩ leaf_j|`` and ``area[j] = |leaf_j|``."""

    overlap: np.ndarray
    area: np.ndarray

    def __call__(self, occupancy: np.ndarray) -> np.ndarray:
        return self.overlap @ (np.asarray(occupancy) / self.area)


def pixel_bounds(origin: np.ndarray, size, shape: tuple[int, int]) -> np.ndarray:
    """Bounds ``(nx * ny, 4)`` of a pixel grid from ``origin`` with pixel ``size`` (scalar or
    pair), flattened in ``[ix, iy]`` (C) order."""
    sx, sy = (size, size) if np.isscalar(size) else size
    ix, iy = np.meshgrid(np.arange(shape[0]), np.arange(shape[1]), indexing="ij")
    x0 = origin[0] + ix.ravel() * sx
    y0 = origin[1] + iy.ravel() * sy
    return np.column_stack([x0, y0, x0 + sx, y0 + sy])


def spread_over_pixels(leaf_bounds: np.ndarray, occupancy: np.ndarray,
                       pixels: np.ndarray) -> np.ndarray:
    """Expected count per pixel: ``sum_j occ_j |leaf_j ∩ pixel| / |leaf_j|``, ``(n_pixels,)``."""
    lb = leaf_bounds
    ox = np.clip(np.minimum(pixels[:, None, 2], lb[None, :, 2])
                 - np.maximum(pixels[:, None, 0], lb[None, :, 0]), 0.0, None)
    oy = np.clip(np.minimum(pixels[:, None, 3], lb[None, :, 3])
                 - np.maximum(pixels[:, None, 1], lb[None, :, 1]), 0.0, None)
    area = (lb[:, 2] - lb[:, 0]) * (lb[:, 3] - lb[:, 1])
    return (ox * oy) @ (np.asarray(occupancy) / area)
