"""core.numerics: the one binary entropy, its three edge rules, against scipy."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from scipy.special import entr

from hazard_search_env.core.numerics import binary_entropy, log_or_zero

unit = st.floats(0.0, 1.0, allow_nan=False)


@given(st.lists(unit, min_size=1, max_size=20))
def test_exact_rule_matches_scipy(ps):
    p = np.array(ps)
    np.testing.assert_allclose(binary_entropy(p), entr(p) + entr(1 - p), rtol=1e-12, atol=1e-300)


def test_edges():
    p = np.array([0.0, 1.0, 0.5, 1e-310])
    h = binary_entropy(p)
    assert h[0] == 0.0 and h[1] == 0.0
    assert h[2] == np.log(2.0)
    assert h[3] > 0.0
    # the floor differs from the exact rule only below the floor
    hf = binary_entropy(p, floor=1e-300)
    np.testing.assert_array_equal(hf[:3], h[:3])
    assert hf[3] != h[3]
    # the clipped rule is finite and positive at the edges
    hc = binary_entropy(p, clip=1e-12)
    assert np.all(np.isfinite(hc)) and np.all(hc > 0)
    assert np.all(log_or_zero(np.array([0.0, 1.0])) == 0.0)


@given(st.lists(st.floats(1e-6, 1 - 1e-6), min_size=1, max_size=20))
def test_rules_agree_inside(ps):
    p = np.array(ps)
    np.testing.assert_allclose(binary_entropy(p, clip=1e-12), binary_entropy(p), rtol=1e-9)
    np.testing.assert_allclose(binary_entropy(p, floor=1e-300), binary_entropy(p), rtol=0)
