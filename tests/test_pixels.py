"""``core/pixels``: the separable raster equals the general one, conserves mass, and matches a
hand-computed case."""

from __future__ import annotations

import numpy as np
import pytest

from hazard_search_env.core.pixels import PixelGrid, pixel_bounds, spread_over_pixels


def _quadtree_leaves(rng, width=10.0, height=8.0, splits=12):
    """A random quadtree partition of ``[0, width] x [0, height]`` (leaves of unequal size)."""
    leaves = [(0.0, 0.0, width, height)]
    for _ in range(splits):
        x0, y0, x1, y1 = leaves.pop(int(rng.integers(len(leaves))))
        xm, ym = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        leaves += [(x0, y0, xm, ym), (x0, ym, xm, y1), (xm, y0, x1, ym), (xm, ym, x1, y1)]
    return np.array(leaves)


GRIDS = [  # covers the world exactly; finer than the leaves; coarser, offset and beyond the
    # world (an egocentric raster); pixels not aligned with any leaf edge
    PixelGrid((0.0, 0.0), (1.0, 1.0), (10, 8)),
    PixelGrid((0.0, 0.0), (0.25, 0.5), (40, 16)),
    PixelGrid((-3.3, -2.1), (1.7, 1.3), (6, 5)),
    PixelGrid((0.37, 0.11), (0.9, 0.7), (7, 9)),
]


@pytest.mark.parametrize("g", range(len(GRIDS)))
def test_spread_equals_spread_over_pixels(g):
    grid = GRIDS[g]
    rng = np.random.default_rng(g)
    leaves = _quadtree_leaves(rng)
    occ = rng.uniform(0, 1, len(leaves))
    general = spread_over_pixels(leaves, occ, grid.bounds())
    np.testing.assert_allclose(grid.spread(leaves, occ), general, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(grid.spreader(leaves)(occ), general)  # the same sums
    hz = _quadtree_leaves(rng, splits=3)
    hocc = rng.uniform(0, 1, len(hz))
    a, b = grid.spread_many([leaves, hz], [occ, hocc])
    np.testing.assert_allclose(a, general, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(b, spread_over_pixels(hz, hocc, grid.bounds()), rtol=1e-12,
                               atol=1e-14)


def test_mass_is_conserved_when_the_pixels_cover_the_world():
    rng = np.random.default_rng(7)
    leaves = _quadtree_leaves(rng)
    occ = rng.uniform(0, 1, len(leaves))
    for grid in GRIDS[:2]:
        assert grid.spread(leaves, occ).sum() == pytest.approx(occ.sum(), rel=1e-12)
        assert grid.spreader(leaves)(occ).sum() == pytest.approx(occ.sum(), rel=1e-12)
    # a grid larger than the world keeps it all too; one leaf's mass goes to its pixels only
    big = PixelGrid((-2.0, -2.0), (0.5, 0.5), (30, 30))
    assert big.spread(leaves, occ).sum() == pytest.approx(occ.sum(), rel=1e-12)
    one = np.zeros(len(leaves))
    one[3] = 2.0
    r = big.spread(leaves, one).reshape(30, 30)
    x0, y0, x1, y1 = leaves[3]
    inside = np.zeros((30, 30), dtype=bool)
    inside[int((x0 + 2) / 0.5):int((x1 + 2) / 0.5), int((y0 + 2) / 0.5):int((y1 + 2) / 0.5)] = True
    assert r[~inside].max() == 0.0 and r[inside].sum() == pytest.approx(2.0, rel=1e-12)


def test_partial_cover_keeps_the_covered_share():
    rng = np.random.default_rng(8)
    leaves = _quadtree_leaves(rng)
    occ = rng.uniform(0, 1, len(leaves))
    grid = GRIDS[2]  # covers [-3.3, 6.9] x [-2.1, 4.4] of the [0, 10] x [0, 8] world
    ox = np.clip(np.minimum(leaves[:, 2], 6.9) - np.maximum(leaves[:, 0], -3.3), 0, None)
    oy = np.clip(np.minimum(leaves[:, 3], 4.4) - np.maximum(leaves[:, 1], -2.1), 0, None)
    share = ox * oy / ((leaves[:, 2] - leaves[:, 0]) * (leaves[:, 3] - leaves[:, 1]))
    assert grid.spread(leaves, occ).sum() == pytest.approx((occ * share).sum(), rel=1e-12)


def test_spread_by_hand():
    # two leaves [0, 2] x [0, 1] (occ 1) and [2, 4] x [0, 1] (occ 3), pixels 1.5 m wide
    leaves = np.array([[0.0, 0.0, 2.0, 1.0], [2.0, 0.0, 4.0, 1.0]])
    grid = PixelGrid((0.0, 0.0), (1.5, 1.0), (3, 1))
    r = grid.spread(leaves, np.array([1.0, 3.0]))
    # densities 0.5 and 1.5 per m^2; overlaps 1.5 | 0.5 + 1.0 | 1.0
    np.testing.assert_allclose(r, [0.75, 0.25 + 1.5, 1.5], rtol=1e-15)


def test_bounds_and_centres_outside():
    grid = PixelGrid((-1.0, 0.0), (1.0, 2.0), (3, 2))
    np.testing.assert_array_equal(grid.bounds(), pixel_bounds(np.array([-1.0, 0.0]), (1.0, 2.0),
                                                              (3, 2)))
    assert grid.bounds()[3].tolist() == [0.0, 2.0, 1.0, 4.0]  # [ix, iy] = [1, 1]
    # centres x = -0.5, 0.5, 1.5 and y = 1, 3 in a 1 x 2 world
    assert grid.centres_outside(1.0, 2.0).tolist() == [True, True, False, True, True, True]
