"""Sensor and failure models (Sec. II-D and VI) and their cell averages (eqs. 7-8).

The point models are truncated Gaussians

.. math::

    g(q, x) = (1 - p)\\, \\exp(-\\lVert q - x \\rVert^2 / \\sigma^2) \\quad
    \\text{for } \\lVert q - x \\rVert \\le R, \\qquad 0 \\text{ otherwise},

with ``sigma`` as printed in the paper (not :math:`2\\sigma^2`).  For the target sensor ``g_s``,
``p = p_fn`` (the probability of a missed detection at zero range).  For the failure model ``g_h``
the paper writes ``p_s = 0.1``; we read it the same way, so the peak probability of failure next
to a hazard is ``1 - p_s = 0.9``.  (The paper does not define ``p_s``; this reading is ours.)

Cell averages (eqs. 7 and 8) average a point model over a lattice of sample points in each cell:
``mu[i, j] = mean_k g_s(q_i, e_jk)`` and ``alpha[i, k] = mean_l g_h(q_i, e_kl)``.  Their gradients
with respect to ``q_i`` are the almost-everywhere gradients: the jump of ``g`` at ``d = R`` is
ignored, so the gradient is that of the smooth Gaussian restricted to the sample points inside
the disk.

References
----------
P. Dames, M. Schwager, V. Kumar, D. Rus, "A Decentralized Control Policy for Adaptive Information
Gathering in Hazardous Environments", IEEE CDC 2012, eqs. (7), (8) and Sec. VI.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from hazard_search_env.core._validation import as_float_array, check_scalar

__all__ = [
    "TruncatedGaussian",
    "CellSamples",
    "lattice_samples",
    "cell_average",
    "cell_average_and_gradient",
    "footprint_mask",
]


@dataclass(frozen=True)
class TruncatedGaussian:
    """Point model ``g(q, x) = (1 - p) exp(-|q - x|^2 / sigma^2)`` for ``|q - x| <= radius``.

    Parameters
    ----------
    p : float
        Complement of the peak value, in ``[0, 1]``: ``p_fn`` for the target sensor (Sec. VI),
        ``p_s`` for the failure model (peak failure probability ``1 - p_s``; our reading).
    sigma : float
        Length scale in metres, ``> 0``, used as ``exp(-d^2 / sigma^2)``.
    radius : float
        Cut-off range ``R`` in metres, ``> 0``; ``g = 0`` beyond it.
    """

    p: float
    sigma: float
    radius: float

    def __post_init__(self) -> None:
        check_scalar("p", self.p, low=0.0, high=1.0)
        check_scalar("sigma", self.sigma, low=0.0, low_open=True)
        check_scalar("radius", self.radius, low=0.0, low_open=True)

    @property
    def peak(self) -> float:
        """The value ``1 - p`` at zero range."""
        return 1.0 - self.p

    def __call__(self, q, x) -> np.ndarray:
        """Evaluate ``g(q_i, x_k)`` for robots ``q (n, 2)`` and points ``x (P, 2)``: ``(n, P)``."""
        q = as_float_array("q", q, ndim=2, last=2)
        x = as_float_array("x", x, ndim=2, last=2)
        return self._value(q, x)

    def _value(self, q: np.ndarray, x: np.ndarray) -> np.ndarray:
        """:meth:`__call__` on checked float arrays."""
        return self.of_sq_dist(_sq_dist(q, x))

    def of_sq_dist(self, d2: np.ndarray) -> np.ndarray:
        """The model at squared ranges ``d2`` (any shape): ``(1 - p) exp(-d2 / sigma^2)``
        within the radius, exactly 0 beyond (eq. 1); the one place the point model is written."""
        return np.where(d2 <= self.radius**2, self.peak * np.exp(-d2 / self.sigma**2), 0.0)

    def gradient_of(self, g: np.ndarray, diff: np.ndarray) -> np.ndarray:
        """``d g / d q = -2 / sigma^2 g (q - x)`` from values ``g (...)`` and offsets
        ``diff = q - x (..., 2)`` (a.e.: the cut at the radius has measure zero)."""
        return (-2.0 / self.sigma**2) * g[..., None] * diff

    def value_and_gradient(self, q, x) -> tuple[np.ndarray, np.ndarray]:
        """Return ``g (n, P)`` and its a.e. gradient with respect to ``q``, ``(n, P, 2)``."""
        q = as_float_array("q", q, ndim=2, last=2)
        x = as_float_array("x", x, ndim=2, last=2)
        diff = q[:, None, :] - x[None, :, :]
        d2 = np.einsum("npc,npc->np", diff, diff)
        g = self.of_sq_dist(d2)
        return g, self.gradient_of(g, diff)


def _sq_dist(q: np.ndarray, x: np.ndarray) -> np.ndarray:
    diff = q[:, None, :] - x[None, :, :]
    return np.einsum("npc,npc->np", diff, diff)


@dataclass(frozen=True, eq=False)
class CellSamples:
    """Sample points of a set of cells, grouped contiguously by cell.

    Attributes
    ----------
    points : ndarray, shape (P, 2)
        Sample point coordinates; the points of cell ``j`` are ``points[offsets[j]:offsets[j+1]]``.
    offsets : ndarray, shape (m + 1,)
        Start of each cell's block, with ``offsets[-1] == P``; every cell has at least one point.
    """

    points: np.ndarray
    offsets: np.ndarray

    def __post_init__(self) -> None:
        if self.points.ndim != 2 or self.points.shape[1] != 2:
            raise ValueError(f"points must have shape (P, 2), got {self.points.shape}")
        if not np.all(np.isfinite(self.points)):
            raise ValueError("points must be finite (no NaN or inf)")
        if self.offsets[0] != 0 or self.offsets[-1] != len(self.points):
            raise ValueError("offsets must start at 0 and end at the number of points")
        if np.any(np.diff(self.offsets) <= 0):
            raise ValueError("every cell needs at least one sample point")

    @property
    def n_cells(self) -> int:
        """Number of cells ``m``."""
        return len(self.offsets) - 1

    @cached_property
    def counts(self) -> np.ndarray:
        """Number of sample points per cell, ``(m,)`` (cached, read-only)."""
        return _readonly(np.diff(self.offsets))

    @cached_property
    def cell_of_point(self) -> np.ndarray:
        """The cell of each sample point, ``(P,)``."""
        return _readonly(np.repeat(np.arange(self.n_cells), self.counts))

    @cached_property
    def boxes(self) -> np.ndarray:
        """Bounding box ``[x0, y0, x1, y1]`` of each cell's sample points, ``(m, 4)``."""
        starts = self.offsets[:-1]
        lo = np.minimum.reduceat(self.points, starts, axis=0)
        hi = np.maximum.reduceat(self.points, starts, axis=0)
        return _readonly(np.hstack([lo, hi]))

    def near(self, q: np.ndarray, radius: float) -> np.ndarray:
        """Cells with a sample point possibly within ``radius`` of some row of ``q (n, 2)``.

        A superset of the cells where a model of that cut-off radius is nonzero: the test is on
        the distance to each cell's bounding box, with a relative margin of 1e-9 against
        rounding.
        """
        b = self.boxes
        dx = np.maximum(np.maximum(b[None, :, 0] - q[:, None, 0], q[:, None, 0] - b[None, :, 2]),
                        0.0)
        dy = np.maximum(np.maximum(b[None, :, 1] - q[:, None, 1], q[:, None, 1] - b[None, :, 3]),
                        0.0)
        return np.any(dx * dx + dy * dy <= (radius * (1.0 + 1e-9)) ** 2, axis=0)


