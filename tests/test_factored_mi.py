"""Factored-belief information (hazard_search_env.beliefs.factored.information) against
brute-force enumeration.

A product-Bernoulli belief over M cells is an RFS over all 2^M subsets with product
probabilities, so :mod:`hazard_search_env.beliefs.exact.mi` on every target and hazard
configuration is the exact reference.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hazard_search_env.beliefs.exact import mi
from hazard_search_env.beliefs.factored import information as fm
from hazard_search_env.beliefs.factored import subsets
from hazard_search_env.beliefs.factored import tc as ft
from hazard_search_env.beliefs.factored import tc_bound as tb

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
    # derivatives vanish outside the footprints (mi.py drops those columns)
    dmu = rng.normal(size=(n, m, 2)) * (mu > 0)[..., None]
    dalpha = rng.normal(size=(n, k, 2)) * (alpha > 0)[..., None]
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


def _max_rel(got, ref, floor):
    return float(np.max(np.abs(got - ref) / np.maximum(np.abs(ref), floor)))


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_clique_gradient_matches_brute_force(n):
    rng = np.random.default_rng(7 + n)
    m, k = (9, 3) if n <= 2 else (7, 3)
    p, r, mu, alpha, dmu, dalpha = _problem(rng, n, m, k, shared=False)
    v_ref, g_ref = brute(p, r, mu, alpha, dmu, dalpha)
    v, g = fm.clique_information_and_gradient(p, r, mu, alpha, dmu, dalpha, p_fp=PFP, p_f=PF)
    assert v == pytest.approx(v_ref, rel=1e-9)
    assert _max_rel(g, g_ref, 1e-3) < 1e-8


def test_clique_gradient_matches_finite_differences():
    rng = np.random.default_rng(11)
    n, m, k = 3, 30, 6
    p, r, mu, alpha, dmu, dalpha = _problem(rng, n, m, k, shared=False)
    mu = np.clip(mu, 0.01, 0.9)
    _, g = fm.clique_information_and_gradient(p, r, mu, alpha, dmu, dalpha, p_fp=PFP, p_f=PF)
    eps = 1e-6
    for i in range(n):
        for d in range(2):
            mp, mm = mu.copy(), mu.copy()
            ap, am = alpha.copy(), alpha.copy()
            mp[i] += eps * dmu[i, :, d]
            mm[i] -= eps * dmu[i, :, d]
            ap[i] += eps * dalpha[i, :, d] * (alpha[i] > 0)
            am[i] -= eps * dalpha[i, :, d] * (alpha[i] > 0)
            dal = dalpha.copy()
            dal[i, :, d] *= alpha[i] > 0
            _, g2 = fm.clique_information_and_gradient(p, r, mu, alpha, dmu, dal, p_fp=PFP,
                                                       p_f=PF)
            fd = (fm.clique_information(p, r, mp, ap, p_fp=PFP, p_f=PF)
                  - fm.clique_information(p, r, mm, am, p_fp=PFP, p_f=PF)) / (2 * eps)
            assert fd == pytest.approx(g2[i, d], rel=1e-6, abs=1e-9)
    assert np.all(np.isfinite(g))


@pytest.mark.parametrize("seed", range(6))
def test_reading_information_matches_brute_force(seed):
    rng = np.random.default_rng(200 + seed)
    n, m, k = 3, 10, 3
    rows = [_problem(rng, 1, m, k, shared=False, hard=seed % 2 == 0) for _ in range(n)]
    p = np.stack([x[0] for x in rows])
    r = np.stack([x[1] for x in rows])
    mu = np.concatenate([x[2] for x in rows])
    alpha = np.concatenate([x[3] for x in rows])
    dmu = np.concatenate([x[4] for x in rows])
    dalpha = np.concatenate([x[5] for x in rows])
    got = fm.reading_information(p, r, mu, alpha, p_fp=PFP, p_f=PF)
    v, g = fm.reading_information_and_gradient(p, r, mu, alpha, dmu, dalpha, p_fp=PFP, p_f=PF)
    np.testing.assert_allclose(v, got, rtol=1e-12)
    for i in range(n):
        ref, gref = brute(p[i], r[i], mu[i:i + 1], alpha[i:i + 1], dmu[i:i + 1],
                          dalpha[i:i + 1])
        assert got[i] == pytest.approx(ref, rel=1e-9, abs=1e-14)
        assert _max_rel(g[i], gref[0], 1e-3) < 1e-8
        # the clique function of one robot is the same quantity
        assert fm.clique_information(p[i], r[i], mu[i:i + 1], alpha[i:i + 1], p_fp=PFP,
                                     p_f=PF) == pytest.approx(ref, rel=1e-9, abs=1e-14)


def test_reading_information_rows_are_independent_and_padding_is_inert():
    rng = np.random.default_rng(5)
    n, m, k = 5, 40, 5
    p = np.where(rng.random((n, m)) < 0.9, 0.003, rng.uniform(0.3, 0.9, (n, m)))
    r = rng.uniform(0, 0.5, (n, k))
    mu = rng.uniform(0, 0.95, (n, m))
    alpha = rng.uniform(0, 0.9, (n, k))
    full = fm.reading_information(p, r, mu, alpha, p_fp=PFP, p_f=PF)
    for i in range(n):
        one = fm.reading_information(p[i:i + 1], r[i:i + 1], mu[i:i + 1], alpha[i:i + 1],
                                     p_fp=PFP, p_f=PF)
        assert one[0] == pytest.approx(full[i], rel=1e-13)
    # pad with mu = 0 / alpha = 0 columns carrying arbitrary probabilities
    pp = np.concatenate([p, rng.random((n, 17))], axis=1)
    mp = np.concatenate([mu, np.zeros((n, 17))], axis=1)
    rp = np.concatenate([r, rng.random((n, 3))], axis=1)
    ap = np.concatenate([alpha, np.zeros((n, 3))], axis=1)
    padded = fm.reading_information(pp, rp, mp, ap, p_fp=PFP, p_f=PF)
    np.testing.assert_allclose(padded, full, rtol=1e-13)
    dmu = rng.normal(size=(n, m + 17, 2)) * (mp > 0)[..., None]
    dal = rng.normal(size=(n, k + 3, 2)) * (ap > 0)[..., None]
    _, g1 = fm.reading_information_and_gradient(pp, rp, mp, ap, dmu, dal, p_fp=PFP, p_f=PF)
    _, g0 = fm.reading_information_and_gradient(p, r, mu, alpha, dmu[:, :m], dal[:, :k],
                                                p_fp=PFP, p_f=PF)
    np.testing.assert_allclose(g1, g0, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("shared", [False, True])
def test_pair_correlation_matches_brute_force(seed, shared):
    rng = np.random.default_rng(300 + seed)
    p, r, mu, alpha, dmu, dalpha = _problem(rng, 2, 9, 3, shared=shared)
    v_ref, g_ref = brute(p, r, mu, alpha, dmu, dalpha, objective="tc")
    v, g = fm.pair_correlation_and_gradient(p, r, mu, alpha, dmu, dalpha, p_fp=PFP, p_f=PF)
    assert v == pytest.approx(v_ref, rel=1e-10, abs=1e-15)
    assert _max_rel(g, g_ref, 1e-4) < 1e-9


@pytest.mark.parametrize("n", [2, 3, 4])
def test_shared_hazards_bracket(n):
    """A single shared-hazard component larger than TC_MAX_ROBOTS gets I_fact, a lower bound
    within TC[W]; up to TC_MAX_ROBOTS the value is exact."""
    rng = np.random.default_rng(400 + n)
    p, r, mu, alpha, _, _ = _problem(rng, n, 7, 3, shared=True)
    assert fm.shared_hazard_robots(alpha)
    ref = brute(p, r, mu, alpha)
    got = fm.clique_information(p, r, mu, alpha, p_fp=PFP, p_f=PF)
    tcw = fm.hazard_correlation_bound(r, alpha, p_f=PF)
    if n <= fm.TC_MAX_ROBOTS:
        assert got == pytest.approx(ref, rel=1e-8)
    else:
        assert got <= ref + 1e-12
        assert ref <= got + tcw + 1e-12


# ---- shared hazards: TC[Z | X] (factored_tc) against enumeration ---------------------------


#: Let clique_information compute TC for components of up to 3 robots.
TC3 = {"tc_max_robots": 3}


def _shared_cases():
    out = []
    for n, m, k, seed in [(2, 12, 4, 0), (2, 10, 4, 1), (2, 12, 2, 2), (2, 8, 3, 3),
                          (3, 9, 3, 4), (3, 10, 4, 5), (3, 8, 3, 6)]:
        out.append(pytest.param(n, m, k, seed, id=f"n{n}-M{m}-K{k}-s{seed}"))
    return out


@pytest.mark.parametrize(("n", "m", "k", "seed"), _shared_cases())
def test_shared_hazard_information_matches_brute_force(n, m, k, seed):
    rng = np.random.default_rng(500 + seed)
    p, r, mu, alpha, dmu, dalpha = _problem(rng, n, m, k, shared=True)
    assert len([g for g in ft.shared_hazard_components(alpha) if g.size > 1]) == 1
    v_ref, g_ref = brute(p, r, mu, alpha, dmu, dalpha)
    got = fm.clique_information(p, r, mu, alpha, p_fp=PFP, p_f=PF, **TC3)
    v, g = fm.clique_information_and_gradient(p, r, mu, alpha, dmu, dalpha, p_fp=PFP, p_f=PF,
                                              **TC3)
    assert v == pytest.approx(got, rel=1e-13)
    assert abs(got - v_ref) <= 1e-6 * v_ref  # measured: <= 5e-10
    assert np.max(np.abs(g - g_ref)) <= 1e-6 * np.max(np.abs(g_ref))  # measured: <= 6e-8
    tc, err = fm.total_correlation(p, r, mu, alpha, p_fp=PFP, p_f=PF)
    assert 0.0 < tc <= fm.hazard_correlation_bound(r, alpha, p_f=PF)
    assert err < 1e-5 * v_ref  # a conservative estimate: the measured errors are far smaller


@pytest.mark.parametrize(("n", "m", "k", "seed"), _shared_cases())
def test_component_tc_matches_enumeration_of_targets(n, m, k, seed):
    """TC[Z_G | X] = sum_X P(X) D(a(X)) over all 2^M target sets, D from the same closed form:
    checks the quadrature alone (no one-robot terms)."""
    rng = np.random.default_rng(500 + seed)
    p, r, mu, alpha, _, _ = _problem(rng, n, m, k, shared=True)
    c = 1.0 - PFP
    m_u, _ = subsets.work_moments(r, alpha, PF, False)
    pw = subsets.moebius(n) @ m_u
    bits = ((np.arange(1 << m)[:, None] >> np.arange(m)[None, :]) & 1).astype(float)
    prob = np.prod(np.where(bits > 0, p, 1.0 - p), axis=1)
    a = np.exp(bits @ np.log1p(-np.minimum(mu, 1 - 1e-16)).T)  # (2^M, n)
    d, _, _ = ft._d_on_grid([a[:, i] for i in range(n)], pw, m_u[1 << np.arange(n)], c, False)
    exact = float(prob @ d)
    tc, err = ft.component_total_correlation(p, r, mu, alpha, c, PF)
    assert abs(tc - exact) <= 1e-8 * exact  # measured: <= 2e-11
    assert abs(tc - exact) <= err + 1e-15


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 10), k=st.integers(1, 4),
       hard=st.booleans())
def test_shared_pair_matches_brute_force_property(seed, m, k, hard):
    rng = np.random.default_rng(seed)
    p, r, mu, alpha, _, _ = _problem(rng, 2, m, k, shared=True, hard=hard)
    ref = brute(p, r, mu, alpha)
    got = fm.clique_information(p, r, mu, alpha, p_fp=PFP, p_f=PF)
    # 1e-12: the absolute floor of the one-robot quadratures (I can be 1e-8 here)
    assert abs(got - ref) <= 1e-6 * ref + 1e-12


def test_shared_hazard_gradient_matches_finite_differences():
    rng = np.random.default_rng(21)
    for n, m, k in ((2, 40, 6), (3, 12, 3)):
        p, r, mu, alpha, dmu, dalpha = _problem(rng, n, m, k, shared=True)
        mu = np.clip(mu, 0.01, 0.9)
        alpha = np.clip(alpha, 0.01, 0.9)
        dmu = rng.normal(size=dmu.shape)
        dalpha = rng.normal(size=dalpha.shape)
        _, g = fm.clique_information_and_gradient(p, r, mu, alpha, dmu, dalpha, p_fp=PFP,
                                                  p_f=PF, **TC3)
        eps = 1e-5  # at 1e-6 the rounding of the values (about 1e-14) shows
        for i in range(n):
            for d in range(2):
                mp, mm, ap, am = mu.copy(), mu.copy(), alpha.copy(), alpha.copy()
                mp[i] += eps * dmu[i, :, d]
                mm[i] -= eps * dmu[i, :, d]
                ap[i] += eps * dalpha[i, :, d]
                am[i] -= eps * dalpha[i, :, d]
                fd = (fm.clique_information(p, r, mp, ap, p_fp=PFP, p_f=PF, **TC3)
                      - fm.clique_information(p, r, mm, am, p_fp=PFP, p_f=PF, **TC3)
                      ) / (2 * eps)
                assert abs(fd - g[i, d]) <= 1e-6 * max(np.abs(g).max(), 1e-3)


def test_total_correlation_decomposes_over_components():
    """Two pairs, each sharing its own hazard cells: TC is the sum of the pairs' TCs, and the
    4-robot clique is exact (its components have 2 robots)."""
    rng = np.random.default_rng(31)
    m, k = 8, 4
    p, r, mu, alpha, dmu, dalpha = _problem(rng, 4, m, k, shared=True)
    alpha[2:, :2] = 0.0
    alpha[:2, 2:] = 0.0
    dalpha *= (alpha > 0)[..., None]
    comps = ft.shared_hazard_components(alpha)
    assert [list(c) for c in comps] == [[0, 1], [2, 3]]
    tc, _ = fm.total_correlation(p, r, mu, alpha, p_fp=PFP, p_f=PF)
    tc_a, _ = fm.total_correlation(p, r, mu[:2], alpha[:2], p_fp=PFP, p_f=PF)
    tc_b, _ = fm.total_correlation(p, r, mu[2:], alpha[2:], p_fp=PFP, p_f=PF)
    assert tc == pytest.approx(tc_a + tc_b, rel=1e-13)
    v_ref, g_ref = brute(p, r, mu, alpha, dmu, dalpha)
    v, g = fm.clique_information_and_gradient(p, r, mu, alpha, dmu, dalpha, p_fp=PFP, p_f=PF)
    assert abs(v - v_ref) <= 1e-6 * v_ref
    assert np.max(np.abs(g - g_ref)) <= 1e-6 * np.max(np.abs(g_ref))


def test_shared_hazard_information_is_invariant_to_robot_order():
    rng = np.random.default_rng(41)
    p, r, mu, alpha, dmu, dalpha = _problem(rng, 3, 9, 3, shared=True)
    v, g = fm.clique_information_and_gradient(p, r, mu, alpha, dmu, dalpha, p_fp=PFP, p_f=PF,
                                              **TC3)
    for perm in ([2, 0, 1], [1, 0, 2]):
        vp, gp = fm.clique_information_and_gradient(p, r, mu[perm], alpha[perm], dmu[perm],
                                                    dalpha[perm], p_fp=PFP, p_f=PF, **TC3)
        assert vp == pytest.approx(v, rel=1e-9)
        np.testing.assert_allclose(gp, g[perm], rtol=1e-6, atol=1e-9 * np.abs(g).max())


def test_total_correlation_chernoff_cut_and_edges():
    rng = np.random.default_rng(51)
    m, k = 200, 6
    p = np.where(rng.random(m) < 0.9, 0.01, rng.uniform(0.1, 0.99, m))
    mu = rng.uniform(0.0, 0.95, (2, m))
    r = rng.uniform(0.1, 0.9, k)
    alpha = rng.uniform(0.1, 0.9, (2, k))
    c = 1.0 - PFP
    # the cut is active (sum l is about 200); a looser cut changes TC within the bound
    tc, err = ft.component_total_correlation(p, r, mu, alpha, c, PF)
    tc2, err2 = ft.component_total_correlation(p, r, mu, alpha, c, PF, tol=1e-30)
    assert abs(tc - tc2) <= err + err2 + 1e-12 * tc
    assert err < 1e-7 * tc
    # r = 0 on the shared cells: independent failures, TC = 0
    tc0, _ = ft.component_total_correlation(p, np.zeros(k), mu, alpha, c, PF)
    assert abs(tc0) < 1e-14
    # mu = 1 and p in {0, 1}: finite, and matches enumeration
    mu_e = np.array([[1.0, 0.5, 0.0, 0.9], [0.3, 1.0, 0.6, 0.0]])
    p_e = np.array([0.5, 1.0, 0.0, 0.3])
    r_e, al_e = np.array([0.5, 0.2]), np.array([[0.9, 0.4], [0.8, 0.0]])
    got = fm.clique_information(p_e, r_e, mu_e, al_e, p_fp=PFP, p_f=PF)
    assert got == pytest.approx(brute(p_e, r_e, mu_e, al_e), rel=1e-6)
    with np.errstate(all="raise"):
        _, g_mu, g_al = ft.component_total_correlation(p_e, r_e, mu_e, al_e, c, PF, grad=True)[1:]
    assert np.all(np.isfinite(g_mu)) and np.all(np.isfinite(g_al))
    assert g_mu[0, 0] == 0.0 and g_mu[1, 1] == 0.0  # mu = 1: l capped, derivative taken as 0
    with pytest.raises(ValueError, match="alpha: a shared-hazard component"):
        fm.total_correlation(np.full(3, 0.1), np.full(1, 0.5), np.full((4, 3), 0.5),
                             np.full((4, 1), 0.5), p_fp=PFP, p_f=PF)


def test_edge_values_are_finite():
    # mu = 1, p = 0 / 1, p_f = 0 without hazards (q0 = 0), all-zero rows
    p = np.array([[0.0, 1.0, 0.5], [0.3, 0.3, 0.3]])
    mu = np.array([[1.0, 0.5, 0.0], [0.0, 0.0, 0.0]])
    r = np.zeros((2, 1))
    alpha = np.zeros((2, 1))
    for p_f in (0.0, 1e-14, 0.001, 1.0):
        v = fm.reading_information(p, r, mu, alpha, p_fp=PFP, p_f=p_f)
        assert np.all(np.isfinite(v)) and np.all(v >= 0)
        assert v[1] == 0.0 or v[1] < 1e-13
        ref = brute(p[0], r[0], mu[:1], alpha[:1], p_f=p_f)
        assert v[0] == pytest.approx(ref, rel=1e-8, abs=1e-12)


def test_validation():
    p = np.full(3, 0.1)
    r = np.full(2, 0.1)
    mu = np.full((2, 3), 0.5)
    alpha = np.full((2, 2), 0.1)
    kw = dict(p_fp=PFP, p_f=PF)
    with pytest.raises(ValueError, match="p must lie"):
        fm.clique_information(p + 1, r, mu, alpha, **kw)
    with pytest.raises(ValueError, match="mu must"):
        fm.clique_information(p, r, mu * np.nan, alpha, **kw)
    with pytest.raises(ValueError, match="alpha must have one row"):
        fm.clique_information(p, r, mu, alpha[:1], **kw)
    with pytest.raises(ValueError, match="p must have shape"):
        fm.clique_information(p[:2], r, mu, alpha, **kw)
    with pytest.raises(ValueError, match="p_fp"):
        fm.clique_information(p, r, mu, alpha, p_fp=2.0, p_f=PF)
    with pytest.raises(ValueError, match="1 to 6 robots"):
        fm.clique_information(p, r, np.full((7, 3), 0.5), np.full((7, 2), 0.1), **kw)
    with pytest.raises(ValueError, match="p must have the shape"):
        fm.reading_information(np.full((2, 4), 0.1), np.full((2, 2), 0.1), mu, alpha, **kw)
    with pytest.raises(ValueError, match="dmu must have"):
        fm.clique_information_and_gradient(p, r, mu, alpha, np.zeros((2, 3)),
                                           np.zeros((2, 2, 2)), **kw)
    with pytest.raises(ValueError, match="exactly 2 robots"):
        fm.pair_correlation_and_gradient(p, r, mu[:1], alpha[:1], np.zeros((1, 3, 2)),
                                         np.zeros((1, 2, 2)), **kw)


# ---- the certificate for components fm does not compute (factored_tc_bound) --------------


def test_chi_square_identity_matches_the_direct_sum():
    """chi^2(P_x(Z) || prod_i P_x(z_i)) = sum_{|T| >= 2} c_T^2 prod_T gamma_i, and TC(x) <=
    log(1 + chi^2), at fixed a, against the sum over all readings and working sets."""
    rng = np.random.default_rng(900)
    c = 1.0 - PFP
    for n in (2, 3, 4):
        _, r, _, alpha, _, _ = _problem(rng, n, 4, 3, shared=True)
        m_u, _ = subsets.work_moments(r, alpha, PF, False)
        pw = subsets.moebius(n) @ m_u
        m1 = m_u[1 << np.arange(n)]
        mem = subsets.members(n)
        b = 1.0 - c * rng.uniform(0.0, 1.0, n)
        pz = np.array([sum(pw[w] * np.prod(np.where(mem[z] > 0, mem[w] * b, 1 - mem[w] * b))
                           for w in range(1 << n)) for z in range(1 << n)])
        qz = np.prod(np.where(mem > 0, m1 * b, 1 - m1 * b), axis=1)
        chi = float(np.sum(pz**2 / qz) - 1.0)
        assert tb.chi_square(b, pw, m1) == pytest.approx(chi, rel=1e-10)
        d, _, _ = ft._d_on_grid([np.array([(1 - bi) / c]) for bi in b], pw, m1, c, False)
        assert float(pz @ np.log(pz / qz)) == pytest.approx(float(d[0]), rel=1e-10)
        assert float(d[0]) <= np.log1p(chi)


@pytest.mark.parametrize("n", [2, 3, 4])
@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("hard", [True, False])
def test_certificate_bounds_the_omitted_tc(n, seed, hard):
    """With TC omitted (TC_MAX_ROBOTS = 1), L <= I <= L + B against enumeration; measured on
    these stress cases B / TC is 3 - 250 (the real paper-world states: README)."""
    rng = np.random.default_rng(950 + 10 * n + seed)
    p, r, mu, alpha, _, _ = _problem(rng, n, 9, 3, shared=True, hard=hard)
    ref = brute(p, r, mu, alpha)
    low, bound = fm.clique_information_with_bound(p, r, mu, alpha, p_fp=PFP, p_f=PF,
                                                  tc_max_robots=1)
    assert low == fm.clique_information(p, r, mu, alpha, p_fp=PFP, p_f=PF, tc_max_robots=1)
    assert low <= ref + 1e-12
    assert ref <= low + bound + 1e-12
    assert bound > 0.0


def test_certificate_is_zero_when_nothing_is_omitted_and_tight_for_rare_failures():
    rng = np.random.default_rng(990)
    p, r, mu, alpha, _, _ = _problem(rng, 2, 8, 3, shared=True)
    value, bound = fm.clique_information_with_bound(p, r, mu, alpha, p_fp=PFP, p_f=PF)
    assert bound == 0.0 and value == fm.clique_information(p, r, mu, alpha, p_fp=PFP, p_f=PF)
    # weak, rare shared hazards (the common case): the certificate is orders of magnitude
    # below TC[W] and above the true TC
    c = 1.0 - PFP
    p, r, mu, alpha, _, _ = _problem(rng, 3, 9, 3, shared=True, hard=False)
    r, alpha = r * 0.02, alpha * 0.1
    tc, _ = fm.total_correlation(p, r, mu, alpha, p_fp=PFP, p_f=PF)
    bound = tb.component_tc_bound(p, r, mu, alpha, c, PF)
    assert tc <= bound <= 1e-2 * fm.hazard_correlation_bound(r, alpha, p_f=PF)
    # a robot that surely fails (alpha = r = 1) drops out, bounded by its reading's entropy
    r2, alpha2 = np.append(r, 1.0), np.hstack([alpha, [[1.0], [0.0], [0.0]]])
    sure = tb.component_tc_bound(p, r2, mu, alpha2, c, PF)
    rest = tb.component_tc_bound(p, r2, mu[1:], alpha2[1:], c, PF)
    assert np.isfinite(sure) and rest <= sure <= rest + 1e-250
    # robots that surely work (r = 0, p_f = 0: m = 1) carry no correlation: 0, not NaN
    with np.errstate(all="raise"):
        assert tb.component_tc_bound(np.array([0.3]), np.array([0.0]), np.full((3, 1), 0.5),
                                     np.full((3, 1), 0.5), c, 0.0) == 0.0


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), k=st.integers(1, 4), mu_max=st.floats(0.0, 1.0))
def test_gamma_moment_bound_is_an_upper_bound(seed, k, mu_max):
    """E[gamma^k] <= the Chernoff/Riemann bound, against enumeration of 2^M target sets
    (mu up to 1, p in {0, 1} included)."""
    rng = np.random.default_rng(seed)
    m_cells = 8
    p = rng.choice([0.0, 1.0, 0.5, 0.05, 0.9], m_cells)
    mu = rng.uniform(0.0, mu_max, m_cells) * (rng.random(m_cells) < 0.8)
    w, c = float(rng.uniform(0.5, 0.9999)), 1.0 - PFP
    bits = ((np.arange(1 << m_cells)[:, None] >> np.arange(m_cells)[None, :]) & 1) > 0
    prob = np.prod(np.where(bits, p, 1.0 - p), axis=1)
    a = np.prod(np.where(bits, 1.0 - mu, 1.0), axis=1)
    b = 1.0 - c * a
    exact = float(prob @ (b / (w * (1.0 - w * b))) ** k)
    got = tb.gamma_moment_bound(p, mu, w, c, 4)[k]
    assert exact <= got * (1 + 1e-12)


@pytest.mark.parametrize("p_fp", [1e-9, 1e-6, 1e-3, 0.3])
@pytest.mark.parametrize("p_f", [1e-12, 1e-6, 0.1])
def test_information_is_exact_for_small_and_large_model_constants(p_fp, p_f):
    """The one-robot rules at small p_fp (c -> 1: the Abel-Plana integral's range grows like
    1 / p_fp; a fixed range lost 1.5e-4 nats at p_fp = 1e-6) and near the q0 -> 0 switch."""
    rng = np.random.default_rng(int(1e3 * p_f) + int(1e9 * p_fp) % 1000)
    for n in (1, 2, 3):
        p, r, mu, alpha, _, _ = _problem(rng, n, 7, 2, shared=False)
        ref = brute(p, r, mu, alpha, p_fp=p_fp, p_f=p_f)
        got = fm.clique_information(p, r, mu, alpha, p_fp=p_fp, p_f=p_f)
        assert got == pytest.approx(ref, rel=1e-8, abs=1e-13)  # measured: <= 9e-10
