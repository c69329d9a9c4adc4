"""Tests for ``hazard_search_env.beliefs.exact.information`` against brute-force enumeration.

The brute force below is written independently of the module: it enumerates every target set
``X``, hazard set ``H``, measurement vector ``Z`` and failure vector ``F`` with ``itertools`` and
evaluates eqs. (2), (3), (6) and (15) literally.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hazard_search_env.beliefs.exact import information as info
from hazard_search_env.beliefs.exact import mi
from hazard_search_env.core.models import (
    TruncatedGaussian,
    cell_average,
    cell_average_and_gradient,
    lattice_samples,
)

P_FP = 0.01
P_F = 0.001
SENSOR = TruncatedGaussian(0.05, 2.0, 6.0)
FAILURE = TruncatedGaussian(0.1, 1.5, 2.0)


# ----------------------------------------------------------------------------------------------
# independent brute force
# ----------------------------------------------------------------------------------------------


def all_sets(m: int, k: int) -> np.ndarray:
    """Every subset of ``range(m)`` with at most ``k`` elements, ``-1`` padded."""
    rows = [c for size in range(k + 1) for c in itertools.combinations(range(m), size)]
    out = -np.ones((len(rows), k), dtype=int)
    for r, c in enumerate(rows):
        out[r, : len(c)] = c
    return out


def members(row) -> list[int]:
    return [int(x) for x in row if x >= 0]


def likelihood(z, x_set, h_set, mu, alpha, p_fp, p_f):
    """Eq. (6): ``P(Z | X, H) = prod_i sum_f P(z_i | f_i, X) P(f_i | H)``."""
    total = 1.0
    for i, zi in enumerate(z):
        p_alive = (1 - p_f) * math.prod(1 - alpha[i, k] for k in h_set)  # eq. (2)
        p_z0_alive = (1 - p_fp) * math.prod(1 - mu[i, j] for j in x_set)  # eq. (3)
        p_z_alive = p_z0_alive if zi == 0 else 1 - p_z0_alive
        p_z_failed = 1.0 if zi == 0 else 0.0
        total *= p_z_alive * p_alive + p_z_failed * (1 - p_alive)
    return total


def brute_joint(tsets, tprobs, hsets, hprobs, mu, alpha, p_fp=P_FP, p_f=P_F, robots=None):
    """``P(X, Z)`` as ``(S_T, 2^n)`` over the robots ``robots`` (default all)."""
    robots = range(mu.shape[0]) if robots is None else robots
    mu = mu[list(robots)]
    alpha = alpha[list(robots)]
    zs = list(itertools.product([0, 1], repeat=mu.shape[0]))
    joint = np.zeros((len(tsets), len(zs)))
    for x, (trow, px) in enumerate(zip(tsets, tprobs, strict=True)):
        xs = members(trow)
        for hrow, ph in zip(hsets, hprobs, strict=True):
            hs = members(hrow)
            for c, z in enumerate(zs):
                joint[x, c] += px * ph * likelihood(z, xs, hs, mu, alpha, p_fp, p_f)
    return joint


def mi_eq15(joint) -> float:
    px = joint.sum(1, keepdims=True)
    pz = joint.sum(0, keepdims=True)
    m = joint > 0
    return float(np.sum(joint[m] * np.log(joint[m] / (px * pz)[m])))


def entropy(p) -> float:
    p = np.asarray(p).ravel()
    p = p[p > 0]
    return float(-np.sum(p * np.log(p)))


def mi_entropies(joint) -> float:
    """``H[Z] - H[Z | X]``."""
    px = joint.sum(1, keepdims=True)
    m = joint > 0
    h_z_given_x = float(-np.sum(joint[m] * np.log((joint / np.where(px > 0, px, 1))[m])))
    return entropy(joint.sum(0)) - h_z_given_x


def brute_mi(*args, **kw) -> float:
    return mi_eq15(brute_joint(*args, **kw))


def brute_pair_info(tsets, tprobs, hsets, hprobs, mu, alpha, j, l_) -> float:
    """``I[z_j; z_l]`` by enumeration."""
    pz = brute_joint(tsets, tprobs, hsets, hprobs, mu, alpha, robots=[j, l_]).sum(0)
    pz = pz.reshape(2, 2)
    pj, pl = pz.sum(1), pz.sum(0)
    return float(sum(pz[a, b] * np.log(pz[a, b] / (pj[a] * pl[b])) for a in (0, 1) for b in (0, 1)))


def brute_pw(tsets, tprobs, hsets, hprobs, mu, alpha) -> float:
    """Hoffmann and Tomlin's ``sum_j I[X; z_j] - sum_{j<l} I[z_j; z_l]``."""
    n = mu.shape[0]
    base = (tsets, tprobs, hsets, hprobs, mu, alpha)
    total = sum(brute_mi(*base, robots=[j]) for j in range(n))
    for j, l_ in itertools.combinations(range(n), 2):
        total -= brute_pair_info(*base, j, l_)
    return total


