"""The belief protocol on the exact filter, the per-robot views, and the step's phases."""

import copy
import pickle

import numpy as np
import pytest

from agents.mi_gradient import MIGradientPolicy
from baselines.common import ff_clique_cut, make_policy, run_episode
from hazard_search_env import hazard_search_v0
from hazard_search_env.beliefs.exact.belief import ExactBelief
from hazard_search_env.beliefs.exact.rfs import RFSDistribution
from hazard_search_env.beliefs.protocol import Belief
from hazard_search_env.core.comms import Communication, disk_adjacency
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.core.world import Measurement
from hazard_search_env.env.views import ReadOnlyBelief, RobotView

SMALL = dict(n_robots=3, width=10.0, height=10.0, root_cells=(2, 2), max_leaves=16,
             max_targets=2, max_hazards=1, hazard_cells=(4, 4), max_cycles=40,
             hazard_base_clearance=2.0, comm_radius=6.0)
QUERIES = ("target_occupancy", "hazard_occupancy", "expected_targets", "entropy",
           "map_positions")


def reading(robot, step, pos, z=0, f=0):
    return Measurement((robot, 0, step), pos, z, f)


def summaries(b):
    return [np.array(getattr(b, name)()) for name in QUERIES]


def test_exact_belief_implements_the_protocol():
    b = ExactBelief(HazardSearchConfig(**SMALL))
    assert isinstance(b, Belief)
    from hazard_search_env.beliefs.exact import belief as exact_belief

    with pytest.warns(DeprecationWarning, match="ExactBelief"):
        assert exact_belief.Estimator is ExactBelief
    assert b.target_bounds.shape == (b.n_target_cells, 4)
    np.testing.assert_allclose(b.target_centers, 0.5 * (b.target_bounds[:, :2]
                                                         + b.target_bounds[:, 2:]))
    assert b.hazard_bounds.shape == (16, 4)
    assert b.target_occupancy().sum() == pytest.approx(b.expected_targets())
    assert not b.target_occupancy().flags.writeable


def test_version_changes_with_every_state_change_and_caches_follow_it():
    cfg = HazardSearchConfig(**SMALL)
    b = ExactBelief(cfg)
    v0 = b.version
    occ0 = b.target_occupancy()
    assert b.version == v0 and b.target_occupancy() is occ0  # cached
    b.incorporate([reading(0, 1, (2.0, 2.0), z=1)])
    assert b.version != v0
    assert not np.array_equal(b.target_occupancy(), occ0)
    # an incorporate that brings nothing new keeps the version
    v1 = b.version
    b.incorporate([reading(0, 1, (2.0, 2.0), z=1)])
    assert b.version == v1
    # assigning a distribution changes the version: no cache needs clearing by hand
    probs = np.zeros(b.targets.n_sets)
    probs[0] = 1.0
    b.targets = RFSDistribution(b.targets.sets, probs)
    assert b.version != v1
    assert b.expected_targets() == 0.0 and b.entropy() == 0.0
    assert b.map_positions().shape == (0, 2)
    np.testing.assert_array_equal(b.target_occupancy(), 0.0)
    b.hazards = RFSDistribution(b.hazards.sets, np.eye(b.hazards.n_sets)[1])
    assert b.hazard_occupancy()[0] == 1.0
    with pytest.raises(ValueError, match="targets must have n_cells="):
        b.targets = RFSDistribution.uniform_prior(b.n_target_cells + 1, 2)
    with pytest.raises(ValueError, match="hazards must be an RFSDistribution"):
        b.hazards = np.ones(3)
    # grid adaptation changes it too
    b = ExactBelief(cfg)
    v2 = b.version
    for t in range(2, 30):
        b.incorporate([reading(0, t, (2.6, 2.6), z=1)])
    assert b.n_target_cells > 4 and b.version != v2


def test_copy_and_pickle_give_equal_independent_beliefs():
    b = ExactBelief(HazardSearchConfig(**SMALL))
    for t in range(1, 12):
        b.incorporate([reading(0, t, (2.6, 2.6), z=1), reading(1, t, (7.0, 7.0), f=t == 5)])
    for other in (b.copy(), copy.deepcopy(b), pickle.loads(pickle.dumps(b))):
        for x, y in zip(summaries(b), summaries(other), strict=True):
            np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(other.targets.probs, b.targets.probs)
        other.incorporate([reading(0, 50, (8.0, 2.0), z=1)])
        assert other.version != b.version
        assert not np.array_equal(other.targets.probs, b.targets.probs)
    assert b.copy().version == b.version  # a copy holds the same state
    assert pickle.loads(pickle.dumps(b))._cache == {}  # versions are process-local


