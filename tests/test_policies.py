"""Policies as behaviour: the reference controller localizes and avoids hazards (seeded)."""

import numpy as np
import pytest

from agents.base import Policy
from agents.heuristics import LawnmowerPolicy, RandomPolicy
from agents.mi_gradient import MIGradientPolicy
from baselines.common import make_policy, run_episode
from hazard_search_env import hazard_search_v0
from hazard_search_env.core.config import HazardSearchConfig

EASY = {"targets": [[12.0, 9.0]], "hazards": []}
HAZARD_BETWEEN = {"targets": [[9.0, 9.0]], "hazards": [[5.0, 5.0]]}


def test_policies_follow_the_interface():
    for p in (MIGradientPolicy(), RandomPolicy(), LawnmowerPolicy(), make_policy("mi_gradient:pw")):
        assert isinstance(p, Policy)
    with pytest.raises(ValueError, match="approximation"):
        MIGradientPolicy("magic")
    with pytest.warns(DeprecationWarning, match="approximation"):
        old = MIGradientPolicy(method="pw")
    assert old.approximation == "pw" == old.method and old.name == "mi_gradient:pw"


#: The localization seeds, fixed before looking at results, and the bar: at least 4 of the 6
#: episodes reach a mean OSPA < 1 m within 100 steps.  (Today 5 of 6 do, 8 of seeds 0..9.)
LOCALIZE_SEEDS = (0, 1, 2, 3, 4, 5)
LOCALIZE_MIN = 4
#: Background failures (p_f = 0.001 per robot and step, no hazards): 4 robots x 100 steps x 6
#: episodes give 2.4 expected; more than mean + 3 sd (7) would mean the policy causes them.
LOCALIZE_MAX_FAILURES = 7


@pytest.mark.slow  # ~15-19 s of the reference's decisions; pytest -m slow
def test_reference_policy_localizes_one_target_within_100_steps():
    cfg = HazardSearchConfig(n_targets=1, n_hazards=0)
    hits, failures = [], 0
    for seed in LOCALIZE_SEEDS:
        res, _ = run_episode(cfg, MIGradientPolicy(), seed, steps=100, options=EASY)
        hits.append(res.time_to_ospa(1.0))
        failures += res.failures
    reached = [t for t in hits if t is not None]
    assert len(reached) >= LOCALIZE_MIN, hits
    assert failures <= LOCALIZE_MAX_FAILURES, failures


@pytest.mark.slow  # ~15-19 s of the reference's decisions; pytest -m slow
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


def _lawnmower_run(n_robots=2, steps=120, seed=0, policy=None, **cfg):
    env = hazard_search_v0.parallel_env(n_robots=n_robots, n_hazards=0, max_cycles=steps, **cfg)
    obs, _ = env.reset(seed=seed)
    pol = policy or LawnmowerPolicy()
    pol.reset(seed)
    path, acts = [env.world.positions.copy()], []
    while env.agents:
        a = pol.act({x: env.view(x) for x in obs}, obs)
        acts.append(np.stack([a[x] for x in env.possible_agents]))
        obs, *_ = env.step(a)
        path.append(env.world.positions.copy())
    return env, np.array(path), np.array(acts)


def test_lawnmower_covers_the_world():
    """Within the time one sweep takes, every point of the world has been within 2 sigma (the
    lane spacing) of some robot: the lanes leave no gap."""
    env, path, _ = _lawnmower_run(n_robots=2, steps=130)
    cfg = env.config
    gx, gy = np.meshgrid(np.arange(0.5, cfg.width, 1.0), np.arange(0.5, cfg.height, 1.0))
    pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
    seen = np.zeros(len(pts), dtype=bool)
    for q in path.reshape(-1, 2):
        seen |= np.linalg.norm(pts - q, axis=1) <= 2.0 * cfg.sensor_sigma
    assert seen.mean() >= 0.99, seen.mean()
    # and not by luck of the start: half the time covers clearly less
    _, short, _ = _lawnmower_run(n_robots=2, steps=40)
    seen_short = np.zeros(len(pts), dtype=bool)
    for q in short.reshape(-1, 2):
        seen_short |= np.linalg.norm(pts - q, axis=1) <= 2.0 * cfg.sensor_sigma
    assert seen_short.mean() < 0.8


