"""Tests for ``hazard_search_env.beliefs.exact.rfs`` against independent brute force (itertools,
dicts)."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hazard_search_env.beliefs.exact import rfs
from hazard_search_env.beliefs.exact.rfs import RFSDistribution
from hazard_search_env.core import likelihood
from hazard_search_env.core import sets as set_enum

# ---------------------------------------------------------------------------------------------
# brute-force helpers (no use of the implementation under test)
# ---------------------------------------------------------------------------------------------


def bf_sets(m: int, k: int) -> list[tuple[int, ...]]:
    """All sets of at most k of m labels, by size then lexicographically."""
    return [c for s in range(k + 1) for c in itertools.combinations(range(m), s)]


def bf_array(m: int, k: int) -> np.ndarray:
    rows = [list(c) + [-1] * (k - len(c)) for c in bf_sets(m, k)]
    return np.array(rows, dtype=np.intp).reshape(len(rows), k)


def as_dict(d: RFSDistribution) -> dict[frozenset, float]:
    return {
        frozenset(int(x) for x in row if x >= 0): float(p)
        for row, p in zip(d.sets, d.probs, strict=True)
    }


def from_dict(table: dict[frozenset, float], m: int, k: int) -> np.ndarray:
    """Probabilities in brute-force canonical order."""
    return np.array([table.get(frozenset(c), 0.0) for c in bf_sets(m, k)])


def random_dist(rng, m: int, k: int, zeros: bool = False) -> RFSDistribution:
    p = rng.random(rfs.n_sets(m, k)) + 0.05
    if zeros:
        p[rng.random(p.size) < 0.3] = 0.0
    return RFSDistribution(rfs.enumerate_sets(m, k), p / p.sum())


def bf_detection(m, k, mu_i, z_i, p_fp):
    out = []
    for c in bf_sets(m, k):
        q = 1.0 - p_fp
        for j in c:
            q *= 1.0 - mu_i[j]
        out.append(q if z_i == 0 else 1.0 - q)
    return np.array(out)


def bf_survival(m, k, alpha_i, f_i, p_f):
    return bf_detection(m, k, alpha_i, f_i, p_f)


def bf_relabel(table: dict, mapping) -> dict:
    """Push mass through a label map (mapping[l] is the new label, None drops it)."""
    out: dict = {}
    for x, p in table.items():
        y = frozenset(mapping[j] for j in x if mapping[j] is not None)
        out[y] = out.get(y, 0.0) + p
    return out


def bf_add_cell(table: dict, new: int, k: int) -> dict:
    """Alg. 3 on a dict."""
    out: dict = {}
    for x, p in table.items():
        if len(x) < k:
            out[x] = out.get(x, 0.0) + p / 2
            y = x | {new}
            out[y] = out.get(y, 0.0) + p / 2
        else:
            out[x] = out.get(x, 0.0) + p
    return out


# ---------------------------------------------------------------------------------------------
# enumeration and ranking
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("m,k", [(0, 0), (0, 2), (1, 1), (5, 0), (5, 3), (6, 6), (3, 5), (9, 4)])
def test_enumerate_sets_matches_itertools(m, k):
    sets = rfs.enumerate_sets(m, k)
    assert sets.dtype == np.intp
    np.testing.assert_array_equal(sets, bf_array(m, k))
    assert rfs.n_sets(m, k) == len(bf_sets(m, k))
    np.testing.assert_array_equal(rfs.set_index(sets, m, k), np.arange(len(sets)))


def test_enumerate_large_counts():
    expected = {16: 2517, 32: 41449, 48: 213053, 64: 679121}
    for m, count in expected.items():
        assert rfs.n_sets(m, 4) == count
    set_enum._CACHE.pop((64, 4), None)  # force a fresh build (unless a live distribution holds it)
    set_enum._ALIVE_BY_KEY.pop((64, 4), None)
    sets = rfs.enumerate_sets(64, 4)  # speed is measured in benchmarks/bench_filters.py
    assert sets.shape == (679121, 4)
    # spot-check rows against the brute-force rank: sizes change at C-sum offsets
    assert list(sets[1 + 64]) == [0, 1, -1, -1]
    assert list(sets[-1]) == [60, 61, 62, 63]
    assert not sets.flags.writeable


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 12), st.integers(0, 5), st.data())
def test_set_index_ranks_random_subsets(m, k, data):
    lst = bf_sets(m, k)
    picks = data.draw(st.lists(st.integers(0, len(lst) - 1), min_size=1, max_size=20))
    rows = np.array([list(lst[i]) + [-1] * (k - len(lst[i])) for i in picks], dtype=np.intp)
    rows = rows.reshape(len(picks), k)
    np.testing.assert_array_equal(rfs.set_index(rows, m, k), picks)


def test_set_index_inverse_on_shuffled_rows():
    rng = np.random.default_rng(1)
    sets = rfs.enumerate_sets(20, 4)
    perm = rng.permutation(len(sets))
    np.testing.assert_array_equal(rfs.set_index(sets[perm], 20, 4), perm)


# ---------------------------------------------------------------------------------------------
# likelihoods (eqs. 2, 3, 5, 6)
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("z", [0, 1])
def test_detection_likelihood_brute_force(z):
    rng = np.random.default_rng(2)
    m, k, p_fp = 7, 3, 0.03
    mu = rng.random(m)
    mu[2] = 0.0
    ref = bf_detection(m, k, mu, z, p_fp)
    canon = rfs.enumerate_sets(m, k)
    np.testing.assert_allclose(rfs.detection_likelihood(canon, mu, z, p_fp), ref, rtol=1e-13)
    # a non-canonical (copied, shuffled) set array takes the generic path
    perm = rng.permutation(len(canon))
    got = rfs.detection_likelihood(np.array(canon)[perm], mu, z, p_fp)
    np.testing.assert_allclose(got, ref[perm], rtol=1e-13)
    logl = rfs.detection_likelihood(canon, mu, z, p_fp, log=True)
    np.testing.assert_allclose(logl, np.log(ref), rtol=1e-12)


@pytest.mark.parametrize("f", [0, 1])
def test_survival_likelihood_brute_force(f):
    rng = np.random.default_rng(3)
    m, k, p_f = 6, 2, 0.001
    alpha = rng.random(m) * 0.9
    ref = bf_survival(m, k, alpha, f, p_f)
    got = rfs.survival_likelihood(rfs.enumerate_sets(m, k), alpha, f, p_f)
    np.testing.assert_allclose(got, ref, rtol=1e-13)


def test_joint_likelihoods_brute_force_with_failures():
    rng = np.random.default_rng(4)
    m, k, n, p_fp, p_f = 6, 3, 5, 0.01, 0.002
    mu = rng.random((n, m)) * (rng.random((n, m)) < 0.6)
    alpha = rng.random((n, m)) * 0.5
    z = np.array([1, 0, 0, 1, 0])
    alive = np.array([True, True, False, True, True])
    ref = np.ones(rfs.n_sets(m, k))
    for i in range(n):
        if alive[i]:  # a failed robot reads z = 0 with probability 1: factor 1
            ref = ref * bf_detection(m, k, mu[i], z[i], p_fp)
    sets = rfs.enumerate_sets(m, k)
    got = rfs.joint_detection_likelihood(sets, mu, z, p_fp, alive)
    np.testing.assert_allclose(got, ref, rtol=1e-12)
    got_log = rfs.joint_detection_likelihood(np.array(sets), mu, z, p_fp, alive, log=True)
    np.testing.assert_allclose(got_log, np.log(ref), rtol=1e-12)
    f = (~alive).astype(int)
    ref_h = np.ones(rfs.n_sets(m, k))
    for i in range(n):
        ref_h = ref_h * bf_survival(m, k, alpha[i], f[i], p_f)
    np.testing.assert_allclose(rfs.joint_survival_likelihood(sets, alpha, f, p_f), ref_h)


def test_joint_likelihood_many_robots_does_not_underflow():
    rng = np.random.default_rng(5)
    m, k, n = 5, 2, 3000
    mu = rng.random((n, m)) * 0.3
    z = (rng.random(n) < 0.3).astype(int)
    sets = rfs.enumerate_sets(m, k)
    logl = rfs.joint_detection_likelihood(sets, mu, z, 0.01, log=True)
    assert np.all(np.isfinite(logl))
    # independent: sum of the single-robot brute-force logs, term by term (math.fsum)
    per = np.array([np.log(bf_detection(m, k, mu[i], z[i], 0.01)) for i in range(n)])
    ref = np.array([math.fsum(col) for col in per.T])
    np.testing.assert_allclose(logl, ref, rtol=1e-10)
    assert np.all(rfs.joint_detection_likelihood(sets, mu, z, 0.01) == 0.0)  # linear underflows
    d = RFSDistribution.uniform_prior(m, k)
    d.update_detections(mu, z, 0.01)
    expected = np.exp(ref - ref.max()) * RFSDistribution.uniform_prior(m, k).probs
    np.testing.assert_allclose(d.probs, expected / expected.sum(), atol=1e-12)


# ---------------------------------------------------------------------------------------------
# Bayes update (eqs. 9-13, Theorem 1)
# ---------------------------------------------------------------------------------------------


def test_one_robot_two_cells_by_hand():
    # m = 2, k = 2, uniform-cardinality prior: phi(∅) = 1/3, phi({0}) = phi({1}) = 1/6,
    # phi({0,1}) = 1/3.  mu = (0.8, 0.2), p_fp = 0.1, z = 1.
    # P(z=0 | X) = 0.9, 0.9*0.2 = 0.18, 0.9*0.8 = 0.72, 0.9*0.2*0.8 = 0.144
    # P(z=1 | X) = 0.1, 0.82, 0.28, 0.856; prior*L (x6) = 0.2, 0.82, 0.28, 1.712 (sum 3.012)
    # posterior = (50, 205, 70, 428) / 753
    d = RFSDistribution.uniform_prior(2, 2)
    np.testing.assert_allclose(d.probs, [1 / 3, 1 / 6, 1 / 6, 1 / 3])
    lik = rfs.detection_likelihood(d.sets, [0.8, 0.2], 1, 0.1)
    np.testing.assert_allclose(lik, [0.1, 0.82, 0.28, 0.856], rtol=1e-14)
    log_ev = d.update(lik)
    np.testing.assert_allclose(d.probs, np.array([50, 205, 70, 428]) / 753, rtol=1e-14)
    np.testing.assert_allclose(log_ev, np.log(3.012 / 6), rtol=1e-14)
    np.testing.assert_allclose(d.occupancy(), [633 / 753, 498 / 753], rtol=1e-14)
    np.testing.assert_allclose(d.cardinality(), [50 / 753, 275 / 753, 428 / 753], rtol=1e-14)


def test_update_local_equals_full_update():
    rng = np.random.default_rng(6)
    m, k, p_fp = 8, 3, 0.02
    d = random_dist(rng, m, k)
    cells = np.array([1, 4, 5, 7])
    mu = np.zeros(m)
    mu[cells] = rng.random(cells.size)
    for z in (0, 1):
        full = d.copy()
        full.update(bf_detection(m, k, mu, z, p_fp))
        local = d.copy()
        f_m = cells.size
        lik_v = bf_detection(f_m, min(k, f_m), mu[cells], z, p_fp)
        local.update_local(cells, lik_v)
        np.testing.assert_allclose(local.probs, full.probs, atol=1e-14, rtol=1e-12)


def test_project_matches_brute_force():
    rng = np.random.default_rng(7)
    m, k = 7, 3
    d = random_dist(rng, m, k, zeros=True)
    for cells in ([0, 2, 3, 6], [5, 1], [3], [], list(range(7))):
        mapping = {j: None for j in range(m)}
        for i, c in enumerate(cells):
            mapping[c] = i
        ref = bf_relabel(as_dict(d), mapping)
        proj = d.project(cells)
        f_k = min(k, len(cells))
        assert proj.n_cells == len(cells) and proj.max_size == f_k
        np.testing.assert_allclose(proj.probs, from_dict(ref, len(cells), f_k), atol=1e-15)
        idx = d.projection_index(cells)
        for row, i in zip(d.sets, idx, strict=True):
            v = sorted(mapping[j] for j in row if j >= 0 and mapping[j] is not None)
            assert list(proj.sets[i][proj.sets[i] >= 0]) == v


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 8), st.permutations(list(range(6))))
def test_sequential_updates_in_any_order_equal_batch(seed, m, order):
    rng = np.random.default_rng(seed)
    k = min(3, m)
    n = 6
    mu = rng.random((n, m)) * (rng.random((n, m)) < 0.7)
    z = rng.integers(0, 2, n)
    prior = RFSDistribution.uniform_prior(m, k)
    seq = prior.copy()
    for i in order:
        seq.update(bf_detection(m, k, mu[i], z[i], 0.05))
    logs = sum(np.log(bf_detection(m, k, mu[i], z[i], 0.05)) for i in range(n))
    batch = prior.copy()
    batch.update_log(logs)
    np.testing.assert_allclose(seq.probs, batch.probs, atol=1e-12)
    # eq. (11) by hand: prior * prod of likelihoods, normalized
    post = prior.probs * np.exp(logs)
    np.testing.assert_allclose(batch.probs, post / post.sum(), atol=1e-12)


def test_ten_thousand_updates_numerics():
    rng = np.random.default_rng(8)
    m, k, p_fp, n_up = 6, 3, 0.01, 10_000
    prior = RFSDistribution.uniform_prior(m, k)
    d = prior.copy()
    total_log = np.zeros(d.n_sets)
    sets = d.sets
    for _ in range(n_up):
        mu = np.zeros((1, m))
        cells = rng.choice(m, size=3, replace=False)
        mu[0, cells] = rng.random(3) * 0.3
        z = [int(rng.random() < 0.3)]
        ll = rfs.joint_detection_likelihood(sets, mu, z, p_fp, log=True)
        total_log += ll
        d.update(np.exp(ll))
        assert np.all(np.isfinite(d.probs)) and np.all(d.probs >= 0)
    assert abs(d.probs.sum() - 1.0) < 1e-9
    batch = prior.copy()
    batch.update_log(total_log)
    np.testing.assert_allclose(d.probs, batch.probs, atol=1e-9)


def test_update_tiny_likelihood_scale_is_exact():
    d = RFSDistribution.uniform_prior(3, 2)
    lik = np.linspace(1, 2, d.n_sets) * 1e-305  # prior * lik would be subnormal
    d.update(lik)
    ref = np.linspace(1, 2, d.n_sets) * RFSDistribution.uniform_prior(3, 2).probs
    np.testing.assert_allclose(d.probs, ref / ref.sum(), rtol=1e-12)


# ---------------------------------------------------------------------------------------------
# statistics (eq. 14)
# ---------------------------------------------------------------------------------------------


def test_occupancy_cardinality_entropy_brute_force():
    rng = np.random.default_rng(9)
    m, k = 7, 3
    d = random_dist(rng, m, k, zeros=True)
    table = as_dict(d)
    occ = [sum(p for x, p in table.items() if j in x) for j in range(m)]
    np.testing.assert_allclose(d.occupancy(), occ, rtol=1e-13)
    card = [sum(p for x, p in table.items() if len(x) == n) for n in range(k + 1)]
    np.testing.assert_allclose(d.cardinality(), card, rtol=1e-13)
    np.testing.assert_allclose(d.expected_cardinality(), sum(n * c for n, c in enumerate(card)))
    ent = -sum(p * math.log(p) for p in table.values() if p > 0)
    np.testing.assert_allclose(d.entropy(), ent, rtol=1e-13)
    best = max(table, key=table.get)
    assert list(d.map_set()) == sorted(best)


def test_uniform_priors():
    m, k = 6, 3
    card = RFSDistribution.uniform_prior(m, k)
    np.testing.assert_allclose(card.cardinality(), np.full(k + 1, 0.25))
    for n, c in enumerate(bf_sets(m, k)):
        assert card.probs[n] == pytest.approx(0.25 / math.comb(m, len(c)))
    flat = RFSDistribution.uniform_prior(m, k, kind="sets")
    np.testing.assert_allclose(flat.probs, 1.0 / rfs.n_sets(m, k))
    weighted = RFSDistribution.uniform_prior(m, k, kind=[1, 1, 2, 0])
    np.testing.assert_allclose(weighted.cardinality(), [0.25, 0.25, 0.5, 0.0])
    # 64 cells / 4 targets: a uniform prior over sets puts most mass on 4 targets
    assert RFSDistribution.uniform_prior(64, 4, kind="sets").cardinality()[4] > 0.9


def test_constructor_reorders_and_copy_is_independent():
    rng = np.random.default_rng(10)
    m, k = 5, 2
    sets = bf_array(m, k)
    p = rng.random(len(sets))
    p /= p.sum()
    perm = rng.permutation(len(sets))
    d = RFSDistribution(sets[perm], p[perm])
    assert d.n_cells == m and d.max_size == k
    np.testing.assert_allclose(d.probs, p, rtol=1e-15)
    c = d.copy()
    c.update(np.linspace(0.1, 1, len(sets)))
    np.testing.assert_allclose(d.probs, p, rtol=1e-15)


# ---------------------------------------------------------------------------------------------
# changes of the cells (Alg. 3 / 4, split, merge)
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("m,k", [(4, 2), (5, 3), (3, 3)])
def test_add_and_remove_cell_brute_force(m, k):
    rng = np.random.default_rng(11)
    d = random_dist(rng, m, k, zeros=True)
    added = d.add_cell()
    assert added.n_cells == m + 1 and added.max_size == k
    ref = bf_add_cell(as_dict(d), m, k)
    np.testing.assert_allclose(added.probs, from_dict(ref, m + 1, k), atol=1e-16)
    assert added.probs.sum() == pytest.approx(1.0, abs=1e-14)
    back = added.remove_cell(m)
    np.testing.assert_allclose(back.probs, d.probs, atol=1e-16)
    for j in range(m):
        removed = d.remove_cell(j)
        mapping = {i: (None if i == j else i - (i > j)) for i in range(m)}
        ref = bf_relabel(as_dict(d), mapping)
        assert removed.n_cells == m - 1 and removed.max_size == k
        np.testing.assert_allclose(removed.probs, from_dict(ref, m - 1, k), atol=1e-16)
        assert removed.probs.sum() == pytest.approx(1.0, abs=1e-14)


def test_paper_split_is_symmetrized_sequential_alg3():
    rng = np.random.default_rng(12)
    m, k, c, j = 4, 3, 3, 1
    d = random_dist(rng, m, k)
    # Alg. 4 then Alg. 3 once per child, averaged over the c! orders of the children
    base = bf_relabel(as_dict(d), {i: (None if i == j else i - (i > j)) for i in range(m)})
    children = list(range(m - 1, m - 1 + c))
    avg: dict = {}
    orders = list(itertools.permutations(children))
    for order in orders:
        t = base
        for ch in order:
            t = bf_add_cell(t, ch, k)
        for x, p in t.items():
            avg[x] = avg.get(x, 0.0) + p / len(orders)
    split = d.split_cell(j, n_children=c, rule="paper")
    assert split.n_cells == m - 1 + c
    np.testing.assert_allclose(split.probs, from_dict(avg, m - 1 + c, k), atol=1e-15)
    occ = split.occupancy()[children]
    np.testing.assert_allclose(occ, occ[0], rtol=1e-13)
    assert split.probs.sum() == pytest.approx(1.0, abs=1e-14)


@pytest.mark.parametrize("m,k,c,share", [(5, 3, 4, 0.05), (4, 2, 4, 0.2), (3, 4, 2, 0.1)])
def test_conserving_split_brute_force(m, k, c, share):
    rng = np.random.default_rng(13)
    d = random_dist(rng, m, k, zeros=True)
    j = 1
    split = d.split_cell(j, n_children=c, rule="conserving", multi_share=share)
    new_m = m - 1 + c
    children = list(range(m - 1, new_m))
    relabel = {i: i - (i > j) for i in range(m) if i != j}
    ref: dict = {}
    for x, p in as_dict(d).items():
        v = frozenset(relabel[i] for i in x if i != j)
        if j not in x:
            ref[v] = ref.get(v, 0.0) + p
            continue
        multi = [
            frozenset(a)
            for size in range(2, min(c, k - len(v)) + 1)
            for a in itertools.combinations(children, size)
        ]
        single_share = (1.0 - share) if multi else 1.0
        for ch in children:
            y = v | {ch}
            ref[y] = ref.get(y, 0.0) + p * single_share / c
        for a in multi:
            ref[v | a] = ref.get(v | a, 0.0) + p * share / len(multi)
    np.testing.assert_allclose(split.probs, from_dict(ref, new_m, k), atol=1e-16)
    # the parent region keeps its occupancy: P(any child in X) == phi(j in X) before
    any_child = sum(p for x, p in as_dict(split).items() if x & set(children))
    assert any_child == pytest.approx(d.occupancy()[j], abs=1e-14)
    assert split.probs.sum() == pytest.approx(1.0, abs=1e-14)
    # merging the children back restores the original (j now the last label)
    merged = split.merge_cells(children)
    order = [i for i in range(m) if i != j] + [j]
    np.testing.assert_allclose(merged.occupancy(), d.occupancy()[order], atol=1e-14)
    expected = bf_relabel(as_dict(d), {old: new for new, old in enumerate(order)})
    np.testing.assert_allclose(merged.probs, from_dict(expected, m, k), atol=1e-15)


def test_merge_cells_brute_force():
    rng = np.random.default_rng(14)
    m, k = 7, 3
    d = random_dist(rng, m, k, zeros=True)
    children = [5, 1, 3]
    merged = d.merge_cells(children)
    new_m = m - len(children) + 1
    assert merged.n_cells == new_m and merged.max_size == k
    rest = [i for i in range(m) if i not in children]
    mapping = {i: rest.index(i) if i in rest else new_m - 1 for i in range(m)}
    ref = bf_relabel(as_dict(d), mapping)
    np.testing.assert_allclose(merged.probs, from_dict(ref, new_m, k), atol=1e-16)
    assert merged.probs.sum() == pytest.approx(1.0, abs=1e-14)
    # a set with a single child maps to the same set with the parent in its place
    x = np.array([0, 3, -1])
    y = np.array([0, new_m - 1, -1])
    i_old = rfs.set_index(x[None], m, k)[0]
    i_new = rfs.set_index(y[None], new_m, k)[0]
    contributors = [
        p for s, p in as_dict(d).items() if s - set(children) == {0} and s & set(children)
    ]
    assert merged.probs[i_new] == pytest.approx(sum(contributors), abs=1e-15)
    assert d.probs[i_old] in contributors


def test_split_weights_conserve_mass():
    for rule in ("paper", "conserving"):
        for k in range(5):
            for c in range(1, 5):
                w = rfs.split_weights(k, c, rule)
                for s in range(k + (rule == "paper")):
                    total = sum(math.comb(c, a) * w[s, a] for a in range(min(c, k - s) + 1))
                    assert total == pytest.approx(1.0, abs=1e-14)


# ---------------------------------------------------------------------------------------------
# bad input
# ---------------------------------------------------------------------------------------------


def test_bad_input_raises_naming_argument():
    with pytest.raises(ValueError, match="max_size"):
        RFSDistribution.uniform_prior(5, -1)
    with pytest.raises(ValueError, match="max_size"):
        rfs.enumerate_sets(5, -1)
    with pytest.raises(ValueError, match="n_cells"):
        rfs.enumerate_sets(2.5, 1)
    sets = rfs.enumerate_sets(3, 2)
    good = np.full(len(sets), 1.0 / len(sets))
    bad_sets = np.array(sets)
    bad_sets[3, 0] = 7
    with pytest.raises(ValueError, match="sets"):
        RFSDistribution(bad_sets, good, n_cells=3)
    with pytest.raises(ValueError, match="probs"):
        RFSDistribution(sets, np.where(np.arange(len(sets)) == 0, np.nan, good))
    with pytest.raises(ValueError, match="probs"):
        RFSDistribution(sets, good * 1.1)
    with pytest.raises(ValueError, match="probs"):
        RFSDistribution(sets, good[:-1])
    with pytest.raises(ValueError, match="probs"):
        RFSDistribution(sets, -good)
    with pytest.raises(ValueError, match="sets"):
        RFSDistribution(sets[:-1], good[:-1] / good[:-1].sum(), n_cells=3)
    with pytest.raises(ValueError, match="sets"):
        RFSDistribution(sets[:, :1], good)
    with pytest.raises(ValueError, match="sets"):
        RFSDistribution(np.array(sets)[[0, 0, 1, 2, 3, 4, 5]], good, n_cells=3)
    d = RFSDistribution(sets, good)
    before = d.probs.copy()
    with pytest.raises(ValueError, match="zero everywhere"):
        d.update(np.zeros(len(sets)))
    prior_zero = RFSDistribution(sets, np.r_[1.0, np.zeros(len(sets) - 1)])
    with pytest.raises(ValueError, match="likelihood is zero"):
        prior_zero.update(np.r_[0.0, np.ones(len(sets) - 1)])
    with pytest.raises(ValueError, match="likelihood"):
        d.update(np.full(len(sets), np.nan))
    with pytest.raises(ValueError, match="likelihood"):
        d.update(-np.ones(len(sets)))
    with pytest.raises(ValueError, match="likelihood"):
        d.update(np.ones(len(sets) + 1))
    with pytest.raises(ValueError, match="log_likelihood"):
        d.update_log(np.full(len(sets), -np.inf))
    np.testing.assert_array_equal(d.probs, before)
    with pytest.raises(ValueError, match="mu"):
        rfs.joint_detection_likelihood(sets, np.ones((2, 4)) * 0.5, [0, 1], 0.01)
    with pytest.raises(ValueError, match="mu"):
        rfs.joint_detection_likelihood(sets, np.full((2, 3), 1.5), [0, 1], 0.01)
    with pytest.raises(ValueError, match="z"):
        rfs.joint_detection_likelihood(sets, np.zeros((2, 3)), [0, 2], 0.01)
    with pytest.raises(ValueError, match="z"):
        rfs.joint_detection_likelihood(sets, np.zeros((2, 3)), [1, 0], 0.01, [False, True])
    with pytest.raises(ValueError, match="p_fp"):
        rfs.joint_detection_likelihood(sets, np.zeros((2, 3)), [0, 1], 1.5)
    with pytest.raises(ValueError, match="alpha"):
        rfs.joint_survival_likelihood(sets, np.full((1, 3), np.nan), [0], 0.01)
    with pytest.raises(ValueError, match="cells"):
        d.project([0, 3])
    with pytest.raises(ValueError, match="cells"):
        d.project([1, 1])
    with pytest.raises(ValueError, match="j"):
        d.remove_cell(3)
    with pytest.raises(ValueError, match="rule"):
        d.split_cell(0, rule="bogus")
    with pytest.raises(ValueError, match="multi_share"):
        d.split_cell(0, rule="conserving", multi_share=2.0)
    with pytest.raises(ValueError, match="children_labels"):
        d.merge_cells([0, 5])
    with pytest.raises(ValueError, match="kind"):
        RFSDistribution.uniform_prior(3, 2, kind="bogus")
    with pytest.raises(ValueError, match="likelihood"):
        d.update_local([0, 1], np.ones(3))


def test_update_extreme_scales_and_log_support():
    d = RFSDistribution.uniform_prior(3, 2)
    prior = d.probs.copy()
    lik = np.linspace(1, 2, d.n_sets) * 1e300  # prior . lik would overflow a naive dot
    lik[0] = 1.7e308
    d.update(lik)
    ref = lik / 1e300 * prior
    np.testing.assert_allclose(d.probs, ref / ref.sum(), rtol=1e-12)
    with pytest.raises(ValueError, match="likelihood must be finite"):
        d.update(np.r_[np.inf, np.ones(d.n_sets - 1)])
    # the log-likelihood peaks on a zero-prior set, far above the support
    p = np.r_[0.0, np.full(d.n_sets - 1, 1.0 / (d.n_sets - 1))]
    e = RFSDistribution(d.sets, p)
    ll = np.r_[0.0, np.linspace(-2000.0, -2001.0, d.n_sets - 1)]
    log_ev = e.update_log(ll)
    ref = np.r_[0.0, np.exp(ll[1:] + 2000.0)]
    np.testing.assert_allclose(e.probs, ref / ref.sum(), rtol=1e-12)
    np.testing.assert_allclose(log_ev, -2000.0 + np.log(np.mean(ref[1:])), rtol=1e-12)


def test_marginal_map_picks_the_most_probable_cardinality_first():
    sets = rfs.enumerate_sets(4, 1)  # {}, {0}, {1}, {2}, {3}
    d = rfs.RFSDistribution(sets, np.array([0.3, 0.2, 0.2, 0.15, 0.15]))
    np.testing.assert_array_equal(d.map_set(), [])  # the joint MAP is the empty set ...
    np.testing.assert_array_equal(d.marginal_map_set(), [0])  # ... but P(|X| = 1) = 0.7
    # brute force over all sets of the argmax cardinality
    d2 = rfs.RFSDistribution.uniform_prior(5, 2)
    d2.update(np.linspace(0.1, 1.0, d2.n_sets))
    card = d2.cardinality()
    n = int(np.argmax(card))
    rows = zip(d2.sets, d2.probs, strict=True)
    best = max((p, tuple(r[r >= 0])) for r, p in rows if (r >= 0).sum() == n)
    np.testing.assert_array_equal(d2.marginal_map_set(), best[1])


def test_pickle_round_trip_keeps_the_canonical_sets():
    import pickle

    d = RFSDistribution.uniform_prior(6, 2)
    d.update(np.linspace(0.5, 1.0, d.n_sets))
    e = pickle.loads(pickle.dumps(d))
    assert e.sets is rfs.enumerate_sets(6, 2)  # the shared canonical array, not a copy
    np.testing.assert_array_equal(e.probs, d.probs)
    mu = np.array([[0.3, 0.0, 0.2, 0.0, 0.1, 0.0]])
    np.testing.assert_array_equal(rfs.joint_detection_likelihood(e.sets, mu, [1], 0.01),
                                  rfs.joint_detection_likelihood(d.sets, mu, [1], 0.01))


@pytest.mark.parametrize("m, k", [(16, 4), (22, 4), (64, 2), (9, 3)])
@pytest.mark.parametrize("n_col", [1, 3])
def test_log_sums_plan_and_gather_paths_agree_bit_for_bit(monkeypatch, m, k, n_col):
    """The canonical set sums take the slice plan or a column gather depending on size; both
    must give the same bits, and equal the brute-force sum within rounding."""
    sets = rfs.enumerate_sets(m, k)
    rng = np.random.default_rng(m * 10 + k)
    tables = np.log1p(-rng.uniform(0.0, 0.9, (n_col, m)))
    tables[:, rng.integers(0, m)] = 0.0  # cells outside a footprint contribute exactly 0
    init = rng.uniform(-0.1, 0.0, n_col)
    monkeypatch.setattr(likelihood, "_GATHER_PER_PLAN_STEP", 0)  # always the plan
    plan = likelihood._log_sums(sets, tables, init)
    monkeypatch.setattr(likelihood, "_GATHER_PER_PLAN_STEP", 10**12)  # always the gather
    gather = likelihood._log_sums(sets, tables, init)
    np.testing.assert_array_equal(plan, gather)
    padded = np.concatenate([tables, np.zeros((n_col, 1))], axis=1)
    brute = init[:, None] + padded[:, sets].sum(axis=2)
    np.testing.assert_allclose(plan, brute, rtol=1e-13, atol=1e-13)


def test_unchecked_likelihoods_equal_checked():
    d = RFSDistribution.uniform_prior(7, 3)
    rng = np.random.default_rng(3)
    mu = rng.uniform(0.0, 0.9, (3, 7))
    z = np.array([0, 1, 0])
    for fn, p in ((rfs.joint_detection_likelihood, 0.05), (rfs.joint_survival_likelihood, 0.01)):
        np.testing.assert_array_equal(fn(d.sets, mu, z, p, check=False), fn(d.sets, mu, z, p))
    with pytest.raises(ValueError, match="alive"):
        rfs.joint_detection_likelihood(d.sets, mu, z, 0.05, alive=[1, 1, 0], check=False)


def test_project_probs_matches_project_and_is_cached():
    rng = np.random.default_rng(4)
    d = RFSDistribution.uniform_prior(9, 3)
    d.update(rng.random(d.n_sets) + 0.01)
    cells = np.array([1, 4, 5, 8])
    sets, probs = rfs.project_probs(d.sets, d.probs, cells)
    ref = d.project(cells)
    assert sets is ref.sets
    np.testing.assert_allclose(probs, ref.probs, rtol=1e-12)
    # brute force: aggregate by X ∩ F
    agg: dict = {}
    for row, p in zip(d.sets, d.probs, strict=True):
        v = tuple(int(np.flatnonzero(cells == c)[0]) for c in row if c in cells)
        agg[v] = agg.get(v, 0.0) + p
    for row, p in zip(sets, probs, strict=True):
        assert p == pytest.approx(agg.get(tuple(row[row >= 0]), 0.0), abs=1e-14)
    idx = d.projection_index(cells)
    assert idx is d.projection_index(cells) and not idx.flags.writeable  # cached, read-only
    # canonical means equal by value: a copy projects exactly like the cached array ...
    copy_sets, copy_probs = rfs.project_probs(d.sets.copy(), d.probs, cells)
    assert copy_sets is sets
    np.testing.assert_array_equal(copy_probs, probs)
    # ... and any other array is refused
    with pytest.raises(ValueError, match="canonical"):
        rfs.project_probs(d.sets[::-1].copy(), d.probs, cells)
    with pytest.raises(ValueError, match="canonical"):
        rfs.project_probs(d.sets.astype(float), d.probs, cells)
    with pytest.raises(ValueError, match="cells"):
        rfs.project_probs(d.sets, d.probs, [1, 1])
    with pytest.raises(ValueError, match="probs"):
        rfs.project_probs(d.sets, d.probs[:-1], cells)


@pytest.mark.parametrize("m, k", [(0, 2), (5, 0), (7, 3), (22, 4), (64, 2)])
def test_occupancy_sparse_product_equals_bincount_bit_for_bit(m, k):
    d = RFSDistribution.uniform_prior(m, k)
    d.update(np.random.default_rng(m + k).random(d.n_sets) + 0.01)
    ref = np.bincount(d.sets.ravel() + 1, weights=np.repeat(d.probs, k), minlength=m + 1)[1:]
    np.testing.assert_array_equal(d.occupancy(), ref)


# ---------------------------------------------------------------------------------------------
# canonical sets are recognized by value; projections are cached on their enumeration
# ---------------------------------------------------------------------------------------------


def _spy_log_sums(monkeypatch):
    """Record the enumeration each likelihood evaluation resolves (None: the gather path)."""
    seen = []
    real = likelihood._log_sums

    def spy(sets, tables, init=None, entry=None):
        out = real(sets, tables, init, entry)
        seen.append(entry if entry is not None else set_enum._canonical_entry(sets,
                                                                               tables.shape[1]))
        return out

    monkeypatch.setattr(likelihood, "_log_sums", spy)
    return seen


@pytest.mark.parametrize("m, k", [(7, 3), (22, 4), (64, 2), (4, 0)])
def test_copied_sets_take_the_canonical_path_bit_for_bit(monkeypatch, m, k):
    seen = _spy_log_sums(monkeypatch)
    rng = np.random.default_rng(m + k)
    sets = rfs.enumerate_sets(m, k)
    entry = set_enum._enumeration(m, k)
    mu = rng.uniform(0.0, 0.9, (3, m)) * (rng.random((3, m)) < 0.5)
    z = np.array([1, 0, 1])
    alive = np.array([True, True, False])
    copies = (sets, sets.copy(), np.array(sets, dtype=np.int32))
    for arr in copies:
        assert rfs.is_canonical(arr) and rfs.is_canonical(arr, m)
    for arr in (*copies, sets.tolist()):
        for log in (False, True):
            ref = rfs.joint_detection_likelihood(sets, mu, z, 0.01, log=log)
            got = rfs.joint_detection_likelihood(arr, mu, z, 0.01, log=log)
            assert got.tobytes() == ref.tobytes()
            got = rfs.joint_detection_likelihood(arr, mu, z * alive, 0.01, alive, log=log)
            ref = rfs.joint_detection_likelihood(sets, mu, z * alive, 0.01, alive, log=log)
            assert got.tobytes() == ref.tobytes()
        got = rfs.joint_survival_likelihood(arr, mu, z, 0.01, check=False)
        assert got.tobytes() == rfs.joint_survival_likelihood(sets, mu, z, 0.01).tobytes()
    assert seen and all(e is entry for e in seen)  # every call took the canonical path
    shuffled = sets[::-1].copy()
    if len(sets) > 1:
        assert not rfs.is_canonical(shuffled) and not rfs.is_canonical(shuffled, m)
        ref = rfs.joint_detection_likelihood(sets, mu, z, 0.01)
        seen.clear()
        got = rfs.joint_detection_likelihood(shuffled, mu, z, 0.01)
        assert seen == [None]  # the generic gather
        np.testing.assert_allclose(got[::-1], ref, rtol=1e-13)


def test_is_canonical_by_value():
    sets = rfs.enumerate_sets(6, 2)
    assert rfs.is_canonical(sets) and rfs.is_canonical(sets.copy())
    assert rfs.is_canonical(sets.copy(), 6) and not rfs.is_canonical(sets.copy(), 7)
    assert not rfs.is_canonical(sets.astype(float)) and not rfs.is_canonical(sets.tolist())
    assert not rfs.is_canonical(sets[:-1]) and not rfs.is_canonical(sets[:, :1])
    bad = sets.copy()
    bad[-1, 1] = 4
    assert not rfs.is_canonical(bad)
    assert rfs.is_canonical(np.zeros((1, 0), dtype=np.intp))  # k = 0: one empty set, any m
    assert rfs.is_canonical(rfs.enumerate_sets(0, 3)) and rfs.is_canonical(rfs.enumerate_sets(3, 5))
    assert not hasattr(set_enum, "_ALIVE_BY_ID") and not hasattr(set_enum, "_PROJECTIONS")
    assert not hasattr(rfs, "_PROJECTIONS")


def test_sets_of_another_cell_count_raise_by_value():
    sets = rfs.enumerate_sets(3, 2)
    for arr in (sets, sets.copy()):
        with pytest.raises(ValueError, match="enumerates 3 cells"):
            rfs.joint_detection_likelihood(arr, np.full((2, 4), 0.5), [0, 1], 0.01)
    d = RFSDistribution.uniform_prior(3, 2)
    with pytest.raises(ValueError, match="enumerates 3 cells"):
        d.update_detections(np.full((2, 4), 0.5), [0, 1], 0.01)


def test_projection_row_maps_live_on_the_enumeration():
    rng = np.random.default_rng(15)
    d = RFSDistribution.uniform_prior(10, 3)
    d.update(rng.random(d.n_sets) + 0.01)
    entry = set_enum._enumeration(10, 3)
    assert d._entry is entry
    cells = np.array([0, 3, 4, 9])
    idx = d.projection_index(cells)
    assert entry.projections[cells.tobytes()][0] is idx
    other = RFSDistribution.uniform_prior(10, 3)  # every distribution of (m, k) shares them
    assert other.projection_index(cells) is idx
    n_maps = len(entry.projections)
    sets, probs = rfs.project_probs(d.sets.copy(), d.probs, cells)  # a copy: the same map
    assert len(entry.projections) == n_maps
    ref_sets, ref_probs = rfs.project_probs(d.sets, d.probs, cells)
    assert sets is ref_sets and probs.tobytes() == ref_probs.tobytes()
    assert probs.tobytes() == d.project(cells).probs.tobytes()
    assert entry.nbytes >= idx.nbytes + entry.sets.nbytes  # counted in the LRU budget
    # bounded, first in first out
    fresh = set_enum._Enumeration(*(getattr(entry, f) for f in ("m", "k", "sets", "offsets",
                                                                  "sizes", "plan")))
    assert not fresh.projections
    (field,) = [f for f in dataclasses.fields(fresh) if f.name == "projections"]
    assert not field.compare and not field.repr  # the cache is not part of the value
    budget = 2 * idx.nbytes
    set_enum_budget = set_enum._PROJECTIONS_MAX_BYTES
    try:
        set_enum._PROJECTIONS_MAX_BYTES = budget
        footprints = [np.array(c) for c in ([0, 1], [2, 3], [4, 5], [6, 7])]
        maps = [fresh.projection(c)[0] for c in footprints]
        assert list(fresh.projections) == [c.tobytes() for c in footprints[-2:]]
        for c, m_ in zip(footprints, maps, strict=True):
            np.testing.assert_array_equal(fresh.projection(c)[0], m_)
    finally:
        set_enum._PROJECTIONS_MAX_BYTES = set_enum_budget
