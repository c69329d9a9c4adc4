"""OSPA/GOSPA against brute force over permutations and hand-computed cases."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hazard_search_env.core.metrics import cardinality_error, entropy, gospa, ospa, ospa_and_gospa


def brute_ospa(x, y, c, p):
    if len(x) > len(y):
        x, y = y, x
    n, m = len(x), len(y)
    if m == 0:
        return 0.0
    best = min(
        sum(min(c, np.linalg.norm(x[i] - y[j])) ** p for i, j in enumerate(perm))
        for perm in itertools.permutations(range(m), n)
    )
    return ((best + c**p * (m - n)) / m) ** (1 / p)


pts = st.lists(st.tuples(st.floats(0, 20), st.floats(0, 20)), min_size=0, max_size=4)


@settings(max_examples=60, deadline=None)
@given(pts, pts, st.sampled_from([1.0, 2.0]))
def test_ospa_matches_brute_force(a, b, p):
    x = np.array(a).reshape(-1, 2)
    y = np.array(b).reshape(-1, 2)
    assert ospa(x, y, 10.0, p) == pytest.approx(brute_ospa(x, y, 10.0, p), abs=1e-9)
    assert ospa(x, y) == pytest.approx(ospa(y, x))


def test_hand_cases():
    assert ospa([], []) == 0.0
    assert ospa([[0, 0]], []) == 10.0
    assert ospa([[0, 0]], [[3, 4]]) == pytest.approx(5.0)
    # one matched at distance 1, one missed: (1 + 10) / 2
    assert ospa([[0, 0]], [[1, 0], [9, 9]]) == pytest.approx(5.5)
    # GOSPA: localization 1 + c/2 for the missed target
    assert gospa([[0, 0]], [[1, 0], [9, 9]]) == pytest.approx(6.0)
    assert gospa([], []) == 0.0


def test_entropy_and_cardinality():
    assert entropy([0.5, 0.5, 0.0]) == pytest.approx(np.log(2))
    assert cardinality_error(2.4, 3) == pytest.approx(0.6)


def test_bad_input():
    with pytest.raises(ValueError, match="x"):
        ospa([[np.nan, 0]], [[0, 0]])
    with pytest.raises(ValueError, match="c"):
        ospa([[0, 0]], [[0, 0]], c=-1)


@pytest.mark.parametrize("n, m", [(0, 0), (0, 3), (2, 0), (2, 3), (4, 4), (5, 2)])
def test_ospa_and_gospa_share_one_assignment(n, m):
    rng = np.random.default_rng(n * 7 + m)
    x, y = rng.uniform(0, 20, (n, 2)), rng.uniform(0, 20, (m, 2))
    for c, p in ((10.0, 1.0), (5.0, 2.0)):
        assert ospa_and_gospa(x, y, c, p) == (ospa(x, y, c, p), gospa(x, y, c, p))
