"""``env.view(agent)``: read-only, no mutation of the belief, neighbours exactly those in R_c."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hazard_search_env.env.parallel import HazardSearchParallelEnv
from hazard_search_env.env.views import ReadOnlyBelief, RobotView

SMALL = dict(n_robots=5, width=10.0, height=10.0, root_cells=(2, 2), max_leaves=16,
             max_targets=2, max_hazards=1, hazard_cells=(4, 4), hazard_base_clearance=2.0,
             comm_radius=3.0)
# robot 0 at the centre; 1 inside R_c, 2 exactly on R_c (|d| = 3: the disk is closed),
# 3 just outside (3.01 m), 4 far from 0 (3.9 m) but 2.5 m from 3; 1 and 2 are 3.6 m apart
ROBOTS = [[5.0, 5.0], [3.0, 5.0], [5.0, 8.0], [8.01, 5.0], [8.01, 2.5]]


@pytest.fixture
def env():
    e = HazardSearchParallelEnv(**SMALL)
    e.reset(seed=3, options={"robots": ROBOTS, "targets": [[2.0, 2.0]], "hazards": []})
    return e


def _brute_neighbors(q, i, radius):
    return [j for j in range(len(q)) if j != i
            and np.hypot(*(np.asarray(q[j]) - np.asarray(q[i]))) <= radius]


def test_neighbors_are_exactly_the_robots_within_comm_radius(env):
    expected = {0: [1, 2], 1: [0], 2: [0], 3: [4], 4: [3]}
    for i, agent in enumerate(env.possible_agents):
        v = env.view(agent)
        assert v.index == i and v.agent == agent
        assert _brute_neighbors(ROBOTS, i, SMALL["comm_radius"]) == expected[i]
        assert v.neighbor_indices.tolist() == expected[i]
        assert v.neighbors == tuple(f"robot_{j}" for j in expected[i])
        np.testing.assert_array_equal(v.position, ROBOTS[i])
        np.testing.assert_array_equal(v.neighbor_positions,
                                      np.array(ROBOTS, dtype=float)[expected[i]].reshape(-1, 2))
        np.testing.assert_array_equal(v.neighbor_offsets, v.neighbor_positions - v.position)
        np.testing.assert_array_equal(v.team_positions[0], v.position)
        assert v.team_positions.shape == (1 + len(expected[i]), 2)


def test_neighbors_follow_the_robots_after_random_steps():
    env = HazardSearchParallelEnv(**{**SMALL, "comm_radius": 2.5})
    env.reset(seed=11)
    rng = np.random.default_rng(0)
    for _ in range(8):
        env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
        q = env.world.positions
        for i, a in enumerate(env.possible_agents):
            assert env.view(a).neighbor_indices.tolist() == _brute_neighbors(q, i, 2.5)


def test_view_arrays_are_read_only_snapshots(env):
    v = env.view("robot_0")
    for arr in (v.position, v.neighbor_positions, v.neighbor_indices):
        with pytest.raises(ValueError, match="read-only"):
            arr[...] = 0
    with pytest.raises(dataclasses.FrozenInstanceError):
        v.position = np.zeros(2)
    before = v.position.copy()
    env.step({a: np.array([1.0, 0.0]) for a in env.agents})
    np.testing.assert_array_equal(v.position, before)  # a copy, not the world's array
    assert not np.shares_memory(v.position, env.world.positions)
    assert v.t == 0 and env.view("robot_0").t == 1


def test_the_view_holds_no_ground_truth(env):
    v = env.view("robot_0")
    assert isinstance(v, RobotView)
    fields = {f.name for f in dataclasses.fields(v)}
    assert fields == {"agent", "index", "position", "belief", "neighbors", "neighbor_indices",
                      "neighbor_positions", "t", "config"}
    assert not hasattr(v, "world") and not hasattr(v, "targets") and not hasattr(v, "env")


def test_read_only_belief_has_no_incorporate_and_cannot_change_the_belief(env):
    rb = env.view("robot_0").belief
    assert isinstance(rb, ReadOnlyBelief)
    assert not hasattr(rb, "incorporate")
    for name in dir(rb):  # no public mutation of any kind
        assert not name.startswith(("incorporate", "reset", "set", "update", "merge",
                                    "split")), name
    with pytest.raises(AttributeError):
        rb.anything = 1  # __slots__: no new attributes
    env.step({a: np.array([0.5, 0.5]) for a in env.agents})
    log = rb.log
    assert isinstance(log, tuple) and len(log) >= 1  # a copy: the belief's own log is safe
    n = len(env.beliefs[0].log)
    with pytest.raises((TypeError, AttributeError)):
        log.append(None)
    assert len(env.beliefs[0].log) == n


def test_read_only_belief_answers_are_the_beliefs_own(env):
    env.step({a: np.array([0.5, -0.5]) for a in env.agents})
    b = env.beliefs[2]
    rb = env.view("robot_2").belief
    q = np.array([[4.0, 6.0], [6.5, 7.5]])
    assert rb.version == b.version and rb.config is b.config
    assert rb.n_target_cells == b.n_target_cells
    np.testing.assert_array_equal(rb.target_bounds, b.target_bounds)
    np.testing.assert_array_equal(rb.target_centers, b.target_centers)
    np.testing.assert_array_equal(rb.hazard_bounds, b.hazard_bounds)
    np.testing.assert_array_equal(rb.target_occupancy(), b.target_occupancy())
    np.testing.assert_array_equal(rb.hazard_occupancy(), b.hazard_occupancy())
    np.testing.assert_array_equal(rb.map_positions(), b.map_positions())
    np.testing.assert_array_equal(rb.mu(q), b.mu(q))
    np.testing.assert_array_equal(rb.alpha(q), b.alpha(q))
    for x, y in zip(rb.mu_and_gradient(q), b.mu_and_gradient(q), strict=True):
        np.testing.assert_array_equal(x, y)
    assert rb.entropy() == b.entropy() and rb.expected_targets() == b.expected_targets()
    assert rb.information(q[:1]) == b.information(q[:1])
    g1, i1 = rb.information_gradient(q, "sn")
    g2, i2 = b.information_gradient(q, "sn")
    np.testing.assert_array_equal(g1, g2)
    assert i1 == i2
    # asking does not change the belief
    assert rb.version == b.version


def test_view_is_refused_before_reset_and_for_unknown_agents():
    env = HazardSearchParallelEnv(**SMALL)
    with pytest.raises(RuntimeError, match="before reset"):
        env.view("robot_0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="unknown agent"):
        env.view("robot_9")
