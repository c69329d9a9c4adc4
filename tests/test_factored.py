"""The factored belief: its updates against brute-force Bayes, its grids, and the env on it."""

from __future__ import annotations

import itertools
import pickle

import gymnasium as gym
import numpy as np
import pytest

import hazard_search_env  # noqa: F401  (registers the Gymnasium ids)
from hazard_search_env import SCENARIOS, hazard_search_v0
from hazard_search_env.beliefs.factored.belief import FactoredBelief, prior_mean
from hazard_search_env.beliefs.protocol import Belief
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.core.grids import RegularGrid
from hazard_search_env.core.models import cell_average, lattice_samples
from hazard_search_env.core.world import Measurement
from hazard_search_env.env.observation import PixelGrid, spread_over_pixels

# 4 x 4 target cells of 1.25 m, 4 x 4 hazard cells: small enough to enumerate 2^16 states
SMALL = dict(width=5.0, height=5.0, min_leaf_size=1.25, hazard_cells=(4, 4), root_cells=(1, 1),
             max_leaves=16, max_targets=3, max_hazards=2, belief="factored",
             hazard_base_clearance=1.0, base_station=(0.5, 0.5), sensor_radius=3.0,
             target_min_separation=1.25)


def small_belief(**kw) -> FactoredBelief:
    return FactoredBelief(HazardSearchConfig(**{**SMALL, **kw}))


def _states(m: int) -> np.ndarray:
    return np.array(list(itertools.product((0, 1), repeat=m)), dtype=bool)  # (2^m, m)


def _brute_marginals(prior: np.ndarray, rows: np.ndarray, events: np.ndarray, leak: float
                     ) -> np.ndarray:
    """Exact posterior marginals of a product prior after binary readings (eqs. 2-3)."""
    x = _states(len(prior))
    w = np.prod(np.where(x, prior, 1.0 - prior), axis=1)
    for v, e in zip(rows, events, strict=True):
        quiet = (1.0 - leak) * np.prod(np.where(x, 1.0 - v, 1.0), axis=1)
        w = w * (1.0 - quiet if e else quiet)
    w = w / w.sum()
    return (w[:, None] * x).sum(axis=0)


def _meas(i, q, z=0, f=0):
    return Measurement((i, 0, 1), (float(q[0]), float(q[1])), z, f)


def test_the_factored_belief_implements_the_protocol():
    b = small_belief()
    assert isinstance(b, Belief)
    assert b.n_target_cells == 16 and b.target_bounds.shape == (16, 4)
    np.testing.assert_allclose(b.expected_targets(), prior_mean(3, 16, "cardinality"))
    np.testing.assert_allclose(b.hazard_occupancy().sum(), 1.0)


def test_quiet_readings_are_exact_and_order_free():
    b = small_belief()
    prior = b.p.copy()
    qs = np.array([[1.0, 1.0], [2.5, 3.0], [4.0, 1.5]])
    batch = [Measurement((i, 0, 1), tuple(q), 0, 0) for i, q in enumerate(qs)]
    b.incorporate(batch)
    rows = b.mu(qs)
    np.testing.assert_allclose(b.p, _brute_marginals(prior, rows, [0, 0, 0], 0.01),
                               rtol=1e-12, atol=1e-15)
    c = small_belief()
    c.incorporate(batch[::-1])
    np.testing.assert_array_equal(b.p, c.p)  # bit for bit, whatever the arrival order


def test_a_detection_keeps_the_exact_marginals():
    b = small_belief()
    b.set_occupancy(p=np.linspace(0.02, 0.6, 16))
    prior = b.p.copy()
    q = np.array([[2.0, 2.6]])
    b.incorporate([_meas(0, q[0], z=1)])
    np.testing.assert_allclose(b.p, _brute_marginals(prior, b.mu(q), [1], 0.01),
                               rtol=1e-12, atol=1e-15)


