"""The PettingZoo env and its Gymnasium views: library checkers, determinism, behaviour, errors."""

import functools
import pickle
import types
import warnings

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pettingzoo.test import (
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
)

import hazard_search_env  # noqa: F401  (registers the Gymnasium ids)
from hazard_search_env import hazard_search_v0
from hazard_search_env.core.config import HazardSearchConfig

SMALL = dict(n_robots=2, width=10.0, height=10.0, root_cells=(2, 2), max_leaves=16,
             max_targets=2, max_hazards=1, hazard_cells=(4, 4), max_cycles=30,
             hazard_base_clearance=2.0)
small_module = types.SimpleNamespace(
    env=functools.partial(hazard_search_v0.env, **SMALL),
    parallel_env=functools.partial(hazard_search_v0.parallel_env, **SMALL),
)


def rollout(env, seed, steps, policy_seed=0, options=None):
    obs, _ = env.reset(seed=seed, options=options)
    rng = np.random.default_rng(policy_seed)
    trace = [np.concatenate([obs[a] for a in env.possible_agents])]
    for _ in range(steps):
        if not env.agents:
            break
        acts = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents}
        obs, rew, term, trunc, info = env.step(acts)
        trace.append(np.concatenate([obs[a] for a in env.possible_agents]
                                    + [np.array([rew[a] for a in env.possible_agents])]))
    return trace


def test_parallel_api():
    parallel_api_test(hazard_search_v0.parallel_env(**SMALL), num_cycles=40)


def test_parallel_seed():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        parallel_seed_test(functools.partial(hazard_search_v0.parallel_env, **SMALL),
                           num_cycles=10)


def test_aec_api():
    api_test(hazard_search_v0.env(**SMALL), num_cycles=20)


def test_max_cycles():
    max_cycles_test(small_module)


def test_render_headless():
    render_test(functools.partial(hazard_search_v0.env, **SMALL))
    env = hazard_search_v0.parallel_env(render_mode="rgb_array", **SMALL)
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    env.close()
    human = hazard_search_v0.parallel_env(render_mode="human", **SMALL)
    human.reset(seed=0)
    with pytest.warns(UserWarning, match="cannot open a window"):
        human.step({a: np.zeros(2) for a in human.agents})
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # warned once, not at every frame
        human.step({a: np.zeros(2) for a in human.agents})
    assert human._viewer.last_frame.shape == frame.shape  # headless: drawn, not shown
    human.close()


def test_pickle_round_trip_replays_the_same_rollout():
    env = hazard_search_v0.parallel_env(**SMALL)
    env.reset(seed=4)
    for _ in range(5):
        env.step({a: np.array([0.5, 0.3]) for a in env.agents})
    clone = pickle.loads(pickle.dumps(env))
    rng1, rng2 = np.random.default_rng(1), np.random.default_rng(1)
    for _ in range(10):
        a1 = {a: rng1.uniform(-1, 1, 2) for a in env.agents}
        a2 = {a: rng2.uniform(-1, 1, 2) for a in clone.agents}
        o1, r1, *_ = env.step(a1)
        o2, r2, *_ = clone.step(a2)
        for a in env.possible_agents:
            np.testing.assert_array_equal(o1[a], o2[a])
            assert r1[a] == r2[a]


def test_determinism_over_300_steps_with_failures_and_refinement():
    cfg = dict(SMALL, max_cycles=300, n_hazards=1, n_targets=2, hazard_base_clearance=1.0)
    e1 = hazard_search_v0.parallel_env(**cfg)
    e2 = hazard_search_v0.parallel_env(**cfg)
    opts = {"hazards": [[2.5, 2.0]], "targets": [[3.5, 1.0], [3.0, 7.0]]}
    t1 = rollout(e1, seed=11, steps=300, options=opts)
    t2 = rollout(e2, seed=11, steps=300, options=opts)
    assert len(t1) == len(t2) == 301
    for a, b in zip(t1, t2, strict=True):
        np.testing.assert_array_equal(a, b)
    assert e1.world.failures.sum() > 0, "scenario should include failures"
    assert max(max(h) for h in e1.cells_history) > 4, "scenario should include refinement"
    t3 = rollout(hazard_search_v0.parallel_env(**cfg), seed=12, steps=20, options=opts)
    assert not all(np.array_equal(a, b) for a, b in zip(t1, t3, strict=False))


