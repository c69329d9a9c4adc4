"""Tests for ``hazard_search_env.core.likelihood.BinaryModel``: against the rfs likelihoods (bit for
bit), independent brute force (itertools, math.prod), and the world's ground-truth formula."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from hazard_search_env.beliefs.exact import rfs
from hazard_search_env.core import likelihood
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.core.likelihood import BinaryModel
from hazard_search_env.core.models import (
    TruncatedGaussian,
    cell_average,
    cell_average_and_gradient,
    lattice_samples,
)
from hazard_search_env.core.world import World

SENSOR = TruncatedGaussian(0.05, 2.0, 6.0)
FAILURE = TruncatedGaussian(0.1, 1.5, 2.0)


def bf_joint(m, k, probs, outcomes, leak):
    """prod_i P(o_i | S) for every set of at most k of m labels, by size then lexicographically."""
    out = []
    for s in range(k + 1):
        for c in itertools.combinations(range(m), s):
            total = 1.0
            for row, o in zip(probs, outcomes, strict=True):
                quiet = (1.0 - leak) * math.prod(1.0 - row[j] for j in c)
                total *= 1.0 - quiet if o else quiet
            out.append(total)
    return np.array(out)


def assert_same_bits(a, b):
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and a.dtype == b.dtype
    assert a.tobytes() == b.tobytes()


@pytest.mark.parametrize("m, k, n", [(6, 2, 1), (7, 3, 4), (22, 4, 3), (64, 2, 5), (5, 2, 20)])
def test_joint_likelihood_is_the_rfs_likelihood_bit_for_bit(m, k, n):
    rng = np.random.default_rng(m * 100 + k * 10 + n)
    sets = rfs.enumerate_sets(m, k)
    p = rng.uniform(0.0, 0.9, (n, m)) * (rng.random((n, m)) < 0.6)
    o = (rng.random(n) < 0.4).astype(int)
    shuffled = sets[rng.permutation(len(sets))]
    for leak in (0.0, 0.01, 0.3):
        model = BinaryModel(None, leak)
        for arr in (sets, shuffled):
            for log in (False, True):
                got = model.joint_likelihood(arr, p, o, log=log)
                assert_same_bits(got, rfs.joint_survival_likelihood(arr, p, o, leak, log=log))
                assert_same_bits(got, rfs.joint_detection_likelihood(arr, p, o, leak, log=log))
                assert_same_bits(model.joint_likelihood(arr, p, o, log=log, check=False), got)


@pytest.mark.parametrize("m, k", [(4, 2), (6, 3), (3, 3)])
def test_joint_likelihood_brute_force(m, k):
    rng = np.random.default_rng(m + 7 * k)
    n = 4
    p = rng.uniform(0.0, 0.95, (n, m)) * (rng.random((n, m)) < 0.7)
    o = np.array([1, 0, 1, 0])
    for leak in (0.0, 0.02):
        model = BinaryModel(FAILURE, leak)
        ref = bf_joint(m, k, p, o, leak)
        got = model.joint_likelihood(rfs.enumerate_sets(m, k), p, o)
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-300)
        logl = model.joint_likelihood(rfs.enumerate_sets(m, k), p, o, log=True)
        with np.errstate(divide="ignore"):  # leak 0: the empty set cannot explain an event
            np.testing.assert_allclose(logl, np.log(ref), rtol=1e-11)


def test_quiet_and_event_are_the_noisy_or():
    rng = np.random.default_rng(1)
    product = np.r_[rng.random(50), 0.0, 1.0, 1.0 - 1e-12]
    for leak in (0.0, 0.001, 0.01, 0.5, 1.0):
        model = BinaryModel(None, leak)
        assert_same_bits(model.quiet(product), (1.0 - leak) * product)
        assert_same_bits(model.event(product), leak + (1.0 - leak) * (1.0 - product))
        np.testing.assert_allclose(model.quiet(product) + model.event(product), 1.0, atol=1e-15)
        # the one-cell case against the brute force of eq. (2) / (3)
        for p in (0.0, 0.3, 1.0):
            assert model.quiet(1.0 - p) == pytest.approx((1 - leak) * (1 - p), abs=1e-16)
            assert model.event(1.0 - p) == pytest.approx(1 - (1 - leak) * (1 - p), abs=1e-16)


def test_event_probability_is_the_world_formula_bit_for_bit():
    cfg = HazardSearchConfig()
    rng = np.random.default_rng(2)
    world = World(cfg, rng, targets=[[9.0, 9.0], [12.0, 4.0], [3.0, 15.0]],
                  hazards=[[5.0, 5.0], [6.0, 7.0]])
    for q in (world.positions, rng.uniform(0.0, 20.0, (9, 2)), np.array([[5.5, 5.5]])):
        det = cfg.detection.event_probability(q, world.targets)
        fail = cfg.failure.event_probability(q, world.hazards)
        assert_same_bits(det, world.detection_probability(q))
        assert_same_bits(fail, world.failure_probability(q))
        # brute force: 1 - (1 - leak) prod_x (1 - g(q_i, x))
        for i, qi in enumerate(q):
            ref = 1 - (1 - cfg.p_fp) * math.prod(1 - float(SENSOR(qi[None], x[None])[0, 0])
                                                 for x in world.targets)
            assert det[i] == pytest.approx(ref, abs=1e-15)
    # no true points: the product is 1 for every robot (the world returns the scalar)
    empty = World(cfg, rng, targets=np.zeros((0, 2)), hazards=np.zeros((0, 2)))
    fail = cfg.failure.event_probability(empty.positions, empty.hazards)
    assert fail.shape == (cfg.n_robots,)
    assert np.all(fail == empty.failure_probability())
    det = cfg.detection.event_probability(empty.positions, empty.targets)
    assert np.all(det == empty.detection_probability())


def test_cell_averages_delegate_to_models():
    cfg = HazardSearchConfig()
    samples = lattice_samples(np.array([[0, 0, 2.5, 2.5], [2.5, 0, 5, 2.5], [0, 2.5, 5, 5.0]]),
                              cfg.sample_spacing)
    q = np.array([[1.0, 1.0], [4.0, 3.5]])
    assert_same_bits(cfg.detection.cell_average(q, samples), cell_average(SENSOR, q, samples))
    assert_same_bits(cfg.failure.cell_average(q, samples), cell_average(FAILURE, q, samples))
    for a, b in zip(cfg.failure.cell_average_and_gradient(q, samples),
                    cell_average_and_gradient(FAILURE, q, samples), strict=True):
        assert_same_bits(a, b)
    with pytest.raises(ValueError, match="kernel"):
        BinaryModel(None, 0.01).cell_average(q, samples)
    with pytest.raises(ValueError, match="kernel"):
        BinaryModel(None, 0.01).event_probability(q, np.zeros((1, 2)))


def test_config_models_are_frozen_hashable_and_equal_by_value():
    cfg = HazardSearchConfig()
    assert cfg.detection == BinaryModel(cfg.sensor_model, cfg.p_fp)
    assert cfg.failure == BinaryModel(cfg.failure_model, cfg.p_f)
    assert cfg.detection.kernel == SENSOR and cfg.failure.kernel == FAILURE
    assert hash(cfg.detection) == hash(HazardSearchConfig().detection)
    memo = {cfg.detection: "targets", cfg.failure: "hazards"}
    assert memo[HazardSearchConfig().failure] == "hazards"
    assert cfg.replace(p_fp=0.02).detection not in memo
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.detection.leak = 0.5
    assert likelihood.leak_model(0.01) is likelihood.leak_model(np.float64(0.01))
    assert likelihood.leak_model(0.01) == BinaryModel(None, 0.01)


def test_bad_models_raise():
    with pytest.raises(ValueError, match="leak"):
        BinaryModel(None, 1.5)
    with pytest.raises(ValueError, match="leak"):
        BinaryModel(None, float("nan"))
    with pytest.raises(ValueError, match="kernel"):
        BinaryModel("g_s", 0.1)
    with pytest.raises(ValueError, match="outcomes"):
        BinaryModel(None, 0.1).joint_likelihood(rfs.enumerate_sets(3, 1), np.zeros((1, 3)), [2])
    with pytest.raises(ValueError, match="probs"):
        BinaryModel(None, 0.1).joint_likelihood(rfs.enumerate_sets(3, 1), np.ones((1, 3)) * 2,
                                                [1])
