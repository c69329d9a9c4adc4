"""The Gymnasium views (``env/gym_env.py``): Gymnasium's checker without warnings, a
``SyncVectorEnv`` across episode ends with autoreset, and the team view against the parallel env."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import hazard_search_env  # noqa: F401  (registers the Gymnasium ids)
from hazard_search_env.env.gym_env import HazardSearchGymEnv, HazardSearchTeamGymEnv
from hazard_search_env.env.parallel import HazardSearchParallelEnv

SMALL = dict(width=10.0, height=10.0, root_cells=(2, 2), max_leaves=16, max_targets=2,
             max_hazards=1, hazard_cells=(4, 4), hazard_base_clearance=2.0, max_cycles=20)
IDS = {"HazardSearch-v0": {}, "HazardSearchTeam-v0": {"n_robots": 2}}


def _fields(env_id):
    return {**SMALL, **IDS[env_id]}


@pytest.mark.parametrize("env_id", sorted(IDS))
def test_gymnasium_checker_passes_without_warnings(env_id):
    env = gym.make(env_id, **_fields(env_id))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    ours = [w for w in caught if "gymnasium" in w.filename or "hazard_search_env" in w.filename]
    assert not ours, [f"{w.category.__name__}: {w.message}" for w in ours]
    env.close()


def test_the_single_robot_view_is_robot_0_of_the_parallel_env():
    env = gym.make("HazardSearch-v0", **SMALL)
    assert isinstance(env.unwrapped, HazardSearchGymEnv)
    par = HazardSearchParallelEnv(**SMALL, n_robots=1)
    obs, info = env.reset(seed=4)
    pobs, pinfo = par.reset(seed=4)
    np.testing.assert_array_equal(obs, pobs["robot_0"])
    rng = np.random.default_rng(0)
    for _ in range(5):
        a = rng.uniform(-1, 1, 2).astype(np.float32)
        obs, r, term, trunc, info = env.step(a)
        pobs, prew, pterm, ptrunc, pinfo = par.step({"robot_0": a})
        np.testing.assert_array_equal(obs, pobs["robot_0"])
        assert (r, term, trunc) == (prew["robot_0"], pterm["robot_0"], ptrunc["robot_0"])
        assert info["ospa"] == pinfo["robot_0"]["ospa"]
    with pytest.raises(ValueError, match="n_robots must be 1"):
        HazardSearchGymEnv(**SMALL, n_robots=2)


def test_the_team_view_concatenates_and_sums():
    env = gym.make("HazardSearchTeam-v0", **SMALL, n_robots=3)
    assert isinstance(env.unwrapped, HazardSearchTeamGymEnv)
    par = HazardSearchParallelEnv(**SMALL, n_robots=3)
    obs, _ = env.reset(seed=2)
    pobs, _ = par.reset(seed=2)
    np.testing.assert_array_equal(obs, np.concatenate([pobs[a] for a in par.possible_agents]))
    assert env.action_space.shape == (6,)
    rng = np.random.default_rng(1)
    for _ in range(4):
        act = rng.uniform(-1, 1, 6).astype(np.float32)
        obs, r, term, trunc, info = env.step(act)
        pobs, prew, pterm, ptrunc, _ = par.step({a: act[2 * i:2 * i + 2]
                                                  for i, a in enumerate(par.possible_agents)})
        np.testing.assert_array_equal(obs, np.concatenate([pobs[a] for a in par.possible_agents]))
        assert r == pytest.approx(sum(prew.values()), abs=1e-12)
        assert set(info["agents"]) == set(par.possible_agents)
    for bad in (np.zeros(5), np.zeros((2, 3)), "left"):
        with pytest.raises(ValueError, match="action must"):
            env.unwrapped.step(bad)


@pytest.mark.parametrize("env_id", sorted(IDS))
def test_sync_vector_env_autoresets_across_episode_ends(env_id):
    fields = {**_fields(env_id), "max_cycles": 3}
    n_envs, steps, seeds = 2, 8, [10, 20]
    vec = SyncVectorEnv([lambda: gym.make(env_id, **fields) for _ in range(n_envs)],
                        autoreset_mode=AutoresetMode.NEXT_STEP)
    rng = np.random.default_rng(0)
    actions = [rng.uniform(-1, 1, vec.action_space.shape).astype(np.float32)
               for _ in range(steps)]
    obs, _ = vec.reset(seed=seeds)
    trace = [obs.copy()]
    rewards, truncs, terms = [], [], []
    for a in actions:
        obs, r, term, trunc, _ = vec.step(a)
        assert vec.observation_space.contains(obs)
        trace.append(obs.copy())
        rewards.append(r.copy())
        truncs.append(trunc.copy())
        terms.append(term.copy())
    truncs, terms, rewards = np.array(truncs), np.array(terms), np.array(rewards)
    # episodes of 3 steps, then one autoreset step (reward 0, not done), then 3 more steps
    assert truncs[:, 0].tolist() == [False, False, True, False, False, False, True, False]
    assert not terms.any()
    assert np.all(rewards[3] == 0.0) and np.all(rewards[7] == 0.0)
    assert np.all(truncs == truncs[:, :1])  # both sub-envs end together
    vec.close()

    # the same run by hand, one env per seed: the vector env's reset observation is that env's
    # next reset (unseeded: its generator goes on), then the episode continues from it
    for k, seed in enumerate(seeds):
        env = gym.make(env_id, **fields)
        o, _ = env.reset(seed=seed)
        np.testing.assert_array_equal(trace[0][k], o)
        worlds = [env.unwrapped.par.world.targets.copy()]
        for t, a in enumerate(actions):
            if t in (3, 7):
                o, _ = env.reset()
                worlds.append(env.unwrapped.par.world.targets.copy())
                r = 0.0
            else:
                o, r, _, _, _ = env.step(a[k])
            np.testing.assert_array_equal(trace[t + 1][k], o)
            assert rewards[t][k] == pytest.approx(r, abs=0)
        # a new episode draws a new truth (the start and the prior, so the observation, repeat),
        # the one the parallel env draws on its own next unseeded reset
        assert not np.array_equal(worlds[0], worlds[1])
        par = HazardSearchParallelEnv(**{"n_robots": 1, **fields})
        par.reset(seed=seed)
        par_worlds = [par.world.targets.copy()]
        for t, a in enumerate(actions):
            if t in (3, 7):
                par.reset()
                par_worlds.append(par.world.targets.copy())
            else:
                par.step({r: a[k].reshape(-1, 2)[i] for i, r in enumerate(par.possible_agents)})
        for w, pw in zip(worlds, par_worlds, strict=True):
            np.testing.assert_array_equal(w, pw)
        env.close()