def project(sets, probs, labels):
    """Independent projection onto ``labels`` (dict aggregation), local label numbering."""
    pos = {int(g): loc for loc, g in enumerate(labels)}
    agg: dict[tuple, float] = {}
    for row, p in zip(sets, probs, strict=True):
        key = tuple(sorted(pos[x] for x in members(row) if x in pos))
        agg[key] = agg.get(key, 0.0) + p
    k = max((len(key) for key in agg), default=0)
    out = -np.ones((len(agg), k), dtype=int)
    for r, key in enumerate(agg):
        out[r, : len(key)] = key
    return out, np.array(list(agg.values()))


def random_probs(rng, n):
    p = rng.uniform(0.0, 1.0, n)
    return p / p.sum()


# ----------------------------------------------------------------------------------------------
# a tiny geometric problem (real models, no sample point near a cut-off)
# ----------------------------------------------------------------------------------------------


def strip_bounds(n_cells: int, width: float, y0: float = 0.0, height: float = 2.0):
    return np.array(
        [[c * width, y0, (c + 1) * width, y0 + height] for c in range(n_cells)], dtype=float
    )


class Geometry:
    """Target cells on a strip, hazard cells below it, robots anywhere."""

    def __init__(self, n_target_cells=5, target_width=3.0, n_hazard_cells=4, hazard_width=2.0):
        self.tsamples = lattice_samples(strip_bounds(n_target_cells, target_width), 0.75)
        self.hsamples = lattice_samples(
            strip_bounds(n_hazard_cells, hazard_width, y0=-2.0, height=2.0), 0.75
        )

    def margin(self, q) -> float:
        """Smallest distance of any sample point from a cut-off radius."""
        q = np.atleast_2d(q)
        dt = np.linalg.norm(q[:, None] - self.tsamples.points[None], axis=-1)
        dh = np.linalg.norm(q[:, None] - self.hsamples.points[None], axis=-1)
        return float(min(np.abs(dt - SENSOR.radius).min(), np.abs(dh - FAILURE.radius).min()))

    def arrays(self, q):
        mu, dmu = cell_average_and_gradient(SENSOR, q, self.tsamples)
        alpha, dalpha = cell_average_and_gradient(FAILURE, q, self.hsamples)
        return mu, alpha, dmu, dalpha

    def values(self, q):
        return cell_average(SENSOR, q, self.tsamples), cell_average(FAILURE, q, self.hsamples)


def fd_gradient(fun, q, h=1e-5):
    """Central finite differences of ``fun(q)`` with respect to every entry of ``q (n, 2)``."""
    g = np.zeros_like(q)
    for i in range(q.shape[0]):
        for c in range(2):
            qp, qm = q.copy(), q.copy()
            qp[i, c] += h
            qm[i, c] -= h
            g[i, c] = (fun(qp) - fun(qm)) / (2 * h)
    return g


def assert_rel(actual, expected, rtol=1e-6):
    actual, expected = np.asarray(actual), np.asarray(expected)
    err = np.linalg.norm(actual - expected)
    scale = np.linalg.norm(expected)
    assert err <= rtol * scale, f"relative error {err / scale:.3e} > {rtol}: {actual} vs {expected}"


@pytest.fixture(scope="module")
def geo():
    return Geometry()


@pytest.fixture(scope="module")
def beliefs():
    rng = np.random.default_rng(3)
    tsets = all_sets(5, 2)
    hsets = all_sets(4, 1)
    return tsets, random_probs(rng, len(tsets)), hsets, random_probs(rng, len(hsets))


# robots 0 and 1 share hazard cells; robot 2 sees only the right end of the strip
Q3 = np.array([[2.9, -0.7], [4.3, 0.6], [13.6, 1.1]])


def test_geometry_is_fd_safe(geo):
    assert geo.margin(Q3) > 1e-3
    mu, alpha, _, _ = geo.arrays(Q3)
    assert np.any(mu == 0.0)  # some target cell outside some footprint: projection matters
    assert np.any(alpha == 0.0)
    assert np.any((alpha[0] > 0) & (alpha[1] > 0))  # robots 0 and 1 share hazard cells


# ----------------------------------------------------------------------------------------------
# mutual information
# ----------------------------------------------------------------------------------------------


def test_mi_matches_eq15_and_entropy_form(geo, beliefs):
    mu, alpha, _, _ = geo.arrays(Q3)
    joint = brute_joint(*beliefs, mu, alpha)
    expected = mi_eq15(joint)
    assert expected > 1e-3
    np.testing.assert_allclose(mi_entropies(joint), expected, rtol=1e-12)
    got = info.mutual_information(*beliefs, mu, alpha, p_fp=P_FP, p_f=P_F)
    np.testing.assert_allclose(got, expected, rtol=1e-10)
    val, _ = info.mutual_information_and_gradient(
        *beliefs, mu, alpha, *geo.arrays(Q3)[2:], p_fp=P_FP, p_f=P_F
    )
    np.testing.assert_allclose(val, expected, rtol=1e-10)


