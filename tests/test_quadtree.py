"""Quadtree geometry and label bookkeeping (Sec. V, Fig. 3)."""

import numpy as np
import pytest

from hazard_search_env.beliefs.exact.quadtree import Quadtree


def make(**kw):
    args = dict(width=20.0, height=20.0, root_cells=(4, 4), min_leaf_size=1.25, max_leaves=48,
                sample_spacing=0.75)
    args.update(kw)
    return Quadtree(**args)


def test_root_grid_tiles_world():
    t = make()
    assert t.n_leaves == 16
    assert t.areas.sum() == pytest.approx(400.0)
    np.testing.assert_allclose(t.bounds[0], [0, 0, 5, 5])
    np.testing.assert_allclose(t.bounds[1], [5, 0, 10, 5])


def test_split_appends_children_and_shifts_labels():
    t = make()
    key_after = t.leaves[6]
    new = t.split(5)
    assert new == [15, 16, 17, 18]
    assert t.leaves[5] == key_after
    np.testing.assert_allclose(t.bounds[15], [5, 5, 7.5, 7.5])
    np.testing.assert_allclose(t.bounds[18], [7.5, 7.5, 10, 10])
    assert t.areas.sum() == pytest.approx(400.0)
    assert t.samples.n_cells == 19


def test_split_then_merge_restores_geometry():
    t = make()
    before = sorted(t.leaves)
    kids = t.split(3)
    assert t.sibling_groups() == [kids]
    t.sibling_groups()[0].append(99)  # callers get a fresh list; the cache is unchanged
    assert t.sibling_groups() == [kids]
    t.merge(kids)
    assert sorted(t.leaves) == before
    assert t.leaves[-1] == (0, 3, 0)


def test_min_leaf_size_and_cap_stop_splits():
    t = make()
    for _ in range(2):  # 5 m -> 2.5 m -> 1.25 m
        t.split(t.n_leaves - 1 if t.n_leaves > 16 else 0)
    assert not t.can_split(t.n_leaves - 1)  # would be 0.625 m
    with pytest.raises(ValueError, match="cannot be split"):
        t.split(t.n_leaves - 1)
    small = make(max_leaves=18)
    assert not small.can_split(0)


def test_locate_points():
    t = make()
    t.split(0)
    lab = t.locate(np.array([[1.0, 1.0], [4.0, 4.0], [20.0, 20.0], [25.0, 1.0]]))
    np.testing.assert_allclose(t.bounds[lab[0]], [0, 0, 2.5, 2.5])
    np.testing.assert_allclose(t.bounds[lab[1]], [2.5, 2.5, 5, 5])
    np.testing.assert_allclose(t.bounds[lab[2]], [15, 15, 20, 20])
    assert lab[3] == -1


def test_merge_rejects_non_siblings():
    t = make()
    t.split(0)
    t.split(0)
    with pytest.raises(ValueError, match="children of one parent"):
        t.merge([16, 17, 18, 19])
