"""Tests for ``hazard_search_env.core.control`` (eq. 23): the controller's direction, the world's
displacement and their composition ``control_step``."""

from __future__ import annotations

import numpy as np
import pytest

from hazard_search_env.beliefs.exact import information
from hazard_search_env.core import control
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.core.world import World, clip_to_world


def test_direction_is_the_reference_controllers_arithmetic():
    rng = np.random.default_rng(0)
    for g in (*rng.normal(size=(20, 2)) * 10.0 ** rng.integers(-8, 3, (20, 1)),
              np.zeros(2), np.array([3.0, 4.0])):
        for eps in (1e-6, 1.0):
            a = control.direction(g, eps)
            norm = float(np.linalg.norm(g))  # what agents/mi_gradient.py computes today
            assert a.tobytes() == (g / (norm + eps)).tobytes()
            assert np.linalg.norm(a) < 1.0
            np.testing.assert_allclose(a * (np.hypot(*g) + eps), g, rtol=1e-14, atol=0)
    np.testing.assert_allclose(control.direction(np.array([3.0, 4.0]), 1.0), [0.5, 2 / 3])
    assert np.all(control.direction(np.zeros(2), 1e-6) == 0.0)


def test_displacement_is_world_move_bit_for_bit():
    cfg = HazardSearchConfig()
    rng = np.random.default_rng(1)
    world = World(cfg, rng, robots=rng.uniform(2.0, 18.0, (cfg.n_robots, 2)))
    for _ in range(20):
        a = rng.uniform(-1.0, 1.0, (cfg.n_robots, 2)) * rng.choice([0.1, 1.0, 3.0])
        before = world.positions.copy()
        expected = clip_to_world(before + control.displacement(a, cfg.step_size), cfg)
        world.move(a)
        assert world.positions.tobytes() == expected.tobytes()
    d = control.displacement(np.array([[3.0, 4.0], [0.3, 0.4], [0.0, 0.0]]), 0.5)
    np.testing.assert_allclose(d, [[0.3, 0.4], [0.15, 0.2], [0.0, 0.0]], rtol=1e-15)
    assert np.all(np.linalg.norm(control.displacement(rng.normal(size=(50, 2)) * 5, 0.5),
                                 axis=1) <= 0.5 + 1e-15)


def test_control_step_composes_direction_and_displacement():
    rng = np.random.default_rng(2)
    q = rng.uniform(0.0, 20.0, (7, 2))
    g = rng.normal(size=(7, 2)) * 10.0 ** rng.integers(-7, 2, (7, 1))
    g[3] = 0.0
    for k, eps in ((0.5, 1e-6), (0.3, 0.1), (2.0, 1.0)):
        out = control.control_step(q, g, k=k, eps=eps)
        actions = np.array([control.direction(row, eps) for row in g])
        assert out.tobytes() == (q + control.displacement(actions, k)).tobytes()
        ref = q + k * g / (np.linalg.norm(g, axis=1, keepdims=True) + eps)  # eq. (23)
        np.testing.assert_allclose(out, ref, rtol=1e-15, atol=1e-15)
        assert np.all(np.linalg.norm(out - q, axis=1) < k)
    assert information.control_step is control.control_step
    with pytest.raises(ValueError, match="eps"):
        control.control_step(q, g, eps=0.0)
    with pytest.raises(ValueError, match="k"):
        control.control_step(q, g, k=-1.0)