def lattice_samples(bounds, spacing: float) -> CellSamples:
    """Centred square lattices in axis-aligned cells, spacing at most ``spacing``.

    Parameters
    ----------
    bounds : array_like, shape (m, 4)
        Cells as ``[x0, y0, x1, y1]`` with ``x1 > x0`` and ``y1 > y0``.
    spacing : float
        Largest allowed lattice spacing in metres, ``> 0``.  A cell of side ``s`` gets
        ``ceil(s / spacing)`` points per side at the centres of an even subdivision.
    """
    b = as_float_array("bounds", bounds, ndim=2, last=4)
    spacing = check_scalar("spacing", spacing, low=0.0, low_open=True)
    if np.any(b[:, 2] <= b[:, 0]) or np.any(b[:, 3] <= b[:, 1]):
        raise ValueError("bounds must satisfy x1 > x0 and y1 > y0 for every cell")
    blocks = []
    for x0, y0, x1, y1 in b:
        nx = max(1, int(np.ceil((x1 - x0) / spacing - 1e-9)))
        ny = max(1, int(np.ceil((y1 - y0) / spacing - 1e-9)))
        xs = x0 + (np.arange(nx) + 0.5) * (x1 - x0) / nx
        ys = y0 + (np.arange(ny) + 0.5) * (y1 - y0) / ny
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        blocks.append(np.column_stack([gx.ravel(), gy.ravel()]))
    counts = np.array([len(p) for p in blocks], dtype=np.intp)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.intp)
    points = np.concatenate(blocks) if blocks else np.zeros((0, 2))
    return CellSamples(points=points, offsets=offsets)


def cell_average(model: TruncatedGaussian, q, samples: CellSamples) -> np.ndarray:
    """Cell-averaged probabilities ``(n, m)``: ``mu`` (eq. 8) or ``alpha`` (eq. 7).

    ``out[i, j] = (1 / m_j) sum_k g(q_i, e_jk)`` over the sample points ``e_jk`` of cell ``j``.
    Only the cells within the model's radius of some ``q_i`` are evaluated (the others are
    exactly 0); their values are bit-identical to evaluating every cell.
    """
    q = as_float_array("q", q, ndim=2, last=2)
    near = samples.near(q, model.radius)
    out = np.zeros((q.shape[0], samples.n_cells))
    if not near.any():
        return out
    cells = np.flatnonzero(near)
    mask = near[samples.cell_of_point]
    counts = samples.counts[cells]
    starts = np.zeros(len(cells), dtype=np.intp)
    np.cumsum(counts[:-1], out=starts[1:])
    g = model._value(q, samples.points[mask])  # the sample points are finite by construction
    out[:, cells] = np.add.reduceat(g, starts, axis=1) / counts
    return out


def cell_average_and_gradient(
    model: TruncatedGaussian, q, samples: CellSamples
) -> tuple[np.ndarray, np.ndarray]:
    """Cell averages ``(n, m)`` (eqs. 7-8) and their a.e. gradients ``(n, m, 2)`` w.r.t. ``q_i``."""
    g, dg = model.value_and_gradient(q, samples.points)
    starts = samples.offsets[:-1]
    counts = samples.counts
    avg = np.add.reduceat(g, starts, axis=1) / counts
    davg = np.add.reduceat(dg, starts, axis=1) / counts[None, :, None]
    return avg, davg


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def footprint_mask(values: np.ndarray) -> np.ndarray:
    """Footprint of each robot as a boolean ``(n, m)`` mask: the cells with ``values > 0``.

    For ``mu`` this is ``F_i`` (some sample point within ``R`` of ``q_i``), for ``alpha`` the
    hazard footprint ``W_i``.  It is the smallest label set for which Theorem 1 is exact.
    """
    return np.asarray(values) > 0.0
