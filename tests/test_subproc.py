"""Subprocess rollouts give exactly the in-process vector env's trajectories."""

from __future__ import annotations

import numpy as np

from agents.subproc import SubprocParallelVecEnv
from agents.vec_env import ParallelEnvVecEnv
from hazard_search_env.env.parallel import HazardSearchParallelEnv

SMALL = dict(n_robots=2, width=10.0, height=10.0, root_cells=(2, 2), max_leaves=16,
             max_targets=2, max_hazards=1, hazard_cells=(4, 4), hazard_base_clearance=2.0,
             max_cycles=7)


def _make():
    return HazardSearchParallelEnv(**SMALL)


def _run(venv, steps=20):
    venv.seed(3)
    out = [venv.reset()]
    rng = np.random.default_rng(0)
    for _ in range(steps):  # crosses two episode ends (max_cycles=7)
        venv.step_async(rng.uniform(-1, 1, (venv.num_envs, 2)).astype(np.float32))
        obs, rew, done, infos = venv.step_wait()
        out += [obs, rew, done]
        out += [i["terminal_observation"] for i in infos if "terminal_observation" in i]
    return out


def test_subprocess_rollouts_equal_the_in_process_ones():
    ref = ParallelEnvVecEnv([_make] * 3, seed_offset=5)
    sub = SubprocParallelVecEnv([_make] * 3, seed_offset=5, workers=2)
    try:
        assert sub.num_envs == ref.num_envs == 6
        assert sub.observation_space == ref.observation_space
        a, b = _run(ref), _run(sub)
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)
        assert sub.get_attr("possible_agents") == ref.get_attr("possible_agents")
        assert sub.env_method("information_gain", 0, indices=[0, 5]) == \
            ref.env_method("information_gain", 0, indices=[0, 5])
    finally:
        sub.close()
        ref.close()


def _train(venv, steps=64):
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=2, seed=0, device="cpu")
    before = {k: v.clone() for k, v in model.policy.state_dict().items()}
    model.learn(total_timesteps=steps)
    return model, before


def test_ppo_learns_on_subprocess_rollouts():
    """PPO on the worker processes' rollouts learns exactly what it learns in process: the
    same weights, bit for bit, after two updates, and they moved from the initial ones."""
    import pytest

    pytest.importorskip("stable_baselines3")
    import torch

    sub = SubprocParallelVecEnv([_make] * 2, workers=2)
    ref = ParallelEnvVecEnv([_make] * 2)
    try:
        a, a0 = _train(sub)
        b, b0 = _train(ref)
    finally:
        sub.close()
        ref.close()
    # one rollout of 4 slots (2 envs x 2 robots) x 16 steps, then 2 epochs
    assert a.num_timesteps == b.num_timesteps == 64 and a._n_updates == b._n_updates == 2
    wa, wb = a.policy.state_dict(), b.policy.state_dict()
    for k in wa:
        assert torch.equal(a0[k], b0[k]), k  # the same start
        assert torch.equal(wa[k], wb[k]), k  # the same updates from the same rollouts
    moved = [k for k in wa if not torch.equal(wa[k], a0[k])]
    assert "action_net.weight" in moved and "value_net.weight" in moved
    obs = np.zeros((1, *sub.observation_space.shape), np.float32)
    np.testing.assert_array_equal(a.predict(obs, deterministic=True)[0],
                                  b.predict(obs, deterministic=True)[0])