def test_failures_update_the_hazard_cells_exactly_for_one_reading():
    b = small_belief()
    prior = b.r.copy()
    q = np.array([[1.3, 3.1]])
    p_before = b.p.copy()
    b.incorporate([_meas(0, q[0], z=1, f=1)])
    np.testing.assert_allclose(b.r, _brute_marginals(prior, b.alpha(q), [1], 0.001),
                               rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(b.p, p_before)  # a failed robot's reading says nothing
    prior = b.r.copy()
    q2 = np.array([[3.7, 0.9]])
    b.incorporate([Measurement((1, 0, 2), tuple(q2[0]), 0, 0)])  # survived: a quiet reading
    np.testing.assert_allclose(b.r, _brute_marginals(prior, b.alpha(q2), [0], 0.001),
                               rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("seed", range(4))
def test_a_batch_is_exact_and_order_free_and_batching_is_bounded(seed):
    """Up to EVENT_GROUP events, one batch gives the exact marginals of its posterior, whatever
    the arrival order; the same readings one per batch are projected after each (a bounded
    error, large here: every 3 m footprint covers most of the 5 m world)."""
    rng = np.random.default_rng(seed)
    qs = rng.uniform(0.5, 4.5, (6, 2))
    zs = [int(z) for z in rng.integers(0, 2, 6)]
    batch = [Measurement((i, 0, 1), tuple(q), z, 0) for i, (q, z) in enumerate(zip(qs, zs,
                                                                                   strict=True))]
    one = small_belief()
    prior = one.p.copy()
    one.incorporate(batch)
    exact = _brute_marginals(prior, one.mu(qs), zs, 0.01)
    np.testing.assert_allclose(one.p, exact, rtol=1e-9, atol=1e-12)
    shuffled = small_belief()
    shuffled.incorporate([batch[i] for i in rng.permutation(len(batch))])
    np.testing.assert_array_equal(one.p, shuffled.p)
    split = small_belief()
    for m in batch:
        split.incorporate([m])
    assert np.max(np.abs(split.p - exact)) < 0.25
    # more events than one group: still order-free
    many = [Measurement((i, 0, 1), tuple(q), 1, 0) for i, q in
            enumerate(rng.uniform(0.5, 4.5, (9, 2)))]
    a, b = small_belief(), small_belief()
    a.incorporate(many)
    b.incorporate(many[::-1])
    np.testing.assert_array_equal(a.p, b.p)


def test_duplicates_copies_and_pickles():
    b = small_belief()
    m = _meas(0, (2.0, 2.0), z=1)
    v0 = b.version
    b.incorporate([m])
    assert b.version != v0
    p = b.p.copy()
    assert b.incorporate([m, m]).n_new == 0
    np.testing.assert_array_equal(b.p, p)
    c = b.copy()
    assert c.version == b.version
    c.incorporate([_meas(1, (4.0, 4.0))])
    np.testing.assert_array_equal(b.p, p)
    d = pickle.loads(pickle.dumps(b))
    np.testing.assert_array_equal(d.p, b.p)
    assert d.log == b.log
    with pytest.raises(ValueError, match="read-only"):
        b.p[0] = 1.0


def test_local_rows_equal_the_dense_cell_average():
    cfg = HazardSearchConfig(**SMALL)
    grid = RegularGrid.with_side(cfg.width, cfg.height, cfg.min_leaf_size, cfg.sample_spacing)
    samples = lattice_samples(grid.bounds, cfg.sample_spacing)
    q = np.array([[0.0, 0.0], [2.4, 3.3], [5.0, 1.0], [-1.0, 6.0]])
    rows = grid.local_average(cfg.sensor_model, q, gradient=True)
    dense = cell_average(cfg.sensor_model, q, samples)
    np.testing.assert_allclose(rows.dense(grid.n_cells), dense, rtol=1e-12, atol=1e-15)
    # gradients: against central differences of the dense average
    h = 1e-6
    for axis in (0, 1):
        dq = np.zeros_like(q)
        dq[:, axis] = h
        fd = (cell_average(cfg.sensor_model, q + dq, samples)
              - cell_average(cfg.sensor_model, q - dq, samples)) / (2 * h)
        inside = np.abs(fd) < 10  # the jump at the cut-off radius has no derivative
        got = rows.dense_gradients(grid.n_cells)[..., axis]
        np.testing.assert_allclose(got[inside], fd[inside], atol=1e-6)


def test_pixel_maps_spread_the_occupancy_like_the_general_raster():
    b = small_belief()
    b.set_occupancy(p=np.linspace(0.0, 0.9, 16))
    for grid in (PixelGrid((-1.3, 0.4), (1.0, 1.0), (4, 5)), PixelGrid((0, 0), (0.625, 0.625),
                                                                     (8, 8))):
        tgt, haz = b.pixel_maps(grid)
        np.testing.assert_allclose(tgt, spread_over_pixels(b.target_bounds, b.p, grid.bounds()),
                                   atol=1e-12)
        np.testing.assert_allclose(haz, spread_over_pixels(b.hazard_bounds, b.r, grid.bounds()),
                                   atol=1e-12)
    whole = PixelGrid((0, 0), (2.5, 2.5), (2, 2))
    np.testing.assert_allclose(b.coarse_maps(whole)[0].sum(), b.expected_targets())


def test_the_estimate_finds_peaks_of_half_a_target():
    b = small_belief()
    p = np.full(16, 0.01)
    p[5] = 0.7  # cell (1, 1): centre (1.875, 1.875)
    p[15] = 0.3  # cell (3, 3): 0.3 alone is not half a target
    b.set_occupancy(p=p)
    est = b.map_positions()
    assert est.shape == (1, 2)
    assert np.linalg.norm(est[0] - [1.875, 1.875]) < 0.3


def test_config_fields_of_the_factored_belief():
    with pytest.raises(ValueError, match="belief must be one of"):
        HazardSearchConfig(belief="particles")
    big = HazardSearchConfig(belief="factored", max_targets=50, n_targets=50, width=200.0,
                             height=200.0, hazard_cells=(160, 160), n_robots=64)
    assert big.memory_estimate()["total"] < 3 * 2**30
    with pytest.raises(ValueError, match="target cells along x"):
        HazardSearchConfig(belief="factored", width=5000.0, min_leaf_size=1.0)
    with pytest.raises(ValueError, match="scenario must be one of"):
        HazardSearchConfig.from_scenario("gigantic")
    large = HazardSearchConfig.from_scenario("large", n_robots=40)
    assert large.belief == "factored" and large.n_robots == 40 and large.width >= 100
    assert set(SCENARIOS) >= {"paper", "large"}
    assert HazardSearchConfig.from_scenario("paper") == HazardSearchConfig()


def test_the_large_scenario_starts_as_many_cliques():
    env = hazard_search_v0.parallel_env(scenario="large")
    env.reset(seed=0)
    q = env.world.positions
    d = np.linalg.norm(q[:, None] - q[None], axis=-1) + np.eye(len(q)) * 1e9
    assert d.min() > 2 * env.config.sensor_radius + 1.0  # no two footprints overlap
    with pytest.raises(ValueError, match="not both"):
        hazard_search_v0.parallel_env(config=HazardSearchConfig(), scenario="large")


def test_the_observation_does_not_depend_on_the_world_or_the_grids():
    paper = hazard_search_v0.parallel_env()
    large = hazard_search_v0.parallel_env(scenario="large")
    a = paper.observation_space("robot_0").shape
    assert a == large.observation_space("robot_0").shape
    assert paper.observation_layout.channels.keys() == large.observation_layout.channels.keys()
    env = gym.make("HazardSearch-v0", scenario="large")
    assert env.observation_space.shape == a
    env.close()


def test_env_episodes_on_the_factored_belief_are_deterministic():
    def run(seed):
        env = hazard_search_v0.parallel_env(**{**SMALL, "n_robots": 3, "max_cycles": 30})
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        out = []
        while env.agents:
            obs, rew, *_ , infos = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
            out.append((np.stack(list(obs.values())).tobytes(),
                        np.array(list(rew.values())).tobytes(),
                        infos["robot_0"]["map_targets"].tobytes()))
        return out

    assert run(4) == run(4)


def test_validation_script_compares_the_beliefs_on_the_same_readings(tmp_path):
    from baselines import validate_factored

    cfg = HazardSearchConfig(n_robots=2, max_cycles=6)
    row = validate_factored.compare_episode(cfg, "random", seed=1)
    assert 0.0 <= row["hazard_mean"] <= row["hazard_max"] <= 1.0
    # the final OSPAs are those of the two beliefs fed the episode's readings: replay an
    # episode in which both find targets (the tiny world; seed 0 declared here, not searched)
    # and recompute them apart from core.metrics
    from ospa_reference import C, replay

    from baselines.evaluate import QUICK
    from hazard_search_env.beliefs.exact.belief import ExactBelief

    quick = HazardSearchConfig(**QUICK, max_cycles=15)
    row = validate_factored.compare_episode(quick, "lawnmower", seed=0)
    ref = replay(quick, validate_factored.make_policy("lawnmower"), 0,
                 {"exact": lambda: ExactBelief(quick),
                  "factored": lambda: FactoredBelief(quick.replace(belief="factored"))})
    assert row["ospa_exact"] == pytest.approx(ref["exact"], abs=1e-9)
    assert row["ospa_factored"] == pytest.approx(ref["factored"], abs=1e-9)
    assert row["ospa_exact"] < C and row["ospa_factored"] < C  # estimates, not empty sets
    with pytest.raises(ValueError, match="reserved"):
        validate_factored.main(["--seed-offset", "9000", "--seeds", "1"])
    text = validate_factored.main(["--seeds", "1", "--steps", "3", "--out", str(tmp_path)])
    assert (tmp_path / "validation.md").read_text().strip() == text.strip()


def test_a_large_clique_keeps_the_robot_and_its_nearest():
    from hazard_search_env.beliefs.factored import belief as factored

    cfg = HazardSearchConfig(belief="factored", width=40.0, height=40.0, n_robots=9)
    b = FactoredBelief(cfg)
    rng = np.random.default_rng(0)
    q = np.vstack([[20.0, 20.0], 20.0 + rng.uniform(-2, 2, (8, 2))])
    g, here = b.information_gradient(q, "ff")
    near = np.argsort(np.linalg.norm(q - q[0], axis=1), kind="stable")[:factored.MAX_CLIQUE]
    g6, _ = b.information_gradient(q[np.sort(near)], "full")
    np.testing.assert_allclose(g, g6, rtol=1e-12, atol=1e-15)
    assert np.all(np.isfinite(g)) and here > 0


def test_the_checkers_pass_on_the_factored_belief():
    import functools
    import warnings

    from gymnasium.utils.env_checker import check_env
    from pettingzoo.test import parallel_api_test, parallel_seed_test

    kw = {**SMALL, "n_robots": 3, "max_cycles": 30}
    parallel_api_test(hazard_search_v0.parallel_env(**kw), num_cycles=60)  # crosses episode ends
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        parallel_seed_test(functools.partial(hazard_search_v0.parallel_env, **kw), num_cycles=10)
    single = gym.make("HazardSearch-v0", **{k: v for k, v in kw.items() if k != "n_robots"})
    check_env(single.unwrapped, skip_render_check=True)
    large = hazard_search_v0.parallel_env(scenario="large", max_cycles=12)
    obs, _ = large.reset(seed=2)
    while large.agents:
        obs, rew, term, trunc, infos = large.step(
            {a: large.action_space(a).sample() for a in large.agents})
        assert all(large.observation_space(a).contains(o) for a, o in obs.items())
        assert all(np.isfinite(r) for r in rew.values())
    assert large.state().shape == large.state_space.shape
    frame = hazard_search_v0.parallel_env(**kw, render_mode="rgb_array")
    frame.reset(seed=0)
    assert frame.render().ndim == 3


@pytest.mark.parametrize("method", ["sn", "full", "ff", "fi", "pw"])
def test_every_method_gradient_matches_finite_differences(method):
    """The controller's gradient on the factored belief is the derivative of the objective of
    its method (robots 6 m apart: target footprints overlap, hazard cells are not shared, so
    the clique information is exact)."""
    from hazard_search_env.beliefs.factored import information as factored_mi
    from hazard_search_env.beliefs.factored.belief import _union

    cfg = HazardSearchConfig(belief="factored", width=30.0, height=30.0, n_robots=3)
    b = FactoredBelief(cfg)
    rng = np.random.default_rng(5)
    b.set_occupancy(p=rng.uniform(0.0, 0.3, b.n_target_cells),
                    r=rng.uniform(0.0, 0.2, len(b.hazard_bounds)))
    q = np.array([[12.3, 14.1], [18.2, 15.0], [13.0, 20.4]])
    g, _ = b.information_gradient(q, method)
    kw = {"p_fp": cfg.p_fp, "p_f": cfg.p_f}

    def objective(q_):
        tc, mu, _ = _union(b.target_rows(q_, gradient=True))
        hc, al, _ = _union(b.hazard_rows(q_, gradient=True))
        assert not factored_mi.shared_hazard_robots(al)
        p, r = b.p[tc], b.r[hc]
        if method == "sn":
            return factored_mi.clique_information(p, r, mu[:1], al[:1], **kw)
        if method == "pw":
            total = factored_mi.clique_information(p, r, mu[:1], al[:1], **kw)
            for j in (1, 2):
                z = np.zeros((2, mu.shape[1], 2))
                zh = np.zeros((2, al.shape[1], 2))
                total -= factored_mi.pair_correlation_and_gradient(
                    p, r, mu[[0, j]], al[[0, j]], z, zh, **kw)[0]
            return total
        return factored_mi.clique_information(p, r, mu, al, **kw)

    h = 1e-5
    fd = np.zeros(2)
    for axis in (0, 1):
        dq = np.zeros_like(q)
        dq[0, axis] = h
        fd[axis] = (objective(q + dq) - objective(q - dq)) / (2 * h)
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-8)
