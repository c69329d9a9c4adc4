"""``SCENARIOS``: every preset builds and runs, holds what its docstring says, takes overrides,
and an unknown name is refused wherever a scenario is named."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import hazard_search_env  # noqa: F401  (registers the Gymnasium ids)
from hazard_search_env import SCENARIOS as TOP_SCENARIOS
from hazard_search_env import hazard_search_v0
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.env.parallel import HazardSearchParallelEnv
from hazard_search_env.scenarios import SCENARIOS
from hazard_search_env.scenarios.presets import scenario_fields


def test_the_registry_is_the_documented_one_and_read_only():
    assert TOP_SCENARIOS is SCENARIOS
    assert set(SCENARIOS) == {"paper", "large", "dense-hazards", "many-targets", "sparse-comms",
                              "huge"}  # the suite (tests/test_suite_scenarios.py)
    with pytest.raises(TypeError):
        SCENARIOS["mine"] = {}  # type: ignore[index]
    with pytest.raises(TypeError):
        SCENARIOS["large"]["width"] = 1.0  # type: ignore[index]
    fields = scenario_fields("large")
    fields["width"] = 1.0  # a fresh dict: the preset does not move
    assert SCENARIOS["large"]["width"] == 100.0


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_scenario_builds_an_env_that_steps(name):
    cfg = HazardSearchConfig.from_scenario(name)
    names = {f.name for f in dataclasses.fields(HazardSearchConfig)}
    assert set(SCENARIOS[name]) <= names
    for k, v in SCENARIOS[name].items():  # every preset field is taken as given
        assert getattr(cfg, k) == v, k
    for f in dataclasses.fields(HazardSearchConfig):  # the others keep their defaults
        if f.name not in SCENARIOS[name]:
            assert getattr(cfg, f.name) == getattr(HazardSearchConfig(), f.name), f.name
    env = hazard_search_v0.parallel_env(scenario=name)
    assert env.config == cfg
    obs, _ = env.reset(seed=0)
    assert set(obs) == set(cfg.agents)
    obs, rew, term, trunc, infos = env.step({a: env.action_space(a).sample() for a in env.agents})
    assert all(env.observation_space(a).contains(obs[a]) for a in obs)
    assert all(np.isfinite(r) for r in rew.values())


def test_paper_is_the_defaults():
    assert HazardSearchConfig.from_scenario("paper") == HazardSearchConfig()
    c = HazardSearchConfig()
    assert (c.width, c.height, c.n_robots, c.max_targets, c.max_hazards, c.belief) == \
        (20.0, 20.0, 4, 4, 2, "exact")


def test_large_holds_its_documented_fields():
    c = HazardSearchConfig.from_scenario("large")
    assert (c.width, c.height, c.n_robots, c.n_targets, c.n_hazards) == (100.0, 100.0, 32, 20, 6)
    assert c.belief == "factored" and c.max_cycles == 300 and c.base_station == (50.0, 50.0)
    assert c.target_grid_shape == (80, 80)  # 1.25 m cells
    assert c.hazard_cells == (40, 40) and c.hazard_cell_size == (2.5, 2.5)
    env = hazard_search_v0.parallel_env(scenario="large")
    env.reset(seed=5)
    assert len(env.world.targets) == 20 and len(env.world.hazards) == 6
    assert np.all(np.linalg.norm(env.world.hazards - np.array(c.base_station), axis=1)
                  >= c.hazard_base_clearance)
    # the 6 x 6 lattice, 16.7 m apart, filled row by row from the lower left
    q = env.world.positions
    np.testing.assert_allclose(q[:6], np.column_stack([(np.arange(6) + 0.5) * 100 / 6,
                                                       np.full(6, 100 / 12)]))
    d = np.linalg.norm(q[:, None] - q[None], axis=-1) + np.eye(32) * 1e9
    assert d.min() == pytest.approx(100 / 6) and d.min() > 2 * c.sensor_radius
    # farther than two footprints: no two robots see a common cell, so 32 cliques of one
    fp = env.beliefs[0].mu(q) > 0
    assert fp.any(axis=1).all()
    assert (fp.astype(int) @ fp.T.astype(int) - np.diag(fp.sum(axis=1))).max() == 0
    assert env.beliefs[0].n_target_cells == 6400


def test_overrides_apply_on_top_of_a_scenario():
    c = HazardSearchConfig.from_scenario("large", n_robots=9, max_cycles=7)
    assert (c.n_robots, c.max_cycles, c.width, c.belief) == (9, 7, 100.0, "factored")
    env = hazard_search_v0.parallel_env(scenario="large", n_robots=4, max_cycles=3)
    assert (env.config.n_robots, env.config.max_cycles, env.config.width) == (4, 3, 100.0)
    env.reset(seed=0)
    steps = 0
    while env.agents:
        env.step({a: np.zeros(2) for a in env.agents})
        steps += 1
    assert steps == 3
    one = gym.make("HazardSearch-v0", scenario="large")
    assert one.unwrapped.config.n_robots == 1 and one.unwrapped.config.width == 100.0
    team = gym.make("HazardSearchTeam-v0", scenario="large", n_robots=4)
    assert team.unwrapped.par.config.n_robots == 4
    assert team.observation_space.shape == (4 * one.observation_space.shape[0],)
    with pytest.raises(ValueError, match="sensor_sigma"):
        HazardSearchConfig.from_scenario("large", sensor_sigma=-1.0)  # still validated


def test_unknown_scenarios_and_fields_are_refused():
    for build in (HazardSearchConfig.from_scenario, scenario_fields,
                  lambda n: HazardSearchParallelEnv(scenario=n),
                  lambda n: hazard_search_v0.parallel_env(scenario=n),
                  lambda n: gym.make("HazardSearchTeam-v0", scenario=n)):
        with pytest.raises(ValueError, match=r"scenario must be one of \['dense-hazards', "
                           r"'huge', 'large', 'many-targets', 'paper', 'sparse-comms'\]"):
            build("gigantic")
    with pytest.raises(ValueError, match="unknown config keys"):
        HazardSearchConfig.from_scenario("paper", robots=3)
    with pytest.raises(ValueError, match="not both"):
        HazardSearchParallelEnv(HazardSearchConfig(), scenario="paper")