def test_eq18_clique_restriction_is_exact(geo, beliefs):
    """``I[X, Z_C] = I[V_C, Z_C]``: projecting the belief onto the footprint loses nothing."""
    tsets, tprobs, hsets, hprobs = beliefs
    mu, alpha, _, _ = geo.arrays(Q3)
    for clique in ([0], [0, 1], [2], [0, 1, 2]):
        lt = np.flatnonzero((mu[clique] > 0).any(0))
        lh = np.flatnonzero((alpha[clique] > 0).any(0))
        assert len(lt) < mu.shape[1] or clique == [0, 1, 2]
        vs, vp = project(tsets, tprobs, lt)
        ws, wp = project(hsets, hprobs, lh)
        whole = brute_mi(tsets, tprobs, hsets, hprobs, mu, alpha, robots=clique)
        proj = brute_mi(vs, vp, ws, wp, mu[np.ix_(clique, lt)], alpha[np.ix_(clique, lh)])
        np.testing.assert_allclose(proj, whole, rtol=1e-12)


def test_projected_inputs_give_same_numbers(geo, beliefs):
    tsets, tprobs, hsets, hprobs = beliefs
    mu, alpha, dmu, dalpha = geo.arrays(Q3)
    lt = np.flatnonzero((mu > 0).any(0))
    lh = np.flatnonzero((alpha > 0).any(0))
    vs, vp = project(tsets, tprobs, lt)
    ws, wp = project(hsets, hprobs, lh)
    whole = info.mutual_information_and_gradient(
        tsets, tprobs, hsets, hprobs, mu, alpha, dmu, dalpha, p_fp=P_FP, p_f=P_F
    )
    proj = info.mutual_information_and_gradient(
        vs, vp, ws, wp, mu[:, lt], alpha[:, lh], dmu[:, lt], dalpha[:, lh], p_fp=P_FP, p_f=P_F
    )
    np.testing.assert_allclose(proj[0], whole[0], rtol=1e-12)
    np.testing.assert_allclose(proj[1], whole[1], rtol=1e-10, atol=1e-15)


def test_mi_zero_for_certain_belief(geo):
    mu, alpha, dmu, dalpha = geo.arrays(Q3)
    tsets = all_sets(5, 2)
    tprobs = np.zeros(len(tsets))
    tprobs[7] = 1.0
    hsets = all_sets(4, 1)
    hprobs = np.full(len(hsets), 1 / len(hsets))
    value, grad = info.mutual_information_and_gradient(
        tsets, tprobs, hsets, hprobs, mu, alpha, dmu, dalpha, p_fp=P_FP, p_f=P_F
    )
    assert abs(value) < 1e-14
    np.testing.assert_allclose(grad, 0.0, atol=1e-14)
    value = info.mutual_information(tsets, tprobs, hsets, hprobs, mu, alpha, p_fp=P_FP, p_f=P_F)
    assert 0.0 <= value < 1e-14


def test_no_robots_and_empty_footprint():
    sets = all_sets(3, 1)
    probs = np.full(4, 0.25)
    assert info.mutual_information(sets, probs, sets, probs, np.zeros((0, 3)), np.zeros((0, 3)),
                                   p_fp=P_FP, p_f=P_F) == 0.0
    value, grad = info.mutual_information_and_gradient(
        sets, probs, sets, probs, np.zeros((2, 3)), np.zeros((2, 3)),
        np.zeros((2, 3, 2)), np.zeros((2, 3, 2)), p_fp=P_FP, p_f=P_F,
    )
    assert value == 0.0 and grad.shape == (2, 2) and np.all(grad == 0.0)


# ----------------------------------------------------------------------------------------------
# gradient
# ----------------------------------------------------------------------------------------------


def test_gradient_matches_finite_differences(geo, beliefs):
    mu, alpha, dmu, dalpha = geo.arrays(Q3)
    grad = info.mutual_information_gradient(*beliefs, mu, alpha, dmu, dalpha, p_fp=P_FP, p_f=P_F)
    fd = fd_gradient(lambda q: brute_mi(*beliefs, *geo.values(q)), Q3)
    assert grad.shape == (3, 2)
    for i in range(3):
        assert_rel(grad[i], fd[i])


