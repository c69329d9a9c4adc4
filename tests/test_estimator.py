"""A robot's estimator: batch == sequential (eq. 11), dedup by key, exact copies, grid adaption."""

import numpy as np
import pytest

from hazard_search_env.beliefs.exact.belief import ExactBelief as Estimator
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.core.world import Measurement

CFG = HazardSearchConfig(max_targets=2, max_hazards=1)


def readings(n, seed=0, robot=0):
    rng = np.random.default_rng(seed)
    out = []
    for t in range(n):
        q = rng.uniform(0, 20, 2)
        f = int(rng.random() < 0.1)
        z = 0 if f else int(rng.random() < 0.3)
        out.append(Measurement((robot + t % 3, 0, t), (float(q[0]), float(q[1])), z, f))
    return out


def test_batch_equals_sequential_in_any_order():
    ms = readings(12)
    a = Estimator(CFG)
    a.incorporate(ms, adapt=False)
    b = Estimator(CFG)
    for m in reversed(ms):
        b.incorporate([m], adapt=False)
    np.testing.assert_allclose(a.targets.probs, b.targets.probs, atol=1e-12)
    np.testing.assert_allclose(a.hazards.probs, b.hazards.probs, atol=1e-12)


def test_batch_equals_independent_brute_force_posterior():
    """Target posterior against a direct product of eq. 3 likelihoods over the prior."""
    ms = readings(6, seed=3)
    e = Estimator(CFG)
    prior = e.targets.probs.copy()
    sets = e.targets.sets
    e.incorporate(ms, adapt=False)
    post = prior.copy()
    model = CFG.sensor_model
    samples = e.tree.samples
    for m in ms:
        if m.f:
            continue
        g = model(np.array([m.position]), samples.points)[0]
        mu = np.add.reduceat(g, samples.offsets[:-1]) / samples.counts
        for s in range(len(sets)):
            p0 = (1 - CFG.p_fp) * np.prod([1 - mu[j] for j in sets[s] if j >= 0])
            post[s] *= p0 if m.z == 0 else 1 - p0
    post /= post.sum()
    np.testing.assert_allclose(e.targets.probs, post, atol=1e-12)


def test_keys_are_incorporated_once():
    ms = readings(5)
    e = Estimator(CFG)
    r1 = e.incorporate(ms + ms[:2], adapt=False)
    assert r1.n_new == 5
    p = e.targets.probs.copy()
    r2 = e.incorporate(ms, adapt=False)
    assert r2.n_new == 0
    np.testing.assert_array_equal(e.targets.probs, p)
    assert len(e.log) == 5


def test_copy_is_exact_and_independent():
    e = Estimator(CFG)
    e.incorporate(readings(8))
    c = e.copy()
    np.testing.assert_array_equal(c.targets.probs, e.targets.probs)
    assert c.tree.leaves == e.tree.leaves
    c.incorporate(readings(4, seed=9, robot=5))
    assert len(e.log) == 8
    assert c.tree.leaves != e.tree.leaves or not np.array_equal(c.targets.probs, e.targets.probs)


@pytest.mark.parametrize("rule", ["paper", "conserving"])
def test_sitting_on_a_target_refines_the_grid_there(rule):
    cfg = HazardSearchConfig(refine_rule=rule)
    e = Estimator(cfg)
    rng = np.random.default_rng(1)
    target = np.array([7.3, 12.1])
    model = cfg.sensor_model
    peak = 0.0
    for t in range(100):
        q = target  # sitting on the target
        p = 1 - (1 - cfg.p_fp) * (1 - model(q[None], target[None])[0, 0])
        e.incorporate([Measurement((0, 0, t), tuple(q), int(rng.random() < p), 0)])
        assert e.targets.n_cells == e.tree.n_leaves
        lab = e.tree.locate(target[None])[0]
        peak = max(peak, e.targets.occupancy()[lab])
    # every ancestor of the target's leaf exceeded tau_o (that is what split it) ...
    sx, sy = e.tree.leaf_size(e.tree.leaves[lab])
    assert sx == pytest.approx(cfg.min_leaf_size)
    # ... and so did the smallest leaf holding the target at some point
    assert peak > cfg.tau_o
    if rule == "conserving":  # the conserving split keeps the evidence: it stays above
        assert e.targets.occupancy()[lab] > 0.9