def test_information_methods_agree_with_each_other_and_with_the_env_reward():
    env = hazard_search_v0.parallel_env(**SMALL)
    env.reset(seed=1)
    b = env.beliefs[0]
    q = env.world.positions
    g, here = b.information_gradient(q, "full", disk_adjacency(q, env.config.comm_radius))
    assert g.shape == (2,) and np.all(np.isfinite(g))
    assert here == pytest.approx(b.information(q[0]), rel=1e-12)
    assert env.information_gain(0) == b.information(q[0])
    # one robot alone: every method is the single-robot gradient
    for method in ("sn", "ff", "fi", "pw", "full"):
        g1, _ = b.information_gradient(q[:1], method)
        np.testing.assert_allclose(g1, b.information_gradient(q[:1], "sn")[0], rtol=1e-12)


def test_reward_is_the_information_under_the_beliefs_before_the_step():
    env = hazard_search_v0.parallel_env(**SMALL)
    env.reset(seed=2)
    acts = {a: np.array([0.7, 0.3]) for a in env.agents}
    before = [b.copy() for b in env.beliefs]
    _, rew, *_ = env.step(acts)
    q = env.world.positions
    for i, a in enumerate(env.possible_agents):
        if not env._failed[i]:
            assert rew[a] == before[i].information(q[i])


def test_views_are_read_only_and_hold_only_what_the_robot_knows():
    env = hazard_search_v0.parallel_env(**SMALL)
    env.reset(seed=0, options={"robots": [[1.0, 1.0], [4.0, 1.0], [9.0, 9.0]]})
    v = env.view("robot_0")
    assert isinstance(v, RobotView) and isinstance(v.belief, ReadOnlyBelief)
    assert not hasattr(v.belief, "incorporate") and not hasattr(v, "env")
    assert v.neighbors == ("robot_1",)  # robot 2 is beyond R_c = 6 m
    np.testing.assert_array_equal(v.neighbor_positions, [[4.0, 1.0]])
    np.testing.assert_array_equal(v.neighbor_offsets, [[3.0, 0.0]])
    np.testing.assert_array_equal(v.team_positions, [[1.0, 1.0], [4.0, 1.0]])
    for arr in (v.position, v.neighbor_positions, v.neighbor_indices):
        with pytest.raises(ValueError):
            arr[...] = 0
    b = env.beliefs[0]
    for name in QUERIES:
        np.testing.assert_array_equal(getattr(v.belief, name)(), getattr(b, name)())
    assert v.belief.version == b.version and v.config is env.config and v.t == 0
    with pytest.raises(RuntimeError, match="before reset"):
        hazard_search_v0.parallel_env(**SMALL).view("robot_0")


def test_a_belief_swapped_for_a_deep_copy_gives_an_identical_episode():
    cfg = dict(SMALL, max_cycles=60)

    def episode(swap_at):
        env = hazard_search_v0.parallel_env(**cfg)
        obs, _ = env.reset(seed=3)
        pol = MIGradientPolicy()
        pol.reset(3)
        trace = []
        while env.agents:
            if env.t == swap_at:
                env.estimators = [copy.deepcopy(e) for e in env.estimators]
                env.base_estimator = copy.deepcopy(env.base_estimator)
            obs, rew, _, _, infos = env.step(pol.act({a: env.view(a) for a in obs}, obs))
            trace.append((env.world.positions.copy(), [rew[a] for a in rew],
                          np.concatenate(list(obs.values())),
                          [infos[a]["entropy"] for a in infos]))
        return trace, env

    (ref, env_ref), (swapped, _) = episode(-1), episode(25)
    assert env_ref.world.failures.sum() + sum(max(h) > 4 for h in env_ref.cells_history) > 0
    for a, b in zip(ref, swapped, strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)