def test_gradient_with_two_hazards_and_two_targets(geo):
    """k_max = 2 for both, two robots sharing hazard cells, p_fp = 0 (zero likelihoods)."""
    rng = np.random.default_rng(11)
    tsets, hsets = all_sets(4, 2), all_sets(4, 2)
    tprobs, hprobs = random_probs(rng, len(tsets)), random_probs(rng, len(hsets))
    q = np.array([[3.1, -0.4], [4.6, 0.3]])
    g4 = Geometry(n_target_cells=4)
    assert g4.margin(q) > 1e-3
    mu, alpha, dmu, dalpha = g4.arrays(q)
    for p_fp in (P_FP, 0.0):
        grad = info.mutual_information_gradient(
            tsets, tprobs, hsets, hprobs, mu, alpha, dmu, dalpha, p_fp=p_fp, p_f=P_F
        )
        fd = fd_gradient(
            lambda qq, p=p_fp: brute_mi(tsets, tprobs, hsets, hprobs, *g4.values(qq), p_fp=p), q
        )
        for i in range(2):
            assert_rel(grad[i], fd[i])


def test_dropped_term_of_eq16_vanishes(geo, beliefs):
    """Eq. (16) keeps only ``sum dP(X,Z) log(P(X,Z)/(P(X)P(Z)))``; the rest is exactly zero."""
    h = 1e-5
    joint0 = brute_joint(*beliefs, *geo.values(Q3))
    px = joint0.sum(1, keepdims=True)
    pz = joint0.sum(0, keepdims=True)
    fd_mi = fd_gradient(lambda q: brute_mi(*beliefs, *geo.values(q)), Q3, h)
    for i, c in itertools.product(range(3), range(2)):
        qp, qm = Q3.copy(), Q3.copy()
        qp[i, c] += h
        qm[i, c] -= h
        jp, jm = brute_joint(*beliefs, *geo.values(qp)), brute_joint(*beliefs, *geo.values(qm))
        djoint = (jp - jm) / (2 * h)
        dpz = djoint.sum(0)
        kept = float(np.sum(djoint * np.log(joint0 / (px * pz))))
        dlog = (np.log(jp / jp.sum(0)) - np.log(jm / jm.sum(0))) / (2 * h)  # d log P(X,Z)/P(Z)
        dropped = float(np.sum(joint0 * dlog))
        assert abs(dpz.sum()) < 1e-9  # sum_Z dP(Z)/dq = 0
        assert abs(dropped) < 1e-8 * max(1.0, abs(kept))
        np.testing.assert_allclose(kept, fd_mi[i, c], rtol=1e-6, atol=1e-12)


def test_eq22_needs_working_sensor_likelihoods(geo):
    """Eq. (22) with ``P(z_i | f_i = 0, V)`` on the right matches FD; the eq. (6) reading not."""
    q = Q3[:1]
    mu, alpha, dmu, dalpha = geo.arrays(q)
    x_set, h_set = [0, 1], [1]
    assert np.all(mu[0, x_set] > 0) and np.all(alpha[0, h_set] > 0)

    def p_z0(qq):
        m, a = geo.values(qq)
        return likelihood([0], x_set, h_set, m, a, P_FP, P_F)

    fd = fd_gradient(p_z0, q)[0]
    p_alive = (1 - P_F) * np.prod(1 - alpha[0, h_set])
    work_z0 = (1 - P_FP) * np.prod(1 - mu[0, x_set])
    sum_mu = sum(dmu[0, j] / (1 - mu[0, j]) for j in x_set)
    sum_alpha = sum(dalpha[0, k] / (1 - alpha[0, k]) for k in h_set)
    eq22 = -p_alive * work_z0 * sum_mu + p_alive * (1 - work_z0) * sum_alpha
    assert_rel(eq22, fd)
    marg_z0 = p_alive * work_z0 + (1 - p_alive)
    wrong = -p_alive * marg_z0 * sum_mu + p_alive * (1 - marg_z0) * sum_alpha
    assert np.linalg.norm(wrong - fd) > 1e-3 * np.linalg.norm(fd)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    n=st.integers(1, 3),
    mt=st.integers(1, 4),
    kt=st.integers(0, 2),
    mh=st.integers(0, 3),
    kh=st.integers(0, 2),
)
def test_random_arrays_against_brute_force(seed, n, mt, kt, mh, kh):
    """Arbitrary mu/alpha (some zero) and beliefs; gradient through a linear mu(q), alpha(q)."""
    rng = np.random.default_rng(seed)
    kt, kh = min(kt, mt), min(kh, mh)
    tsets, hsets = all_sets(mt, kt), all_sets(mh, kh)
    tprobs, hprobs = random_probs(rng, len(tsets)), random_probs(rng, len(hsets))
    mu0 = rng.uniform(0.05, 0.95, (n, mt)) * (rng.uniform(size=(n, mt)) < 0.7)
    al0 = rng.uniform(0.05, 0.95, (n, mh)) * (rng.uniform(size=(n, mh)) < 0.7)
    dmu = rng.normal(size=(n, mt, 2)) * (mu0 > 0)[..., None]
    dal = rng.normal(size=(n, mh, 2)) * (al0 > 0)[..., None]
    q0 = np.zeros((n, 2))

    def lin(qq):
        return mu0 + np.einsum("ijc,ic->ij", dmu, qq), al0 + np.einsum("ikc,ic->ik", dal, qq)

    base = (tsets, tprobs, hsets, hprobs)
    expected = brute_mi(*base, mu0, al0)
    value, grad = info.mutual_information_and_gradient(
        *base, mu0, al0, dmu, dal, p_fp=P_FP, p_f=P_F
    )
    np.testing.assert_allclose(value, expected, rtol=1e-9, atol=1e-13)
    np.testing.assert_allclose(
        info.mutual_information(*base, mu0, al0, p_fp=P_FP, p_f=P_F), expected, rtol=1e-9,
        atol=1e-13,
    )
    fd = fd_gradient(lambda qq: brute_mi(*base, *lin(qq)), q0, h=1e-6)
    np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-8)
    if n == 2:
        tc, tc_grad = info.measurement_information_and_gradient(
            *base, mu0, al0, dmu, dal, p_fp=P_FP, p_f=P_F
        )
        np.testing.assert_allclose(tc, brute_pair_info(*base, mu0, al0, 0, 1), rtol=1e-9,
                                   atol=1e-13)
        fd_tc = fd_gradient(lambda qq: brute_pair_info(*base, *lin(qq), 0, 1), q0, h=1e-6)
        np.testing.assert_allclose(tc_grad, fd_tc, rtol=1e-6, atol=1e-8)