@pytest.mark.parametrize("n_robots", [1, 2, 3])
def test_lawnmower_stays_in_the_world_and_in_its_strip(n_robots):
    # no background failures: a replaced robot restarts at the base, outside its strip
    env, path, acts = _lawnmower_run(n_robots=n_robots, steps=150, p_f=1e-12)
    assert env.world.failures.sum() == 0
    cfg = env.config
    assert np.all(path >= 0.0) and np.all(path[..., 0] <= cfg.width)
    assert np.all(path[..., 1] <= cfg.height)
    assert np.all(np.abs(acts) <= 1.0) and acts.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(acts, axis=-1), 1.0, rtol=1e-5)  # full speed
    for i in range(n_robots):  # once in its strip (after leaving the base), robot i stays there
        lo, hi = i * cfg.width / n_robots, (i + 1) * cfg.width / n_robots
        x = path[:, i, 0]
        inside = (x >= lo - 1e-9) & (x <= hi + 1e-9)
        first = int(np.argmax(inside))
        assert inside.any() and inside[first:].all(), (i, lo, hi)
        assert x[first:].max() - x[first:].min() > 0.5 * (hi - lo)  # it sweeps across it


def test_lawnmower_is_deterministic_and_reset_forgets_the_last_episode():
    _, p1, a1 = _lawnmower_run(seed=4)
    _, p2, a2 = _lawnmower_run(seed=4)
    np.testing.assert_array_equal(a1, a2)
    np.testing.assert_array_equal(p1, p2)
    pol = LawnmowerPolicy()
    _lawnmower_run(n_robots=3, seed=1, policy=pol)  # another team size first
    _, p3, a3 = _lawnmower_run(seed=4, policy=pol)
    np.testing.assert_array_equal(a1, a3)


def test_lawnmower_lane_spacing_changes_the_route():
    _, _, wide = _lawnmower_run(policy=LawnmowerPolicy(8.0), steps=60)
    _, _, default = _lawnmower_run(steps=60)
    assert not np.array_equal(wide, default)


def test_random_policy_is_seeded_uniform_and_order_free():
    obs = {f"robot_{i}": np.zeros(3) for i in range(4)}
    r1, r2, r3 = RandomPolicy(), RandomPolicy(), RandomPolicy()
    r1.reset(3)
    r2.reset(3)
    r3.reset(4)
    seq1 = np.array([np.stack(list(r1.act(None, obs).values())) for _ in range(1000)])
    seq2 = np.array([np.stack(list(r2.act(None, dict(reversed(obs.items()))).values()))
                     for _ in range(1000)])
    seq3 = np.array([np.stack(list(r3.act(None, obs).values())) for _ in range(1000)])
    assert seq1.dtype == np.float32 and seq1.shape == (1000, 4, 2)
    np.testing.assert_array_equal(np.sort(seq1, axis=None), np.sort(seq2, axis=None))
    r1.reset(3)
    again = r1.act(None, obs)
    r2.reset(3)
    shuffled = r2.act(None, dict(reversed(obs.items())))
    for a in obs:  # the same agent gets the same draw whatever the dict order
        np.testing.assert_array_equal(again[a], shuffled[a])
    assert not np.array_equal(seq1, seq3)
    assert np.all(np.abs(seq1) <= 1.0)
    # uniform on [-1, 1]: mean 0 and variance 1/3, within 4 standard errors over 8000 draws
    x = seq1.ravel().astype(np.float64)
    assert abs(x.mean()) < 4 * np.sqrt(1 / 3 / x.size)
    assert abs(x.var() - 1 / 3) < 4 * np.sqrt(4 / 45 / x.size)
    assert np.histogram(x, bins=4, range=(-1, 1))[0].min() > 0.2 * x.size


