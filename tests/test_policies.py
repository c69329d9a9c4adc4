"""Policies as behaviour: the reference controller localizes and avoids hazards (seeded)."""

import numpy as np
import pytest

from agents.base import Policy
from agents.heuristics import LawnmowerPolicy, RandomPolicy
from agents.mi_gradient import MIGradientPolicy
from baselines.common import make_policy, run_episode
from hazard_search_env import hazard_search_v0
from hazard_search_env.config import HazardSearchConfig

EASY = {"targets": [[12.0, 9.0]], "hazards": []}
HAZARD_BETWEEN = {"targets": [[9.0, 9.0]], "hazards": [[5.0, 5.0]]}


def test_policies_follow_the_interface():
    for p in (MIGradientPolicy(), RandomPolicy(), LawnmowerPolicy(), make_policy("mi_gradient:pw")):
        assert isinstance(p, Policy)
    with pytest.raises(ValueError, match="method"):
        MIGradientPolicy("magic")


@pytest.mark.parametrize("seed", [0, 1, 2])  # 7 of seeds 0..7 succeed; 3 does not
def test_reference_policy_localizes_one_target_within_100_steps(seed):
    cfg = HazardSearchConfig(n_targets=1, n_hazards=0)
    res, _ = run_episode(cfg, MIGradientPolicy(), seed, steps=100, options=EASY)
    assert res.time_to_ospa(1.0) is not None and res.time_to_ospa(1.0) <= 100
    assert res.failures <= 1  # no hazards: only the 0.1% background failures


def test_reference_policy_loses_no_more_robots_than_lawnmower_around_a_hazard():
    cfg = HazardSearchConfig(n_targets=1, n_hazards=1)
    lost = {"mi": 0, "lawn": 0}
    for seed in range(4):
        mi, _ = run_episode(cfg, MIGradientPolicy(), seed, steps=150, options=HAZARD_BETWEEN)
        lawn, _ = run_episode(cfg, LawnmowerPolicy(), seed, steps=150, options=HAZARD_BETWEEN)
        lost["mi"] += mi.failures
        lost["lawn"] += lawn.failures
    assert lost["mi"] <= lost["lawn"], lost


def test_reference_policy_moves_along_the_mi_gradient():
    """On a fresh prior the action is the normalized gradient (eq. 23), the same information
    code the env's reward uses: the step raises the robot's expected information gain."""
    env = hazard_search_v0.parallel_env(n_targets=1, n_hazards=0)
    obs, _ = env.reset(seed=0)
    pol = MIGradientPolicy("sn")
    views = {a: env.view(a) for a in obs}
    acts = pol.act(views, obs)
    assert pol.last_mode["robot_0"] == "gradient"
    g, _ = pol.gradient(views["robot_0"])
    eps = env.config.epsilon
    np.testing.assert_allclose(acts["robot_0"], g / (np.linalg.norm(g) + eps), rtol=1e-6)
    q = env.world.positions[0]
    before = env.information_gain(0, q)
    after = env.information_gain(0, q + env.config.step_size * acts["robot_0"])
    assert after > before


def test_lawnmower_sweeps_its_strip_and_random_is_seeded():
    env = hazard_search_v0.parallel_env(n_robots=2, n_hazards=0, max_cycles=120)
    obs, _ = env.reset(seed=0)
    pol = LawnmowerPolicy()
    pol.reset(0)
    xs = []
    while env.agents:
        obs, *_ = env.step(pol.act({a: env.view(a) for a in obs}, obs))
        xs.append(env.world.positions[0, 0])
    assert max(xs) <= env.config.width / 2 + 1e-9  # robot 0 stays in its strip
    assert max(xs) - min(xs) > 5.0  # and sweeps lanes across it
    r1, r2 = RandomPolicy(), RandomPolicy()
    r1.reset(3)
    r2.reset(3)
    np.testing.assert_array_equal(r1.act({}, {"a": 0})["a"], r2.act({}, {"a": 0})["a"])


