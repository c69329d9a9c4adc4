"""``core/grids.RegularGrid``: the windowed cell averages against the dense averages of
``core/models`` over every cell (eqs. 7-8), and the labelling of cells."""

from __future__ import annotations

import numpy as np
import pytest

from hazard_search_env.core.grids import RegularGrid
from hazard_search_env.core.models import (
    TruncatedGaussian,
    cell_average,
    cell_average_and_gradient,
    lattice_samples,
)

# (width, height, shape, spacing, model): square and oblong cells, radius below, at and above
# a cell side, a lattice of one point per cell and a fine one
CASES = [
    (20.0, 20.0, (16, 16), 0.25, TruncatedGaussian(0.2, 2.0, 3.0)),   # target-like
    (20.0, 20.0, (8, 8), 0.25, TruncatedGaussian(0.1, 3.0, 5.0)),     # hazard-like
    (12.0, 7.0, (5, 9), 0.4, TruncatedGaussian(0.0, 1.5, 2.5)),       # oblong cells
    (10.0, 10.0, (10, 4), 5.0, TruncatedGaussian(0.3, 1.0, 0.7)),     # one point per cell
]


def _queries(w, h, rng):
    inside = rng.uniform([0, 0], [w, h], (6, 2))
    edges = np.array([[0.0, 0.0], [w, h], [w, 0.0], [0.0, h], [w / 2, 0.0], [0.3, h / 2]])
    outside = np.array([[-1.0, h / 2], [w + 0.5, h + 0.5]])  # near the world, not in it
    return np.vstack([inside, edges, outside])


@pytest.mark.parametrize("case", range(len(CASES)))
def test_local_average_equals_the_dense_cell_average(case):
    w, h, shape, spacing, model = CASES[case]
    grid = RegularGrid(w, h, shape, spacing)
    samples = lattice_samples(grid.bounds, spacing)
    q = _queries(w, h, np.random.default_rng(case))
    rows = grid.local_average(model, q, gradient=True)
    dense = cell_average(model, q, samples)
    assert np.count_nonzero(dense) > 0
    np.testing.assert_allclose(rows.dense(grid.n_cells), dense, rtol=0, atol=1e-12)
    avg, grad = cell_average_and_gradient(model, q, samples)
    np.testing.assert_allclose(avg, dense, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rows.dense_gradients(grid.n_cells), grad, rtol=0, atol=1e-12)
    # every cell the dense average reaches is in the robot's window
    for i in range(len(q)):
        win = set(rows.cells[i][rows.cells[i] >= 0].tolist())
        assert set(np.flatnonzero(dense[i]).tolist()) <= win
        assert len(win) == np.count_nonzero(rows.cells[i] >= 0)  # each cell once
    assert np.all(rows.values[rows.cells < 0] == 0.0)


def test_local_average_by_hand_for_one_cell():
    # one 2 m cell, spacing 1: sample points at (0.5, 0.5), (0.5, 1.5), (1.5, 0.5), (1.5, 1.5)
    grid = RegularGrid(2.0, 2.0, (1, 1), 1.0)
    model = TruncatedGaussian(0.25, 1.0, 1.0)
    q = np.array([[0.5, 0.5]])
    rows = grid.local_average(model, q)
    # d^2 = 0, 1, 1, 2: the last is beyond R = 1 and counts 0
    expected = 0.75 * (1.0 + 2.0 * np.exp(-1.0)) / 4.0
    assert rows.dense(1)[0, 0] == pytest.approx(expected, rel=1e-14)
    with pytest.raises(ValueError, match="without gradients"):
        rows.dense_gradients(1)


def test_window_size_does_not_depend_on_the_world():
    model = TruncatedGaussian(0.2, 2.0, 3.0)
    small = RegularGrid(20.0, 20.0, (16, 16), 0.25)
    big = RegularGrid(100.0, 100.0, (80, 80), 0.25)
    q = np.array([[10.0, 10.0]])
    a, b = small.local_average(model, q), big.local_average(model, q)
    assert a.cells.shape == b.cells.shape
    np.testing.assert_allclose(np.sort(a.values.ravel()), np.sort(b.values.ravel()), atol=1e-12)


def test_labels_bounds_and_locate_agree():
    grid = RegularGrid(12.0, 7.0, (5, 9), 0.4)
    assert grid.n_cells == 45
    b = grid.bounds
    ix, iy = 3, 7
    j = ix * 9 + iy
    np.testing.assert_allclose(b[j], [ix * 2.4, iy * 7 / 9, (ix + 1) * 2.4, (iy + 1) * 7 / 9])
    np.testing.assert_allclose(grid.centers, 0.5 * (b[:, :2] + b[:, 2:]))
    assert grid.locate(grid.centers).tolist() == list(range(45))
    assert grid.locate([[12.0, 7.0], [0.0, 0.0], [-0.1, 1.0], [1.0, 7.1]]).tolist() == \
        [44, 0, -1, -1]
    np.testing.assert_allclose((b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1]), grid.area)
    assert RegularGrid.with_side(100.0, 100.0, 1.25, 0.25).shape == (80, 80)
    assert RegularGrid.with_side(10.0, 10.0, 3.0, 0.25).shape == (4, 4)
