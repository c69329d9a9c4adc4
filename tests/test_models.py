"""Sensor/failure point models and cell averages (eqs. 7-8) against direct computation."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hazard_search_env.core.models import (
    TruncatedGaussian,
    cell_average,
    cell_average_and_gradient,
    footprint_mask,
    lattice_samples,
)

G_S = TruncatedGaussian(0.05, 2.0, 6.0)
G_H = TruncatedGaussian(0.1, 1.5, 2.0)


def test_point_model_matches_formula():
    q = np.array([[0.0, 0.0]])
    x = np.array([[1.0, 0.0], [3.0, 4.0], [6.0, 0.0], [6.01, 0.0]])
    g = G_S(q, x)[0]
    expected = [0.95 * np.exp(-1 / 4), 0.95 * np.exp(-25 / 4), 0.95 * np.exp(-36 / 4), 0.0]
    np.testing.assert_allclose(g, expected, rtol=1e-14)
    # the failure model's peak failure probability is 1 - p_s = 0.9 (our reading of p_s)
    assert G_H(q, q)[0, 0] == pytest.approx(0.9)


def test_lattice_spacing_and_counts():
    s = lattice_samples([[0, 0, 5, 5], [5, 0, 6.25, 1.25]], spacing=0.75)
    assert s.n_cells == 2
    np.testing.assert_array_equal(s.counts, [49, 4])
    pts = s.points[: s.counts[0]]
    assert pts[:, 0].min() > 0 and pts[:, 0].max() < 5
    assert np.diff(np.unique(pts[:, 0])).max() <= 0.75


def test_cell_average_equals_loop():
    s = lattice_samples([[0, 0, 5, 5], [5, 0, 10, 5], [0, 5, 2.5, 7.5]], 0.75)
    q = np.array([[2.0, 2.0], [7.0, 6.0]])
    mu = cell_average(G_S, q, s)
    for i in range(2):
        for j in range(3):
            pts = s.points[s.offsets[j] : s.offsets[j + 1]]
            vals = [
                0.95 * np.exp(-np.sum((q[i] - p) ** 2) / 4) if np.linalg.norm(q[i] - p) <= 6 else 0
                for p in pts
            ]
            assert mu[i, j] == pytest.approx(np.mean(vals), rel=1e-13)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-3.0, 23.0), st.floats(-3.0, 23.0)), min_size=1, max_size=5),
    st.sampled_from([G_S, G_H]),
)
def test_cell_average_restricted_to_near_cells_is_bit_identical(qs, model):
    """Only cells within the radius are evaluated; the others must be exactly 0 and the rest
    equal, bit for bit, to averaging the model over every sample point."""
    edges = np.arange(0, 20, 2.5)
    bounds = [[x, y, x + 2.5, y + 2.5] for x in edges for y in edges]
    s = lattice_samples(bounds, 0.75)
    q = np.array(qs, dtype=np.float64)
    full = np.add.reduceat(model(q, s.points), s.offsets[:-1], axis=1) / s.counts
    np.testing.assert_array_equal(cell_average(model, q, s), full)
    assert not np.any(full[:, ~s.near(q, model.radius)])


@settings(max_examples=40, deadline=None)
@given(
    st.floats(0.5, 9.5), st.floats(0.5, 9.5), st.sampled_from([(0.05, 2.0, 6.0), (0.1, 1.5, 2.0)])
)
def test_cell_average_gradient_matches_finite_differences(x, y, params):
    model = TruncatedGaussian(*params)
    s = lattice_samples([[0, 0, 5, 5], [5, 5, 10, 10], [5, 0, 7.5, 2.5]], 0.75)
    q = np.array([[x, y]])
    h = 1e-6
    d = np.linalg.norm(q - s.points, axis=1)
    if np.any(np.abs(d - model.radius) < 10 * h):  # no sample point across the cut-off
        return
    _, grad = cell_average_and_gradient(model, q, s)
    for c in range(2):
        e = np.zeros((1, 2))
        e[0, c] = h
        fd = (cell_average(model, q + e, s) - cell_average(model, q - e, s)) / (2 * h)
        np.testing.assert_allclose(grad[0, :, c], fd[0], rtol=1e-6, atol=1e-10)


def test_footprint_is_cells_with_a_point_in_range():
    s = lattice_samples([[0, 0, 5, 5], [15, 15, 20, 20]], 0.75)
    mu = cell_average(G_S, np.array([[2.5, 2.5]]), s)
    np.testing.assert_array_equal(footprint_mask(mu), [[True, False]])


@pytest.mark.parametrize(
    "kwargs, name",
    [({"p": 0.05, "sigma": -1.0, "radius": 6.0}, "sigma"),
     ({"p": 1.5, "sigma": 1.0, "radius": 6.0}, "p"),
     ({"p": 0.05, "sigma": 1.0, "radius": 0.0}, "radius")],
)
def test_bad_model_parameters_raise(kwargs, name):
    with pytest.raises(ValueError, match=name):
        TruncatedGaussian(**kwargs)


def test_nan_positions_raise():
    with pytest.raises(ValueError, match="q"):
        G_S(np.array([[np.nan, 0.0]]), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="q"):
        G_S(np.zeros((2, 3)), np.zeros((1, 2)))