def test_observation_layout_is_named_and_consistent():
    env = hazard_search_v0.parallel_env(**SMALL)
    obs, _ = env.reset(seed=0)
    lay = env.observation_layout
    assert lay.size == env.observation_space("robot_0").shape[0]
    parts = lay.unpack(obs["robot_0"])
    p = lay.ego_pixels
    assert parts["ego_targets"].shape == (p, p) == (12, 12)
    # expected target count: prior E|X| spread over pixels; the global map integrates to it
    e = env.estimators[0]
    assert parts["global_targets"].sum() == pytest.approx(e.expected_targets(), rel=1e-5)
    # the robot starts near the lower-left corner: the left and lower pixels are outside
    assert parts["ego_outside"][0, 0] == 1.0 and parts["ego_outside"][-1, -1] == 0.0
    q = env.world.positions[0]
    np.testing.assert_allclose(parts["state"][:2], q / 10.0, rtol=1e-6)
    # observations are fresh arrays
    obs["robot_0"][:] = -5
    assert env.observation_space("robot_0").contains(env._observe(0))


@settings(max_examples=40, deadline=None)
@given(st.floats(-8.0, 18.0), st.floats(-8.0, 18.0), st.integers(0, 3))
def test_separable_pixel_grid_equals_the_general_raster(x, y, n_split):
    from hazard_search_env.beliefs.exact.quadtree import Quadtree
    from hazard_search_env.env.observation import PixelGrid, pixel_bounds, spread_over_pixels

    tree = Quadtree(10.0, 10.0, (4, 4), min_leaf_size=1.25, max_leaves=48, sample_spacing=0.75)
    for j in range(n_split):
        tree.split(j * 3)
    occ = np.random.default_rng(n_split).random(tree.n_leaves)
    grid = PixelGrid((x, y), (1.0, 1.0), (12, 12))
    pix = pixel_bounds(np.array([x, y]), 1.0, (12, 12))
    np.testing.assert_array_equal(grid.bounds(), pix)
    np.testing.assert_allclose(grid.spread(tree.bounds, occ),
                               spread_over_pixels(tree.bounds, occ, pix), rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(grid.spreader(tree.bounds)(occ),
                                  spread_over_pixels(tree.bounds, occ, pix))
    both = grid.spread_many([tree.bounds, tree.bounds[::-1]], [occ, occ[::-1]])
    np.testing.assert_allclose(both[1], both[0], rtol=1e-12, atol=1e-15)
    cx, cy = 0.5 * (pix[:, 0] + pix[:, 2]), 0.5 * (pix[:, 1] + pix[:, 3])
    np.testing.assert_array_equal(grid.centres_outside(10.0, 10.0),
                                  (cx < 0) | (cx > 10) | (cy < 0) | (cy > 10))


def test_failed_robot_is_replaced_at_base_with_a_copy_of_the_base_belief():
    cfg = dict(SMALL, n_hazards=1, hazard_base_clearance=1.0)
    env = hazard_search_v0.parallel_env(**cfg)
    env.reset(seed=0, options={"hazards": [[5.0, 5.0]], "targets": [[8.0, 8.0]],
                               "robots": [[5.0, 5.0], [1.5, 1.0]]})
    for _ in range(30):
        _, rew, _, _, info = env.step({a: np.zeros(2) for a in env.agents})
        if info["robot_0"]["failed"]:
            break
    assert info["robot_0"]["failed"]
    assert rew["robot_0"] < 0
    np.testing.assert_allclose(env.world.positions[0], env.config.base_station)
    np.testing.assert_array_equal(env.estimators[0].hazards.probs, env.base_estimator.hazards.probs)
    # the base heard the failure at (5, 5): the hazard belief there rose
    e = env.base_estimator
    cell = e.hazard_grid.locate(np.array([[5.0, 5.0]]))[0]
    assert e.hazards.occupancy()[cell] > 1.0 / 16


def test_robot_driven_into_a_known_hazard_fails_at_the_model_rate():
    """Statistically, seeded: failure frequency at distance d matches 1-(1-p_f)(1-g_h(d))."""
    cfg = HazardSearchConfig(**SMALL)
    d = 0.8
    hits = 0
    n = 400
    from hazard_search_env.core.world import World

    rng = np.random.default_rng(123)
    for _ in range(n):
        w = World(cfg, rng, targets=[[9.0, 9.0]], hazards=[[5.0, 5.0]],
                  robots=[[5.0 + d, 5.0], [1.0, 1.0]])
        f, _ = w.sense()
        hits += f[0]
    p = 1 - (1 - cfg.p_f) * (1 - 0.9 * np.exp(-d**2 / 1.5**2))
    se = np.sqrt(p * (1 - p) / n)
    assert abs(hits / n - p) < 4 * se


def test_measurements_are_exchanged_only_within_comm_radius():
    cfg = dict(SMALL, comm_radius=3.0, n_hazards=0)
    env = hazard_search_v0.parallel_env(**cfg)
    env.reset(seed=0, options={"robots": [[1.0, 1.0], [9.0, 9.0]], "targets": [[5.0, 5.0]]})
    env.step({a: np.zeros(2) for a in env.agents})
    far = env.estimators[1]
    assert all(m.robot == 1 for m in far.log)  # never heard robot 0
    near = env.estimators[0]
    assert all(m.robot == 0 for m in near.log)
    assert any(m.robot == 0 for m in env.base_estimator.log)  # robot 0 is next to the base
    # bring them together: robot 1 receives robot 0's whole unshared history
    env.reset(seed=0, options={"robots": [[1.0, 1.0], [3.0, 1.0]], "targets": [[5.0, 5.0]]})
    env.step({a: np.zeros(2) for a in env.agents})
    assert {m.robot for m in env.estimators[1].log} == {0, 1}


def test_unshared_measurements_are_lost_with_a_failed_robot():
    cfg = dict(SMALL, comm_radius=2.0, n_hazards=1, hazard_base_clearance=1.0)
    env = hazard_search_v0.parallel_env(**cfg)
    env.reset(seed=1, options={"robots": [[5.0, 5.2], [9.5, 0.5]], "hazards": [[5.0, 5.0]],
                               "targets": [[8.0, 8.0]]})
    for _ in range(50):
        _, _, _, _, info = env.step({a: np.zeros(2) for a in env.agents})
        if info["robot_0"]["failed"]:
            break
    assert info["robot_0"]["failed"]
    steps = env.t
    # only the failure itself reached the base; robot 0's earlier readings are gone
    from_0 = [m for m in env.base_estimator.log if m.robot == 0]
    assert len(from_0) == 1 and from_0[0].f == 1 and from_0[0].step == steps


def test_shared_belief_is_one_estimator():
    env = hazard_search_v0.parallel_env(shared_belief=True, **SMALL)
    env.reset(seed=0)
    env.step({a: np.zeros(2) for a in env.agents})
    assert env.estimators[0] is env.estimators[1] is env.base_estimator
    assert len(env.base_estimator.log) == 2


def test_bad_input():
    env = hazard_search_v0.parallel_env(**SMALL)
    with pytest.raises(RuntimeError, match="before reset"):
        env.step({"robot_0": np.zeros(2)})
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step({"robot_0": np.array([np.nan, 0.0]), "robot_1": np.zeros(2)})
    with pytest.raises(ValueError, match="unknown agent"):
        env.step({"robot_7": np.zeros(2)})
    q0 = env.world.positions[0].copy()
    env.step({"robot_0": np.array([100.0, 0.0]), "robot_1": np.zeros(2)})
    assert np.linalg.norm(env.world.positions[0] - q0) == pytest.approx(env.config.step_size)
    with pytest.raises(ValueError, match="tau_o"):
        hazard_search_v0.parallel_env(tau_o=2.0)
    with pytest.raises(ValueError, match="unknown config keys"):
        hazard_search_v0.parallel_env(n_robot=3)
    with pytest.raises(ValueError, match="render_mode"):
        hazard_search_v0.parallel_env(render_mode="ascii")


def test_rewards_are_information_gains():
    # no hazards and a negligible background failure rate, so no robot can fail and every
    # step's reward is checked (a failure would change the reward, and is asserted away)
    env = hazard_search_v0.parallel_env(**SMALL, p_f=1e-12)
    env.reset(seed=0, options={"hazards": []})
    moves = [{"robot_0": np.array([1.0, 0.0]), "robot_1": np.zeros(2)},
             {"robot_0": np.array([0.0, 1.0]), "robot_1": np.array([0.0, 1.0])},
             {"robot_0": np.array([-1.0, 0.0]), "robot_1": np.array([1.0, 0.0])}]
    for actions in moves:
        step = env.config.step_size
        q = env.world.positions.copy()
        gains = [env.information_gain(i, q[i] + step * actions[a])
                 for i, a in enumerate(env.possible_agents)]
        _, rew, _, _, info = env.step(actions)
        for i, a in enumerate(env.possible_agents):
            assert not info[a]["failed"]
            np.testing.assert_allclose(env.world.positions[i], q[i] + step * actions[a])
            assert rew[a] == pytest.approx(gains[i], rel=1e-12)
            assert 0.0 < gains[i] < np.log(2)  # one binary reading
    for key in ("entropy", "expected_targets", "map_targets", "ospa", "gospa", "failures",
                "n_cells", "comm_graph"):
        assert key in info["robot_0"]


def test_gymnasium_registration_and_checkers():
    from gymnasium.utils.env_checker import check_env

    env = gym.make("HazardSearch-v0", **{k: v for k, v in SMALL.items() if k != "n_robots"})
    check_env(env.unwrapped, skip_render_check=True)
    env2 = gym.make("hazard_search_env:HazardSearch-v0", width=10.0, height=10.0,
                    root_cells=(2, 2), hazard_cells=(4, 4), max_leaves=16, max_targets=2)
    obs, _ = env2.reset(seed=0)
    assert env2.observation_space.contains(obs)
    team = gym.make("HazardSearchTeam-v0", **SMALL)
    obs, _ = team.reset(seed=0)
    assert obs.shape == team.observation_space.shape
    obs, r, term, trunc, _ = team.step(team.action_space.sample())
    assert isinstance(r, float)


@pytest.mark.parametrize("env_id", ["HazardSearch-v0", "HazardSearchTeam-v0"])
def test_sb3_env_checker(env_id):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env

    fields = dict(SMALL) if env_id == "HazardSearchTeam-v0" else {
        k: v for k, v in SMALL.items() if k != "n_robots"}
    env = gym.make(env_id, **fields)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, warn=True)  # raises on a broken API; warns on what SB3 dislikes
    # the checker's and Gymnasium's warnings are about the env (space bounds, dtypes, reset and
    # step contracts, render modes): none may appear; deprecations of other libraries may
    about_env = [w for w in caught
                 if any(p in w.filename for p in ("stable_baselines3", "gymnasium",
                                                   "hazard_search_env"))]
    assert not about_env, [f"{w.category.__name__}: {w.message}" for w in about_env]
    env.close()


def test_robot_sitting_on_a_target_raises_its_cell_above_tau_o():
    cfg = dict(SMALL, n_hazards=0, comm_radius=0.1, max_cycles=60)
    env = hazard_search_v0.parallel_env(**cfg)
    env.reset(seed=0, options={"targets": [[3.2, 6.9]], "hazards": [],
                               "robots": [[3.2, 6.9], [9.5, 0.5]]})
    peak = 0.0
    for _ in range(60):
        env.step({a: np.zeros(2) for a in env.agents})
        e = env.estimators[0]
        label = e.tree.locate(np.array([[3.2, 6.9]]))[0]
        peak = max(peak, e.target_occupancy()[label])
    assert peak > env.config.tau_o
    assert e.tree.leaf_size(e.tree.leaves[label])[0] < 5.0  # and the grid refined there