def test_reference_policy_honours_the_configured_approximation():
    cfg = HazardSearchConfig(**dict(SMALL, approximation="sn"))
    by_config, _ = run_episode(cfg, make_policy("mi_gradient"), 0, steps=25)
    explicit, _ = run_episode(cfg, make_policy("mi_gradient:sn"), 0, steps=25)
    ff, _ = run_episode(cfg, make_policy("mi_gradient:ff"), 0, steps=25)
    np.testing.assert_array_equal(by_config.entropy, explicit.entropy)
    assert not np.array_equal(by_config.entropy, ff.entropy)
    assert MIGradientPolicy().method_for(cfg) == "sn"
    assert "ff_cut_share" in ff.extra and "ff_cut_share" not in by_config.extra


def test_ff_cut_statistics_come_from_the_harness():
    env = hazard_search_v0.parallel_env(**dict(SMALL, comm_radius=3.0))
    env.reset(seed=0, options={"robots": [[3.0, 3.0], [5.5, 3.0], [8.0, 3.0]]})
    # 0-1 and 1-2 are within R_c, 0-2 are not, and all footprints overlap: robot 0 hears only
    # robot 1, so its clique is {0, 1}, while the uncut overlap graph joins all three
    size, cut = ff_clique_cut(env, env.view("robot_0"))
    assert (size, cut) == (2, True)
    size, cut = ff_clique_cut(env, env.view("robot_1"))
    assert (size, cut) == (3, False)
    assert not hasattr(MIGradientPolicy(), "clique_cut")


def test_route_delivers_notices_and_exchanges_in_one_place():
    c = Communication(n_robots=3, radius=3.0)
    q = np.array([[1.0, 1.0], [2.0, 1.0], [9.0, 9.0]])
    meas = [reading(i, 1, tuple(q[i])) for i in range(3)]
    adj, batches = c.route(1, q, (0.0, 0.0), meas, np.array([False, True, False]))
    # robot 1 failed: its notice reaches robot 0 (within R_c) and the base, not robot 2
    assert [m.key for m in batches[0]] == [(0, 0, 1), (1, 0, 1)]
    assert [m.robot for m in batches[2]] == [2]
    assert sorted(m.robot for m in batches[3]) == [0, 1]  # the notice and robot 0's reading
    assert not adj[1].any()  # a failed robot does not communicate
    assert c.own_logs[1] == []  # and its unshared log is lost


def test_in_place_updates_of_a_distribution_renew_the_belief_version():
    b = ExactBelief(HazardSearchConfig(**SMALL))
    occ = b.target_occupancy()
    v = b.version
    lik = np.ones(b.targets.n_sets)
    lik[1] = 50.0  # favour a target in cell 0
    b.targets.update(lik)  # in place, through the distribution's own method
    assert b.version != v
    assert b.target_occupancy()[0] > occ[0]
    d = b.targets
    assert d.copy().version == d.version
    assert pickle.loads(pickle.dumps(d)).version != d.version


def test_reading_information_equals_the_array_api_bit_for_bit():
    from hazard_search_env.beliefs.exact import information

    env = hazard_search_v0.parallel_env(**SMALL)
    env.reset(seed=4)
    for _ in range(15):
        env.step({a: np.array([0.8, 0.5]) for a in env.agents})
    b = env.beliefs[0]
    cfg = env.config
    q = env.world.positions[:1]
    mu, alpha = b.mu(q)[0], b.alpha(q)[0]
    t, h = b.targets, b.hazards
    typed = information.distribution_reading_information(t, h, mu, alpha, cfg.detection,
                                                         cfg.failure)
    arrays = information.single_robot_information(t.sets, t.probs, h.sets, h.probs, mu, alpha,
                                                  p_fp=cfg.p_fp, p_f=cfg.p_f, check=False)
    assert typed == arrays == b.information(q[0]) > 0
    with pytest.raises(ValueError, match="mu_i must have shape"):
        information.distribution_reading_information(t, h, mu[:-1], alpha, cfg.detection,
                                                     cfg.failure)


def test_models_and_cells_name_memo_keys_by_value():
    cfg = HazardSearchConfig(**SMALL)
    assert cfg.detection == HazardSearchConfig(**SMALL).detection
    assert hash(cfg.detection) == hash(HazardSearchConfig(**SMALL).detection)
    assert cfg.detection != cfg.replace(p_fp=0.02).detection
    assert cfg.detection != cfg.failure
    a, b = ExactBelief(cfg), ExactBelief(cfg)
    assert a.cells_key == b.cells_key
    for t in range(1, 30):
        a.incorporate([reading(0, t, (2.6, 2.6), z=1)])
    assert a.n_target_cells > 4 and a.cells_key != b.cells_key