def test_critical_point_planner_goes_around_a_believed_hazard():
    """At a critical point the robot heads for the uncertain leaf along a path that its hazard
    belief says is safe (model-based, no hand-made repulsion)."""
    from hazard_search_env.beliefs.exact.rfs import RFSDistribution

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
    from hazard_search_env.core.comms import disk_adjacency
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


# ---- the critical-point planner at scale --------------------------------------------------------

BIG = {"width": 100.0, "height": 100.0, "root_cells": (4, 4), "min_leaf_size": 6.25,
       "max_leaves": 16, "max_targets": 2, "hazard_cells": (16, 16), "n_robots": 2,
       "base_station": (2.0, 2.0)}


def _lockstep(cfg, policies, seed, steps, options=None):
    """Run one env with ``policies[0]``; every policy must give the same actions each step."""
    env = hazard_search_v0.parallel_env(config=cfg)
    obs, _ = env.reset(seed=seed, options=options)
    for p in policies:
        p.reset(seed)
    explored = 0
    for _ in range(steps):
        views = {a: env.view(a) for a in obs}
        acts = [p.act(views, obs) for p in policies]
        for other in acts[1:]:
            for a in acts[0]:
                np.testing.assert_array_equal(acts[0][a], other[a])
        explored += sum(m == "explore" for m in policies[0].last_mode.values())
        obs, *_ = env.step(acts[0])
        if not env.agents:
            break
    return explored


def test_planner_cache_gives_the_same_actions_as_recomputing():
    cfg = HazardSearchConfig(n_targets=1, n_hazards=1)
    explored = _lockstep(cfg, [MIGradientPolicy(), MIGradientPolicy(planner_cache=False)],
                         seed=0, steps=60, options=HAZARD_BETWEEN)
    assert explored > 0  # the planner ran
    # coverage mode everywhere (no leaf counts as uncertain), exposure summed in small blocks
    cfg = HazardSearchConfig(n_targets=1, n_hazards=0, n_robots=2)
    block = 400 * 3  # blocks of 3 log entries on the 20 x 20 lattice
    pols = [MIGradientPolicy(resolved_entropy=10.0, mi_tol=10.0, exposure_block=block),
            MIGradientPolicy(resolved_entropy=10.0, mi_tol=10.0, planner_cache=False,
                             exposure_block=block)]
    assert _lockstep(cfg, pols, seed=1, steps=12) == 2 * 12


def test_block_exposure_matches_the_dense_sum():
    cfg = HazardSearchConfig(n_targets=1, n_hazards=0, n_robots=2)
    env = hazard_search_v0.parallel_env(config=cfg)
    obs, _ = env.reset(seed=2)
    for _ in range(10):
        obs, *_ = env.step({a: np.array([0.7, 0.4], np.float32) for a in obs})
    view = env.view("robot_0")
    pol = MIGradientPolicy()
    lat = pol._lattice_for(cfg)
    dense = pol._exposure("robot_0", lat, view.belief, cfg)  # one block: the dense sum
    seen = np.array([m.position for m in view.belief.log])
    np.testing.assert_array_equal(dense, cfg.sensor_model(lat.nodes, seen).sum(axis=1))
    blocks = MIGradientPolicy(exposure_block=400 * 4)._exposure("robot_1", lat, view.belief, cfg)
    np.testing.assert_allclose(blocks, dense, rtol=1e-12, atol=1e-12)


def test_planner_cache_follows_the_hazard_occupancy():
    """A changed hazard belief gives a new weighted graph; the old one is found again."""
    from hazard_search_env.beliefs.exact.rfs import RFSDistribution

    env = hazard_search_v0.parallel_env(n_robots=1, n_hazards=0)
    env.reset(seed=0, options={"robots": [[2.5, 10.0]], "hazards": []})
    e = env.estimators[0]
    pol = MIGradientPolicy()
    a_prior = pol._fallback(env.view("robot_0"))
    assert len(pol._graphs) == 1
    prior = e.hazards
    cell = int(e.hazard_grid.locate(np.array([[2.0, 8.0]]))[0])
    probs = np.zeros(prior.n_sets)
    probs[1 + cell] = 1.0  # a hazard known to be right ahead
    e.hazards = RFSDistribution(prior.sets, probs)
    a_hazard = pol._fallback(env.view("robot_0"))
    assert len(pol._graphs) == 2
    np.testing.assert_array_equal(a_hazard,
                                  MIGradientPolicy(planner_cache=False)._fallback(env.view("robot_0")))
    assert not np.array_equal(a_hazard, a_prior)
    e.hazards = prior
    np.testing.assert_array_equal(pol._fallback(env.view("robot_0")), a_prior)
    assert len(pol._graphs) == 2  # found again