def test_large_clique_chunked_path_matches_single_pass(monkeypatch):
    """Processing V in chunks (memory bound) gives the same numbers as one pass."""
    rng = np.random.default_rng(5)
    n, mt, mh = 3, 7, 3
    tsets, hsets = all_sets(mt, 3), all_sets(mh, 2)
    tprobs, hprobs = random_probs(rng, len(tsets)), random_probs(rng, len(hsets))
    mu = rng.uniform(0.0, 0.9, (n, mt))
    al = rng.uniform(0.0, 0.9, (n, mh))
    dmu, dal = rng.normal(size=(n, mt, 2)), rng.normal(size=(n, mh, 2))
    args = (tsets, tprobs, hsets, hprobs, mu, al, dmu, dal)
    ref = info.mutual_information_and_gradient(*args, p_fp=P_FP, p_f=P_F)
    ref_value = info.mutual_information(*args[:6], p_fp=P_FP, p_f=P_F)
    monkeypatch.setattr(mi, "_CHUNK_ELEMENTS", 64)
    got = info.mutual_information_and_gradient(*args, p_fp=P_FP, p_f=P_F)
    np.testing.assert_allclose(got[0], ref[0], rtol=1e-12)
    np.testing.assert_allclose(got[1], ref[1], rtol=1e-10, atol=1e-15)
    np.testing.assert_allclose(
        info.mutual_information(*args[:6], p_fp=P_FP, p_f=P_F), ref_value, rtol=1e-12
    )


def test_many_labels_use_the_general_projection():
    """Seventy footprint labels (beyond any 64-bit bitmask) give the same MI as brute force."""
    rng = np.random.default_rng(2)
    m = 70
    tsets = np.array([[-1, -1]] + [[j, -1] for j in range(m)] + [[3, 65], [65, 3], [1, 69]])
    tprobs = random_probs(rng, len(tsets))
    hsets = all_sets(2, 1)
    hprobs = np.full(3, 1 / 3)
    mu = rng.uniform(0.01, 0.5, (1, m))
    al = np.array([[0.3, 0.0]])
    expected = brute_mi(tsets, tprobs, hsets, hprobs, mu, al)
    got = info.mutual_information(tsets, tprobs, hsets, hprobs, mu, al, p_fp=P_FP, p_f=P_F)
    np.testing.assert_allclose(got, expected, rtol=1e-10)


def test_row_order_and_padding_position_do_not_matter(geo, beliefs):
    """Rows with labels in any order and -1 anywhere give the same numbers as canonical rows."""
    tsets, tprobs, hsets, hprobs = beliefs
    rng = np.random.default_rng(4)
    shuffled = np.array([rng.permutation(row) for row in tsets])
    assert not np.array_equal(shuffled, tsets)
    arrays = geo.arrays(Q3)
    ref = info.mutual_information_and_gradient(tsets, tprobs, hsets, hprobs, *arrays,
                                               p_fp=P_FP, p_f=P_F)
    got = info.mutual_information_and_gradient(shuffled, tprobs, hsets, hprobs, *arrays,
                                               p_fp=P_FP, p_f=P_F)
    np.testing.assert_allclose(got[0], ref[0], rtol=1e-12)
    np.testing.assert_allclose(got[1], ref[1], rtol=1e-10, atol=1e-15)


