"""Factored-belief information (hazard_search_env.factored_mi) against brute-force enumeration.

A product-Bernoulli belief over M cells is an RFS over all 2^M subsets with product
probabilities, so :mod:`hazard_search_env.mi` on every target and hazard configuration is the
exact reference.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from hazard_search_env import factored_mi as fm
from hazard_search_env import mi

PFP, PF = 0.01, 0.001


def _all_sets(q):
    """All 2^m subsets of m cells as padded label rows, with product probabilities."""
    m = len(q)
    rows = np.full((1 << m, max(m, 1)), -1, dtype=np.intp)
    probs = np.empty(1 << m)
    for s, bits in enumerate(itertools.product([0, 1], repeat=m)):
        on = [j for j in range(m) if bits[j]]
        rows[s, : len(on)] = on
        probs[s] = np.prod([q[j] if bits[j] else 1 - q[j] for j in range(m)])
    return rows, probs


def brute(p, r, mu, alpha, dmu=None, dalpha=None, objective="mi", p_fp=PFP, p_f=PF):
    ts, tp = _all_sets(p)
    hs, hp = _all_sets(r)
    if mu.shape[1] == 0:
        mu = np.zeros((mu.shape[0], 1))
        dmu = None if dmu is None else np.zeros((mu.shape[0], 1, 2))
    if alpha.shape[1] == 0:
        alpha = np.zeros((alpha.shape[0], 1))
        dalpha = None if dalpha is None else np.zeros((alpha.shape[0], 1, 2))
    if objective == "tc":
        return mi.measurement_information_and_gradient(ts, tp, hs, hp, mu, alpha, dmu, dalpha,
                                                       p_fp=p_fp, p_f=p_f)
    if dmu is None:
        return mi.mutual_information(ts, tp, hs, hp, mu, alpha, p_fp=p_fp, p_f=p_f)
    return mi.mutual_information_and_gradient(ts, tp, hs, hp, mu, alpha, dmu, dalpha,
                                              p_fp=p_fp, p_f=p_f)


def _problem(rng, n, m, k, shared, hard=True):
    """Random clique: hard regime (p up to 0.99, mu up to 0.95, alpha up to 0.9, r up to 0.9)."""
    p = np.where(rng.random(m) < 0.5, 10 ** rng.uniform(-3, -1, m), rng.uniform(0.2, 0.99, m))
    if hard:
        p[: min(2, m)] = 0.99
    r = rng.uniform(0.0, 0.9, k)
    mu = np.where(rng.random((n, m)) < 0.3, 1e-4, rng.uniform(0.0, 0.95, (n, m)))
    mu[rng.random((n, m)) < 0.2] = 0.0
    alpha = np.zeros((n, k))
    if k:
        if shared:
            alpha = rng.uniform(0.0, 0.9, (n, k))
        else:
            owner = rng.integers(0, n, k)
            alpha[owner, np.arange(k)] = rng.uniform(0.05, 0.9, k)
    dmu = rng.normal(size=(n, m, 2))
    dalpha = rng.normal(size=(n, k, 2))
    return p, r, mu, alpha, dmu, dalpha


@pytest.mark.parametrize("n", [1, 2, 3, 4])
@pytest.mark.parametrize("seed", range(4))
def test_clique_information_matches_brute_force_unshared(n, seed):
    rng = np.random.default_rng(100 * n + seed)
    m, k = (10, 4) if n <= 2 else (8, 3)
    p, r, mu, alpha, _, _ = _problem(rng, n, m, k, shared=False, hard=seed % 2 == 0)
    assert not fm.shared_hazard_robots(alpha)
    ref = brute(p, r, mu, alpha)
    got = fm.clique_information(p, r, mu, alpha, p_fp=PFP, p_f=PF)
    assert got == pytest.approx(ref, rel=1e-9, abs=1e-13)