def test_planner_uses_a_coarser_lattice_in_a_large_world():
    small = HazardSearchConfig()
    big = HazardSearchConfig(**BIG)
    pol = MIGradientPolicy()
    assert pol.planner_spacing_for(small) == 1.0  # the paper world keeps 1 m
    assert pol._lattice_for(small).shape == (20, 20)
    assert pol.planner_spacing_for(big) == 100.0 / 64
    assert pol._lattice_for(big).shape == (64, 64)
    assert MIGradientPolicy(planner_max_side=25)._lattice_for(big).shape == (25, 25)
    env = hazard_search_v0.parallel_env(config=big)
    obs, _ = env.reset(seed=0)
    view = env.view("robot_0")
    lat = pol._lattice_for(big)
    # the sparse alpha table holds exactly the belief's nonzero alpha entries
    _, (rows, cols, vals) = pol._alpha_table(lat, view.belief, big)
    some = np.arange(0, len(lat.nodes), 37)
    dense = view.belief.alpha(lat.nodes[some])
    table = np.zeros((len(lat.nodes), len(view.belief.hazard_bounds)))
    table[rows, cols] = vals
    np.testing.assert_array_equal(table[some], dense)
    # the risk weights agree with the dense formula up to rounding
    occ = view.belief.hazard_occupancy()
    log_s = np.log1p(-big.p_f) + np.log1p(-table * occ).sum(axis=1)
    risk = -0.5 * (log_s[lat.src] + log_s[lat.dst])
    w = lat.length * (1.0 + pol.risk_weight * risk / big.step_size)
    graph = pol._graph(lat, view.belief, big)
    np.testing.assert_allclose(graph.toarray(), lat.graph(w).toarray(), rtol=1e-13)
    a = pol._fallback(view)
    assert np.isclose(np.linalg.norm(a), 1.0)


def test_planner_is_deterministic_and_caches_do_not_leak_across_episodes():
    cfg = HazardSearchConfig(**BIG)
    used = MIGradientPolicy()
    _lockstep(cfg, [used], seed=3, steps=5)  # fills its caches
    explored = _lockstep(cfg, [used, MIGradientPolicy(), MIGradientPolicy(planner_cache=False)],
                         seed=4, steps=8)
    assert explored > 0


@pytest.mark.parametrize("kwargs", [{"planner_max_side": 1}, {"planner_max_side": 8.0},
                                    {"planner_max_side": True}, {"planner_spacing": 0.0},
                                    {"planner_spacing": float("nan")}])
def test_planner_parameters_are_validated(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        MIGradientPolicy(**kwargs)


def test_the_reference_without_its_planner_is_the_paper_controller():
    from baselines.common import make_policy
    from hazard_search_env.core.control import direction

    pol = make_policy("mi_gradient:ff:noplanner")
    assert pol.name == "mi_gradient:ff:noplanner" and not pol.planner
    assert make_policy("mi_gradient:noplanner").method is None
    with pytest.raises(ValueError, match="method"):
        make_policy("mi_gradient:ff:sn")
    env = hazard_search_v0.parallel_env(n_robots=2, max_cycles=5)
    obs, _ = env.reset(seed=0)
    pol.reset(0)
    views = {a: env.view(a) for a in obs}
    acts = pol.act(views, obs)
    for a, v in views.items():
        g, _ = pol.gradient(v)
        np.testing.assert_array_equal(acts[a], direction(g, v.config.epsilon).astype(np.float32))
    assert set(pol.last_mode.values()) == {"gradient"}
