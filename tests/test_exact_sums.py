"""Fixed-point Bayes sums (:mod:`hazard_search_env.beliefs.exact.exact_sums`): batching never
changes a bit."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hazard_search_env.beliefs.exact.exact_sums import (
    SCALE_BITS,
    EpochPosterior,
    quantize_log_likelihood,
)


def _case(seed, n, s):
    rng = np.random.default_rng(seed)
    prior = rng.dirichlet(np.ones(s))
    prior[rng.random(s) < 0.1] = 0.0
    prior[0] = max(prior[0], 1e-3)
    ll = np.log(rng.uniform(1e-6, 1.0, size=(n, s)))
    ll[rng.random((n, s)) < 0.02] = -np.inf
    ll[:, 0] = np.log(0.5)  # a set that stays alive
    return prior, ll


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 60), s=st.integers(1, 50),
       cuts=st.lists(st.integers(0, 60), max_size=6))
def test_any_batching_and_order_gives_the_same_bits(seed, n, s, cuts):
    prior, ll = _case(seed, n, s)
    one = EpochPosterior(prior).add(ll)
    order = np.random.default_rng(seed + 1).permutation(n)
    e = EpochPosterior(prior)
    for chunk in np.split(order, sorted({c % (n + 1) for c in cuts})):
        if len(chunk):
            e = e.add(ll[chunk])
    assert e.sums.tobytes() == one.sums.tobytes()
    assert e.probabilities().tobytes() == one.probabilities().tobytes()
    # and it is Bayes' rule to the fixed-point rounding (2^-41 nats per reading)
    with np.errstate(divide="ignore"):
        log_post = np.log(prior) + ll.sum(axis=0)
    alive = np.isfinite(log_post)
    exact = np.zeros(s)
    exact[alive] = np.exp(log_post[alive] - log_post[alive].max())
    exact /= exact.sum()
    np.testing.assert_allclose(one.probabilities(), exact, rtol=n * 2.0**-(SCALE_BITS + 1) * 4,
                               atol=1e-300)
    assert np.all(one.probabilities()[~alive] == 0.0)


def test_quantization_and_bad_input():
    total, dead = quantize_log_likelihood([[-1.0, -np.inf], [-2.0**-41, 0.0]])
    assert total.tolist() == [-(2**40), 0]  # -2^-41 nats rounds to 0 (half to even)
    assert dead.tolist() == [False, True]
    for bad in ([[np.nan]], [[np.inf]], [1.0], [[-2000.0]]):
        with pytest.raises(ValueError):
            quantize_log_likelihood(bad)
    with pytest.raises(ValueError, match="at most 4095 readings"):
        quantize_log_likelihood(np.zeros((4096, 1)))
    with pytest.raises(ValueError, match="prior"):
        EpochPosterior([0.0, 0.0])
    with pytest.raises(ValueError, match="zero on every set"):
        EpochPosterior([1.0, 0.0]).add([[-np.inf, 0.0]])
    with pytest.raises(ValueError, match="columns"):
        EpochPosterior([0.5, 0.5]).add([[0.0, 0.0, 0.0]])


def test_sums_stay_bounded_and_overflow_is_refused():
    e = EpochPosterior([0.5, 0.5])
    for _ in range(10):  # relative sums: the leader stays at 0
        e = e.add([[0.0, -700.0]])
    assert e.sums[0] == 0 and e.sums[1] == -7000 * 2**40
    assert e.probabilities()[1] == 0.0  # e^-7000 underflows, the set is still alive
    e = e.add(np.tile([[-700.0, 0.0]], (11, 1)))  # and it can come back
    assert e.sums[1] == 0 and e.probabilities()[0] == pytest.approx(1 / (1 + np.exp(700.0)))
    big = np.tile([[0.0, -1000.0]], (4095, 1))
    with pytest.raises(OverflowError, match="int64 fixed point"):
        for _ in range(2):
            e = e.add(big)


def test_dead_sets_never_drift_or_warn():
    e = EpochPosterior([1.0, 0.0, 0.5])  # set 1 has prior 0: dead from the start
    with np.errstate(over="raise", invalid="raise", divide="raise"):  # underflow is fine
        for _ in range(3):
            e = e.add([[-400.0, 0.0, -1.0]])
        probs = e.probabilities()
    assert e.sums[1] == 0 and probs[1] == 0.0 and probs.sum() == pytest.approx(1.0)