def test_huge_rank_space_uses_unique_rows():
    """Four of 70 labels: C(70, 4) ranks exceed the dense limit, rows are aggregated instead."""
    rng = np.random.default_rng(6)
    m = 70
    tsets = np.array([[-1, -1, -1, -1], [0, 5, 9, 69], [69, 9, 5, 0], [1, 2, 3, -1], [4, -1, 7, 8]])
    tprobs = random_probs(rng, len(tsets))
    hsets, hprobs = all_sets(1, 1), np.array([0.5, 0.5])
    mu = rng.uniform(0.01, 0.6, (2, m))
    al = np.array([[0.2], [0.0]])
    expected = brute_mi(tsets, tprobs, hsets, hprobs, mu, al)
    got = info.mutual_information(tsets, tprobs, hsets, hprobs, mu, al, p_fp=P_FP, p_f=P_F)
    np.testing.assert_allclose(got, expected, rtol=1e-10)


def test_cliques_match_scipy_components():
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    rng = np.random.default_rng(9)
    for n in (1, 3, 7, 20, 70):
        fp = rng.uniform(size=(n, 3 * n)) < 1.5 / n
        adj = rng.uniform(size=(n, n)) < 0.7
        adj = adj | adj.T
        graph = info.overlap_graph(fp, adj)
        _, comp = connected_components(csr_matrix(graph), directed=False)
        expected = sorted(sorted(np.flatnonzero(comp == c).tolist()) for c in np.unique(comp))
        assert [c.tolist() for c in info.cliques(fp, adj)] == expected


# ----------------------------------------------------------------------------------------------
# cliques and approximations
# ----------------------------------------------------------------------------------------------


def test_fig2_cliques():
    """Fig. 2: edges (1, 4) and (2, 4) give cliques {1, 2, 4} and {3} (0-based here)."""
    fp = np.zeros((4, 6), dtype=bool)
    fp[0, [0, 1]] = True
    fp[1, [2, 3]] = True
    fp[2, [5]] = True
    fp[3, [1, 2]] = True
    graph = info.overlap_graph(fp)
    assert {tuple(e) for e in np.argwhere(graph) if e[0] < e[1]} == {(0, 3), (1, 3)}
    assert [c.tolist() for c in info.cliques(fp)] == [[0, 1, 3], [2]]
    assert info.clique_of(1, fp).tolist() == [0, 1, 3]
    # limited communication splits the component even though footprints overlap
    adj = np.ones((4, 4), dtype=bool)
    adj[1, 3] = adj[3, 1] = False
    assert [c.tolist() for c in info.cliques(fp, adj)] == [[0, 3], [1], [2]]
    assert info.method_robots("fi", 3, fp).tolist() == [0, 1, 3]
    assert info.method_robots("ff", 0, fp).tolist() == [0, 1, 3]
    assert info.method_robots("sn", 2, fp).tolist() == [2]
    assert info.method_robots("full", 2, fp).tolist() == [0, 1, 2, 3]
    assert info.method_robots("pw", 1, fp, adj).tolist() == [0, 1, 2]


def chain_geometry():
    """Four robots on a 12-cell strip: 0-1 and 1-2 overlap, 0-2 do not, 3 alone."""
    g = Geometry(n_target_cells=12, target_width=3.0, n_hazard_cells=6, hazard_width=2.0)
    q = np.array([[1.3, -0.2], [7.9, 0.4], [16.1, 1.2], [33.1, 0.7]])
    return g, q


@pytest.fixture(scope="module")
def chain():
    g, q = chain_geometry()
    rng = np.random.default_rng(8)
    tsets, hsets = all_sets(12, 2), all_sets(6, 1)
    beliefs = (tsets, random_probs(rng, len(tsets)), hsets, random_probs(rng, len(hsets)))
    return g, q, beliefs


def test_chain_configuration_cliques_differ(chain):
    g, q, _ = chain
    assert g.margin(q) > 1e-3
    mu, _, _, _ = g.arrays(q)
    fp = mu > 0
    assert [info.method_robots(m, 0, fp).tolist() for m in ("sn", "fi", "ff", "full")] == [
        [0], [0, 1], [0, 1, 2], [0, 1, 2, 3]
    ]


@pytest.mark.parametrize("method", info.METHODS)
def test_each_approximation_is_the_gradient_of_its_quantity(chain, method):
    g, q, beliefs = chain
    arrays = g.arrays(q)
    robots = {"full": [0, 1, 2, 3], "sn": [0], "fi": [0, 1], "ff": [0, 1, 2]}
    i = 1 if method == "pw" else 0

    def quantity(qq):
        mu, alpha = g.values(qq)
        if method == "pw":
            return brute_pw(*beliefs, mu, alpha)
        return brute_mi(*beliefs, mu, alpha, robots=robots[method])

    grad = info.approximate_gradient(method, i, *beliefs, *arrays, p_fp=P_FP, p_f=P_F)
    assert grad.shape == (2,)
    h = 1e-5
    fd = np.zeros(2)
    for c in range(2):
        qp, qm = q.copy(), q.copy()
        qp[i, c] += h
        qm[i, c] -= h
        fd[c] = (quantity(qp) - quantity(qm)) / (2 * h)
    assert_rel(grad, fd)