def test_cell_average_memo_rows_equal_recomputed_rows_and_are_shared():
    import pickle

    from hazard_search_env.beliefs.exact.belief import ModelMemo
    from hazard_search_env.core.models import cell_average

    memo = ModelMemo(max_rows=6)
    a, b = Estimator(CFG, memo), Estimator(CFG, memo)
    b.incorporate(readings(3), adapt=False)
    b.tree.split(0)  # b's tree now differs from a's: its rows must not be reused for a
    q = np.array([[3.0, 4.0], [10.0, 10.0], [19.5, 0.2]])
    for e in (a, b, a, b):
        np.testing.assert_array_equal(e.mu(q), cell_average(CFG.sensor_model, q, e.tree.samples))
        np.testing.assert_array_equal(
            e.alpha(q[::-1]), cell_average(CFG.failure_model, q[::-1], e.hazard_grid.samples))
    assert len(memo) == 6  # the oldest rows were dropped
    out = a.mu(q[:1])
    out[:] = -1.0  # callers get fresh arrays
    assert a.mu(q[:1]).min() >= 0.0
    assert len(pickle.loads(pickle.dumps(memo))) == 0
    with pytest.raises(ValueError, match="q"):
        a.mu(np.array([[np.nan, 1.0]]))


def test_same_measurements_in_any_order_give_bit_identical_beliefs():
    """Eq. 11 holds exactly: the batch likelihood is computed in key order, and a second belief
    with the same grid and batch reuses it from the shared memo."""
    from hazard_search_env.beliefs.exact.belief import ModelMemo

    ms = readings(9, seed=7)
    memo = ModelMemo()
    a, b = Estimator(CFG, memo), Estimator(CFG, memo)
    a.incorporate(ms)
    b.incorporate(ms[::-1])
    np.testing.assert_array_equal(a.targets.probs, b.targets.probs)
    np.testing.assert_array_equal(a.hazards.probs, b.hazards.probs)
    assert memo.hits == {"targets": 1, "hazards": 1}
    assert memo.misses == {"targets": 1, "hazards": 1}
    c = Estimator(CFG)  # its own memo: computed afresh, same bits
    c.incorporate(sorted(ms, key=lambda m: m.key[::-1]))
    np.testing.assert_array_equal(a.targets.probs, c.targets.probs)


def test_shared_memo_keeps_configs_apart_and_readings_are_checked():
    from hazard_search_env.beliefs.exact.belief import ModelMemo

    ms = readings(6, seed=2)
    memo = ModelMemo()
    cfg_b = CFG.replace(p_fp=0.4)
    a, b = Estimator(CFG, memo), Estimator(cfg_b, memo)
    a.incorporate(ms)
    b.incorporate(ms)
    alone = Estimator(cfg_b)
    alone.incorporate(ms)
    np.testing.assert_array_equal(b.targets.probs, alone.targets.probs)
    assert not np.array_equal(a.targets.probs, b.targets.probs)
    bad = Measurement((9, 0, 0), (1.0, 1.0), 2, 0)
    with pytest.raises(ValueError, match="z must be 0 or 1"):
        Estimator(CFG).incorporate([bad])
    with pytest.raises(ValueError, match="f must be 0 or 1"):
        Estimator(CFG).incorporate([Measurement((9, 0, 0), (1.0, 1.0), 0, -1)])
    with pytest.raises(ValueError, match="max_rows"):
        ModelMemo(max_rows=0)
