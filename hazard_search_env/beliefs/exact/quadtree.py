"""The adaptive cellular decomposition of Sec. V: a quadtree whose leaves are the target cells.

The tree holds geometry only, no probabilities.  A leaf is identified by a key ``(d, i, j)``:
depth ``d`` below the root grid and integer indices ``(i, j)`` in the grid refined ``2^d`` times,
so a leaf at depth ``d`` has side ``root_size / 2^d`` and lower-left corner
``(i, j) * root_size / 2^d``.  Its parent is ``(d - 1, i // 2, j // 2)``.

**Labels.**  The cell label of a leaf is its position in :attr:`Quadtree.leaves`.  The label
convention matches :mod:`hazard_search_env.beliefs.exact.rfs`: splitting leaf ``j`` removes label
``j`` (labels
above it shift down by one) and appends the four children as the last four labels, in the order
``(2i, 2j), (2i+1, 2j), (2i, 2j+1), (2i+1, 2j+1)``; merging four siblings removes their labels and
appends the parent as the last label.  The estimator applies the same change to the distribution
so that labels stay consistent (Fig. 3).
"""

from __future__ import annotations

import numpy as np

from hazard_search_env.core._stamps import new_stamp
from hazard_search_env.core._validation import as_float_array, check_scalar
from hazard_search_env.core.models import CellSamples, lattice_samples

__all__ = ["Quadtree", "LeafKey", "cells_to_refine"]

LeafKey = tuple[int, int, int]