def test_ff_equals_full_in_one_clique_and_sn_for_one_robot(geo, beliefs):
    arrays = geo.arrays(Q3[:2])
    assert len(info.cliques(arrays[0] > 0)) == 1
    full = info.approximate_gradient("full", 0, *beliefs, *arrays, p_fp=P_FP, p_f=P_F)
    ff = info.approximate_gradient("ff", 0, *beliefs, *arrays, p_fp=P_FP, p_f=P_F)
    np.testing.assert_allclose(ff, full, rtol=1e-12)
    one = geo.arrays(Q3[:1])
    full1 = info.approximate_gradient("full", 0, *beliefs, *one, p_fp=P_FP, p_f=P_F)
    for method in info.METHODS:
        got = info.approximate_gradient(method, 0, *beliefs, *one, p_fp=P_FP, p_f=P_F)
        np.testing.assert_allclose(got, full1, rtol=1e-12)


def test_pw_is_exact_for_two_robots_only_without_hazard_coupling(geo, beliefs):
    """Without failures the pair is conditionally independent given X and PW == Full."""
    tsets, tprobs, hsets, hprobs = beliefs
    mu, alpha, dmu, dalpha = geo.arrays(Q3[:2])
    coupled = [info.approximate_gradient(m, 0, *beliefs, mu, alpha, dmu, dalpha, p_fp=P_FP,
                                         p_f=P_F) for m in ("pw", "full")]
    assert np.linalg.norm(coupled[0] - coupled[1]) > 1e-6 * np.linalg.norm(coupled[1])
    zero = np.zeros_like(alpha)
    free = [info.approximate_gradient(m, 0, *beliefs, mu, zero, dmu, 0 * dalpha, p_fp=P_FP,
                                      p_f=0.0) for m in ("pw", "full")]
    np.testing.assert_allclose(free[0], free[1], rtol=1e-9)


def test_control_step():
    q = np.array([[1.0, 2.0], [3.0, 4.0]])
    g = np.array([[3.0, 4.0], [0.0, 0.0]])
    out = info.control_step(q, g)
    np.testing.assert_allclose(out[0], q[0] + 0.5 * g[0] / (5.0 + 1e-6))
    np.testing.assert_allclose(out[1], q[1])
    np.testing.assert_allclose(info.control_step(q[0], g[0], k=2.0, eps=1.0), q[0] + 2 * g[0] / 6)
    assert np.linalg.norm(out[0] - q[0]) < 0.5


# ----------------------------------------------------------------------------------------------
# argument errors
# ----------------------------------------------------------------------------------------------


def _good():
    sets = all_sets(3, 1)
    probs = np.full(4, 0.25)
    mu = np.full((2, 3), 0.3)
    d = np.zeros((2, 3, 2))
    return dict(
        target_sets=sets, target_probs=probs, hazard_sets=sets, hazard_probs=probs,
        mu=mu, alpha=mu.copy(), dmu=d, dalpha=d.copy(),
    )


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("mu", np.full((2, 3), np.nan), "mu"),
        ("mu", np.full((2, 3), 1.5), "mu"),
        ("mu", np.zeros(3), "mu"),
        ("alpha", np.zeros((3, 3)), "alpha"),
        ("dmu", np.zeros((2, 3)), "dmu"),
        ("dalpha", np.zeros((2, 4, 2)), "dalpha"),
        ("target_probs", np.full(4, 0.3), "target_probs"),
        ("target_probs", np.array([0.5, 0.5, np.nan, 0.0]), "target_probs"),
        ("hazard_probs", np.array([1.5, -0.5, 0.0, 0.0]), "hazard_probs"),
        ("target_probs", np.full(3, 1 / 3), "target_probs"),
        ("target_sets", np.array([[0], [1], [2], [3]]), "target_sets"),
        ("target_sets", np.array([0, 1, 2, -1]), "target_sets"),
        ("target_sets", np.array([[0.5], [1], [2], [-1]]), "target_sets"),
        ("hazard_sets", np.array([[0, 0], [1, -1], [2, -1], [-1, -1]]), "hazard_sets"),
    ],
)
def test_bad_inputs_raise(key, value, match):
    kw = _good()
    kw[key] = value
    with pytest.raises(ValueError, match=match):
        info.mutual_information_and_gradient(**kw, p_fp=P_FP, p_f=P_F)


