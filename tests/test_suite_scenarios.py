"""The scenario suite: at least six registered presets, one file each, each
with a purpose naming its question; each feasible for its own config checks, under the default
memory budget, building, resetting and stepping in the ParallelEnv (``paper`` also with the
factored belief), with and without multi-hop; and each accepted by the batched simulator."""

import importlib

import numpy as np
import pytest

from hazard_search_env import SCENARIOS, HazardSearchConfig, scenarios
from hazard_search_env.core.limits import DEFAULT_MEMORY_BUDGET
from hazard_search_env.env.parallel import HazardSearchParallelEnv

SUITE = ("paper", "large", "dense-hazards", "many-targets", "sparse-comms", "huge")


def steps(env, n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        obs, rew, term, trunc, infos = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
    assert all(env.observation_space(a).contains(obs[a]) for a in obs)
    assert all(np.isfinite(r) for r in rew.values())
    return infos


def test_the_suite_is_registered_one_file_each_with_a_purpose():
    assert set(SUITE) <= set(scenarios.names()) and len(SUITE) >= 6
    for name in SUITE:
        s = scenarios.get(name)
        module = importlib.import_module(type(s).__module__)
        assert module.__name__ == f"hazard_search_env.scenarios.{name.replace('-', '_')}"
        assert len(s.purpose) > 200 and "Tests" in s.purpose, name  # names its question
        assert dict(SCENARIOS[name]) == dict(s.fields)
        assert not s.has_reset_hook  # fields only: the batched simulator runs them as given
        if name != "paper":
            assert s.fields["belief"] == "factored"


@pytest.mark.parametrize("name", SUITE)
def test_each_is_feasible_under_the_default_budget_and_steps(name):
    cfg = scenarios.get(name).config()  # the config's own placement and budget checks pass
    assert cfg.memory_budget == DEFAULT_MEMORY_BUDGET
    assert cfg.memory_estimate()["total"] < DEFAULT_MEMORY_BUDGET
    env = HazardSearchParallelEnv(scenario=name)
    env.reset(seed=7)
    if cfg.n_targets is not None:
        assert len(env.world.targets) == cfg.n_targets
        assert len(env.world.hazards) == cfg.n_hazards
        bs = np.array(cfg.base_station)
        assert np.all(np.linalg.norm(env.world.hazards - bs, axis=1) >= cfg.hazard_base_clearance)
    infos = steps(env, 2 if name == "huge" else 4)
    assert env.t == (2 if name == "huge" else 4)
    assert all(np.isfinite(i["ospa"]) for i in infos.values())


def test_paper_also_runs_with_the_factored_belief():
    env = HazardSearchParallelEnv(scenario="paper", belief="factored")
    assert env.config.belief == "factored" and env.config.width == 20.0
    env.reset(seed=1)
    steps(env, 5)


@pytest.mark.parametrize("name", ["sparse-comms", "dense-hazards"])
def test_suite_scenarios_run_with_multihop(name):
    env = HazardSearchParallelEnv(scenario=name, comm_multihop=True, n_robots=8)
    env.reset(seed=2)
    steps(env, 4)
    assert env.comms.multihop


def test_the_specific_questions_hold_their_fields():
    dense = scenarios.get("dense-hazards").config()
    paper = HazardSearchConfig()
    density = dense.n_hazards / (dense.width * dense.height)
    assert density >= 4 * paper.max_hazards / (paper.width * paper.height)
    assert scenarios.get("many-targets").config().n_targets == 50
    sparse = scenarios.get("sparse-comms").config()
    assert sparse.comm_radius < 2 * sparse.sensor_radius < paper.comm_radius + 1
    huge = scenarios.get("huge").config()
    assert (huge.width, huge.height, huge.n_robots) == (200.0, 200.0, 64)


@pytest.mark.parametrize("name", SUITE)
def test_the_batched_simulator_runs_each(name):
    torch = pytest.importorskip("torch")
    from hazard_search_env.vector import make_vec

    env = make_vec(2, scenario=name, seed=0)
    assert env.config.belief == "factored"
    a = torch.zeros(2, env.config.n_robots, 2, dtype=torch.float64)
    for _ in range(2):
        env.step(a)
