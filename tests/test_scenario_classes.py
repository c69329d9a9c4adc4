"""Scenarios as registered classes: the registry, the compat mapping, a user scenario with a
reset hook in one file, and the determinism of the hook."""

import numpy as np
import pytest

from hazard_search_env import SCENARIOS, HazardSearchConfig, scenarios
from hazard_search_env.env.parallel import HazardSearchParallelEnv
from hazard_search_env.scenarios import Scenario


class _Corridor(Scenario):
    name = "test-corridor"
    purpose = "A corridor with one hazard in the middle (a test scenario)."
    fields = {"width": 30.0, "height": 10.0, "belief": "factored", "max_cycles": 20}

    def reset_options(self, config, rng):
        return {"hazards": [[15.0, 5.0]], "targets": rng.uniform([0, 0], [30, 10], (2, 2))}


def test_shipped_scenarios_are_registered_classes_with_purposes():
    assert scenarios.names()[:2] == ("paper", "large")
    for name in scenarios.names():
        s = scenarios.get(name)
        assert isinstance(s, Scenario) and s.name == name
        assert len(s.purpose) > 80, f"{name}: a one-paragraph purpose"
        assert dict(SCENARIOS[name]) == dict(s.fields)
        assert s.config() == HazardSearchConfig.from_scenario(name)
    assert SCENARIOS["paper"] == {} and SCENARIOS["large"]["n_robots"] == 32
    with pytest.raises(TypeError):
        SCENARIOS["large"]["n_robots"] = 3  # read-only


def test_unknown_scenario_names_the_registered_ones_and_the_closest():
    with pytest.raises(ValueError, match=r"did you mean 'large'"):
        scenarios.get("lage")
    with pytest.raises(ValueError, match="scenario must be one of"):
        HazardSearchConfig.from_scenario("nope")


def test_a_user_scenario_in_one_file_with_a_reset_hook():
    scenarios.register(_Corridor)
    try:
        assert "test-corridor" in SCENARIOS
        env = HazardSearchParallelEnv(scenario="test-corridor")
        assert env.config.width == 30.0 and env.config.belief == "factored"
        env.reset(seed=3)
        np.testing.assert_array_equal(env.world.hazards, [[15.0, 5.0]])
        first = env.world.targets.copy()
        env.reset(seed=3)  # the hook's draws are keyed by the seed
        np.testing.assert_array_equal(env.world.targets, first)
        env.reset(seed=4)
        assert not np.array_equal(env.world.targets, first)
        env.reset(seed=3, options={"hazards": []})  # given options win over the hook
        assert len(env.world.hazards) == 0
        # an instance works as well as a name
        env2 = HazardSearchParallelEnv(scenario=_Corridor())
        env2.reset(seed=3)
        np.testing.assert_array_equal(env2.world.targets, first)
    finally:
        scenarios.base._REGISTRY.pop("test-corridor")


def test_the_evaluation_harness_runs_a_scenarios_hook():
    from baselines import evaluate
    from baselines.common import make_policy, run_episode

    scenarios.register(_Corridor)
    try:
        cfg = scenarios.get("test-corridor").config()
        _, env = run_episode(cfg, make_policy("random"), 3, steps=2, scenario="test-corridor")
        np.testing.assert_array_equal(env.world.hazards, [[15.0, 5.0]])
        assert len(env.world.targets) == 2
        _, bare = run_episode(cfg, make_policy("random"), 3, steps=2)  # the fields only
        assert not np.array_equal(bare.world.hazards, [[15.0, 5.0]])
        # evaluate's and the leaderboard's jobs carry the scenario's name to the workers
        row = evaluate._one((cfg.to_dict(), "random", 3, 2, "test-corridor"))[0]
        assert row["n_true_targets"] == 2 and row["steps"] == 2
    finally:
        scenarios.base._REGISTRY.pop("test-corridor")


def test_a_scenario_without_hooks_leaves_the_random_stream_alone():
    a = HazardSearchParallelEnv(scenario="paper")
    b = HazardSearchParallelEnv()
    for env in (a, b):
        env.reset(seed=11)
    np.testing.assert_array_equal(a.world.targets, b.world.targets)
    np.testing.assert_array_equal(a.world.hazards, b.world.hazards)
    assert a._np_random.bit_generator.state == b._np_random.bit_generator.state


def test_registering_needs_a_subclass_and_a_unique_name():
    with pytest.raises(TypeError):
        scenarios.register(dict)

    class Dup(Scenario):
        name = "paper"

    with pytest.raises(ValueError, match="registered already"):
        scenarios.register(Dup)