def test_bad_scalars_methods_and_graphs():
    kw = _good()
    with pytest.raises(ValueError, match="p_fp"):
        info.mutual_information_and_gradient(**kw, p_fp=1.2, p_f=P_F)
    with pytest.raises(ValueError, match="p_f"):
        info.mutual_information_and_gradient(**kw, p_fp=P_FP, p_f=float("nan"))
    with pytest.raises(ValueError, match="approximation"):
        info.approximate_gradient("xx", 0, *kw.values(), p_fp=P_FP, p_f=P_F)
    with pytest.raises(ValueError, match="robot index"):
        info.approximate_gradient("ff", 2, *kw.values(), p_fp=P_FP, p_f=P_F)
    with pytest.raises(ValueError, match="adjacency"):
        info.cliques(np.ones((2, 3), bool), np.array([[True, True], [False, True]]))
    with pytest.raises(ValueError, match="footprints"):
        info.cliques(np.ones(3, bool))
    with pytest.raises(ValueError, match="gradient"):
        info.control_step(np.zeros((2, 2)), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="gradient"):
        info.control_step(np.zeros(2), [np.nan, 0.0])


def test_single_robot_information_equals_the_general_mutual_information():
    from hazard_search_env.beliefs.exact.rfs import RFSDistribution

    rng = np.random.default_rng(5)
    for k_t, k_h in ((1, 1), (2, 1), (3, 2)):
        t = RFSDistribution.uniform_prior(7, k_t)
        t.update(rng.random(t.n_sets) + 0.01)
        h = RFSDistribution.uniform_prior(5, k_h)
        h.update(rng.random(h.n_sets) + 0.01)
        mu = rng.random(7) * (rng.random(7) < 0.6)
        alpha = rng.random(5) * 0.5 * (rng.random(5) < 0.6)
        args = (t.sets, t.probs, h.sets, h.probs)
        fast = info.single_robot_information(*args, mu, alpha, p_fp=0.01, p_f=0.001)
        ref = info.mutual_information(*args, mu[None], alpha[None], p_fp=0.01, p_f=0.001)
        assert fast == pytest.approx(ref, rel=1e-10, abs=1e-14)
        unchecked = info.single_robot_information(*args, mu, alpha, p_fp=0.01, p_f=0.001,
                                                  check=False)
        assert unchecked == pytest.approx(fast, rel=1e-12, abs=1e-15)  # the env's reward path
        # copies of the sets are canonical (by value): the same path, the same bits
        copied = info.single_robot_information(t.sets.copy(), t.probs, h.sets.copy(), h.probs,
                                               mu, alpha, p_fp=0.01, p_f=0.001)
        assert copied == fast
        # shuffled rows are not canonical: the sums then run over every set, unprojected
        perm_t, perm_h = rng.permutation(t.n_sets), rng.permutation(h.n_sets)
        full = info.single_robot_information(t.sets[perm_t], t.probs[perm_t], h.sets[perm_h],
                                             h.probs[perm_h], mu, alpha, p_fp=0.01, p_f=0.001)
        assert full == pytest.approx(ref, rel=1e-10, abs=1e-14)
    with pytest.raises(ValueError, match="mu_i"):
        info.single_robot_information(*args, mu * np.nan, alpha, p_fp=0.01, p_f=0.001)


def test_single_robot_information_of_copied_sets_takes_the_projected_path(monkeypatch):
    """Canonical sets are recognized by value: a copy projects (eq. 13) like ``.sets``."""
    from hazard_search_env.beliefs.exact.rfs import RFSDistribution

    rng = np.random.default_rng(6)
    t = RFSDistribution.uniform_prior(16, 4)
    t.update(rng.random(t.n_sets) + 0.01)
    h = RFSDistribution.uniform_prior(64, 2)
    mu = rng.random(16) * (rng.random(16) < 0.4)
    alpha = rng.random(64) * 0.5 * (rng.random(64) < 0.1)
    calls = []
    real = mi.project_entry

    def spy(entry, probs, cells):
        calls.append(entry)
        return real(entry, probs, cells)

    monkeypatch.setattr(mi, "project_entry", spy)
    values = []
    for ts, hs in ((t.sets, h.sets), (t.sets.copy(), h.sets.copy())):
        for check in (True, False):
            values.append(info.single_robot_information(ts, t.probs, hs, h.probs, mu, alpha,
                                                        p_fp=P_FP, p_f=P_F, check=check))
    assert calls == [t._entry, h._entry] * 4
    assert values[2:] == values[:2]  # the same bits
    calls.clear()
    perm = rng.permutation(t.n_sets)
    shuffled = info.single_robot_information(t.sets[perm], t.probs[perm], h.sets, h.probs, mu,
                                             alpha, p_fp=P_FP, p_f=P_F)
    assert calls == []  # not canonical: every set, unprojected
    assert shuffled == pytest.approx(values[0], rel=1e-10, abs=1e-14)