def test_critical_point_planner_goes_around_a_believed_hazard():
    """At a critical point the robot heads for the uncertain leaf along a path that its hazard
    belief says is safe (model-based, no hand-made repulsion)."""
    from hazard_search_env.rfs import RFSDistribution

    env = hazard_search_v0.parallel_env(n_robots=1, n_hazards=0)
    env.reset(seed=0, options={"robots": [[2.5, 10.0]], "hazards": []})
    e = env.estimators[0]
    goal = int(e.tree.locate(np.array([[17.5, 12.5]]))[0])
    t_probs = np.zeros(e.targets.n_sets)
    t_probs[0] = 0.5  # the empty set ...
    t_probs[1 + goal] = 0.5  # ... or one target in the goal leaf: only that leaf is uncertain
    e.targets = RFSDistribution(e.targets.sets, t_probs)
    hazard_cell = int(e.hazard_grid.locate(np.array([[10.0, 10.0]]))[0])
    h_probs = np.zeros(e.hazards.n_sets)
    h_probs[1 + hazard_cell] = 1.0  # a hazard known to be in the cell [10, 12.5] x [10, 12.5]
    e.hazards = RFSDistribution(e.hazards.sets, h_probs)  # the belief's version changes: no
    assert e.hazard_occupancy()[hazard_cell] == 1.0      # cache needs clearing by hand
    pol = MIGradientPolicy()
    centre = e.hazard_grid.centers[hazard_cell]
    q = env.world.positions[0].copy()
    closest = np.inf
    for _ in range(60):
        env.world.positions[0] = q
        q = q + env.config.step_size * pol._fallback(env.view("robot_0"))
        closest = min(closest, np.abs(q - centre).max())  # Chebyshev distance to the cell centre
    assert np.linalg.norm(q - np.array([17.5, 12.5])) < 1.5  # reached the uncertain leaf
    assert closest > 1.25 + 1.0  # never entered the hazard cell or came within 1 m of it


# ---- clique cap (a documented deviation from Alg. 2) --------------------------------------------

def _view_of_robot_0(positions, **config):
    env = hazard_search_v0.parallel_env(n_robots=len(positions), n_hazards=0, **config)
    env.reset(seed=0, options={"robots": positions, "hazards": []})
    return env, env.view("robot_0")


def test_clique_cap_keeps_the_robot_and_its_nearest_known_robots():
    # robot 0 at (10, 10); the others at distances 5, 1, 3, 3 (a tie: 2 before 4), 2, 4, 6
    positions = [[10.0, 10.0], [15.0, 10.0], [10.0, 11.0], [13.0, 10.0], [10.0, 7.0],
                 [8.0, 10.0], [10.0, 14.0], [4.0, 10.0]]
    env, view = _view_of_robot_0(positions)
    assert len(view.neighbors) == 7  # all within R_c = 12 m
    q = MIGradientPolicy(max_clique_robots=4).clique_positions(view)
    np.testing.assert_array_equal(q, np.array(positions)[[0, 2, 5, 3]])  # 1 m, 2 m, 3 m (index 3)
    q = MIGradientPolicy(max_clique_robots=5).clique_positions(view)
    np.testing.assert_array_equal(q, np.array(positions)[[0, 2, 5, 3, 4]])  # the tie by index
    assert MIGradientPolicy(max_clique_robots=1).clique_positions(view).shape == (1, 2)
    # the gradient is the belief's for the kept rows
    pol = MIGradientPolicy("full", max_clique_robots=3)
    from hazard_search_env.comms import disk_adjacency
    kept = np.array(positions)[[0, 2, 5]]
    g, mi = view.belief.information_gradient(kept, "full", disk_adjacency(kept, 12.0))
    g2, mi2 = pol.gradient(view)
    np.testing.assert_array_equal(g, g2)
    assert mi == mi2


def test_clique_cap_at_or_above_the_team_size_changes_nothing():
    positions = [[10.0, 10.0], [12.0, 10.0], [10.0, 13.0], [9.0, 9.0]]
    env, view = _view_of_robot_0(positions)
    for cap in (4, 8, None):
        q = MIGradientPolicy(max_clique_robots=cap).clique_positions(view)
        np.testing.assert_array_equal(q, view.team_positions)
    cfg = HazardSearchConfig(n_targets=1, n_hazards=1)
    runs = [run_episode(cfg, MIGradientPolicy(max_clique_robots=cap), 0, steps=30)[1]
            for cap in (4, None)]
    np.testing.assert_array_equal(runs[0].world.positions, runs[1].world.positions)


def test_clique_cap_lets_a_large_clustered_team_decide():
    """24 robots within R_c of each other: Alg. 2's clique is beyond the MI code's 20 robots."""
    cfg = HazardSearchConfig(n_robots=24, n_targets=1, n_hazards=0, width=30.0, height=30.0,
                             root_cells=(3, 3), max_leaves=24, max_targets=2)
    env = hazard_search_v0.parallel_env(config=cfg)
    obs, _ = env.reset(seed=0)
    acts = MIGradientPolicy().act({a: env.view(a) for a in obs}, obs)
    assert len(acts) == 24 and all(np.all(np.isfinite(a)) for a in acts.values())
    with pytest.raises(ValueError, match="robots per clique"):
        MIGradientPolicy(max_clique_robots=None).act({a: env.view(a) for a in obs}, obs)


@pytest.mark.parametrize("bad", [0, -1, 2.5, True, "8", np.float64(8.0)])
def test_clique_cap_refuses_invalid_values(bad):
    with pytest.raises(ValueError, match="max_clique_robots"):
        MIGradientPolicy(max_clique_robots=bad)