class Quadtree:
    """A quadtree over ``[0, width] x [0, height]`` starting from a grid of root cells.

    Parameters
    ----------
    width, height : float
        World size in metres, ``> 0``.
    root_cells : (int, int)
        The initial grid (e.g. ``(4, 4)``: 16 root leaves).
    min_leaf_size : float
        A leaf is split only if its children's side is at least this (within 1e-9).
    max_leaves : int
        Cap on the number of leaves; a split that would exceed it is refused.
    sample_spacing : float
        Lattice spacing of the sample points of eqs. 7-8 in each leaf.
    """

    def __init__(
        self,
        width: float,
        height: float,
        root_cells: tuple[int, int],
        min_leaf_size: float,
        max_leaves: int,
        sample_spacing: float,
    ) -> None:
        self.width = check_scalar("width", width, low=0.0, low_open=True)
        self.height = check_scalar("height", height, low=0.0, low_open=True)
        nx, ny = int(root_cells[0]), int(root_cells[1])
        if nx < 1 or ny < 1:
            raise ValueError(f"root_cells must be positive, got {root_cells}")
        self.root_cells = (nx, ny)
        self.min_leaf_size = check_scalar("min_leaf_size", min_leaf_size, low=0, low_open=True)
        if int(max_leaves) < nx * ny:
            raise ValueError(f"max_leaves must be >= {nx * ny} (the root grid), got {max_leaves}")
        self.max_leaves = int(max_leaves)
        self.sample_spacing = check_scalar("sample_spacing", sample_spacing, low=0, low_open=True)
        self.leaves: list[LeafKey] = [(0, i, j) for j in range(ny) for i in range(nx)]
        self._sample_cache: dict[LeafKey, np.ndarray] = {}
        self._samples: CellSamples | None = None
        self._bounds: np.ndarray | None = None
        self._structure: tuple | None = None
        self._groups: tuple[tuple[int, ...], ...] | None = None
        self._spreaders: dict = {}
        self.version = new_stamp()

    def _changed(self) -> None:
        """Drop everything derived from the leaves (after a split or a merge)."""
        self._samples = None
        self._bounds = None
        self._structure = None
        self._groups = None
        self._spreaders = {}  # a new dict: copies made before the change keep theirs
        self.version = new_stamp()

    # ---- geometry ---------------------------------------------------------------------------
    @property
    def n_leaves(self) -> int:
        """Number of leaves ``m``."""
        return len(self.leaves)

    def leaf_size(self, key: LeafKey) -> tuple[float, float]:
        """Side lengths of the leaf ``key``."""
        d = key[0]
        return (self.width / self.root_cells[0] / 2**d, self.height / self.root_cells[1] / 2**d)

    def leaf_bounds(self, key: LeafKey) -> np.ndarray:
        """``[x0, y0, x1, y1]`` of the leaf ``key``."""
        sx, sy = self.leaf_size(key)
        _, i, j = key
        return np.array([i * sx, j * sy, (i + 1) * sx, (j + 1) * sy])

    @property
    def bounds(self) -> np.ndarray:
        """``(m, 4)`` bounds ``[x0, y0, x1, y1]`` of every leaf, in label order (read-only,
        cached between structure changes)."""
        if self._bounds is None:
            keys = np.array(self.leaves, dtype=np.float64).reshape(-1, 3)
            scale = 2.0 ** keys[:, 0]
            sx = self.width / self.root_cells[0] / scale
            sy = self.height / self.root_cells[1] / scale
            b = np.column_stack([keys[:, 1] * sx, keys[:, 2] * sy,
                                 (keys[:, 1] + 1) * sx, (keys[:, 2] + 1) * sy])
            b.flags.writeable = False
            self._bounds = b
        return self._bounds

    @property
    def centers(self) -> np.ndarray:
        """``(m, 2)`` leaf centres."""
        b = self.bounds
        return 0.5 * (b[:, :2] + b[:, 2:])

    @property
    def areas(self) -> np.ndarray:
        """``(m,)`` leaf areas in square metres."""
        b = self.bounds
        return (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])

    @property
    def depths(self) -> np.ndarray:
        """``(m,)`` depth of every leaf below the root grid."""
        return np.array([k[0] for k in self.leaves], dtype=np.intp)

    @property
    def structure(self) -> tuple:
        """A hashable key of the geometry and leaf order: two trees with equal keys have equal
        bounds and sample points, label for label (cached between changes)."""
        if self._structure is None:
            self._structure = (self.width, self.height, self.root_cells, self.sample_spacing,
                               tuple(self.leaves))
        return self._structure

    @property
    def samples(self) -> CellSamples:
        """Sample points of every leaf (eqs. 7-8), grouped by label; cached between changes."""
        if self._samples is None:
            blocks = []
            for key in self.leaves:
                pts = self._sample_cache.get(key)
                if pts is None:
                    pts = lattice_samples(self.leaf_bounds(key)[None], self.sample_spacing).points
                    self._sample_cache[key] = pts
                blocks.append(pts)
            counts = np.array([len(b) for b in blocks], dtype=np.intp)
            offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.intp)
            self._samples = CellSamples(points=np.concatenate(blocks), offsets=offsets)
        return self._samples

    def spreader(self, grid):
        """``grid.spreader(self.bounds)`` (:class:`~.observation.Spreader`: leaf occupancies to
        expected counts per pixel of ``grid``), kept until the leaves change."""
        sp = self._spreaders.get(grid)
        if sp is None:
            sp = self._spreaders[grid] = grid.spreader(self.bounds)
        return sp

    def locate(self, points) -> np.ndarray:
        """Label of the leaf containing each point ``(P, 2)``; ``-1`` outside the world."""
        p = as_float_array("points", points, ndim=2, last=2)
        b = self.bounds
        inside = (
            (p[:, None, 0] >= b[None, :, 0])
            & (p[:, None, 0] < b[None, :, 2])
            & (p[:, None, 1] >= b[None, :, 1])
            & (p[:, None, 1] < b[None, :, 3])
        )
        # points on the far world edges belong to the last leaf there
        on_edge = (p[:, None, 0] == self.width) & (b[None, :, 2] == self.width)
        on_edge |= (p[:, None, 1] == self.height) & (b[None, :, 3] == self.height)
        in_x = (p[:, None, 0] >= b[None, :, 0]) & (p[:, None, 0] <= b[None, :, 2])
        in_y = (p[:, None, 1] >= b[None, :, 1]) & (p[:, None, 1] <= b[None, :, 3])
        inside |= on_edge & in_x & in_y
        has = inside.any(axis=1)
        return np.where(has, inside.argmax(axis=1), -1)

    # ---- structure changes (Sec. V-A, Fig. 3) -------------------------------------------------
    def can_split(self, label: int) -> bool:
        """Whether leaf ``label`` may be split: children not below ``min_leaf_size``, cap kept."""
        sx, sy = self.leaf_size(self.leaves[label])
        small_enough = min(sx, sy) / 2.0 >= self.min_leaf_size - 1e-9
        return small_enough and self.n_leaves + 3 <= self.max_leaves

    def split(self, label: int) -> list[int]:
        """Replace leaf ``label`` by its four children, appended last; return their labels."""
        if not 0 <= label < self.n_leaves:
            raise ValueError(f"label must lie in [0, {self.n_leaves - 1}], got {label}")
        if not self.can_split(label):
            raise ValueError(f"leaf {label} cannot be split (min_leaf_size or max_leaves)")
        d, i, j = self.leaves.pop(label)
        kids = [(d + 1, 2 * i + a, 2 * j + b) for b in (0, 1) for a in (0, 1)]
        self.leaves.extend(kids)
        self._changed()
        return list(range(self.n_leaves - 4, self.n_leaves))

    def sibling_groups(self) -> list[list[int]]:
        """Labels of every complete group of four sibling leaves (candidates for merging);
        found once per structure change, returned as a fresh list."""
        if self._groups is None:
            self._groups = tuple(tuple(g) for g in self._find_sibling_groups())
        return [list(g) for g in self._groups]

    def _find_sibling_groups(self) -> list[list[int]]:
        index = {k: n for n, k in enumerate(self.leaves)}
        groups = []
        seen = set()
        for d, i, j in self.leaves:
            if d == 0:
                continue
            parent = (d - 1, i // 2, j // 2)
            if parent in seen:
                continue
            seen.add(parent)
            pd, pi, pj = parent
            kids = [(d, 2 * pi + a, 2 * pj + b) for b in (0, 1) for a in (0, 1)]
            if all(k in index for k in kids):
                groups.append([index[k] for k in kids])
        return groups

    def merge(self, labels) -> int:
        """Replace four sibling leaves by their parent, appended last; return its label."""
        labels = [int(x) for x in labels]
        keys = [self.leaves[x] for x in labels]
        d = keys[0][0]
        parents = {(k[0] - 1, k[1] // 2, k[2] // 2) for k in keys}
        if d == 0 or len(set(keys)) != 4 or len(parents) != 1 or any(k[0] != d for k in keys):
            raise ValueError(f"labels {labels} are not the four children of one parent")
        for x in sorted(labels, reverse=True):
            self.leaves.pop(x)
        self.leaves.append(parents.pop())
        self._changed()
        return self.n_leaves - 1

    def copy(self) -> Quadtree:
        """An independent copy (the sample-point cache is shared read-only)."""
        new = object.__new__(Quadtree)
        new.__dict__.update(self.__dict__)
        new.leaves = list(self.leaves)
        new._sample_cache = self._sample_cache
        return new


def cells_to_refine(occupancy: np.ndarray, tau_o: float) -> np.ndarray:
    """Labels with ``phi(j in X) > tau_o``, most occupied first (Sec. V-A)."""
    occ = np.asarray(occupancy)
    cand = np.flatnonzero(occ > tau_o)
    return cand[np.argsort(-occ[cand], kind="stable")]
