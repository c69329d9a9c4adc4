"""TorchRL and SB3 adapters of the batched simulator, across episode ends."""

from __future__ import annotations

import numpy as np
import pytest
import torch

torch.set_num_threads(1)


def test_torchrl_specs_and_collector_across_episode_ends():
    from torchrl.collectors import Collector
    from torchrl.envs.utils import check_env_specs

    from hazard_search_env.vector.torchrl_env import HazardSearchTorchRLEnv

    env = HazardSearchTorchRLEnv(2, "paper", seed=3, max_cycles=5)
    check_env_specs(env)
    col = Collector(env, policy=None, frames_per_batch=2 * 12, total_frames=2 * 12)
    for batch in col:
        done = batch["next", "done"]
        assert batch["next", "agents", "reward"].shape == (2, 12, 4, 1)
        assert int(done.sum()) >= 4  # two episode ends per environment
        # after an end the next step starts a new episode (state t = 1/max_cycles)
        obs = batch["agents", "observation"]
        lay = env.vec.observation_layout
        t = obs[..., lay["state"].slice][..., 2]
        assert torch.allclose(t[:, 5], torch.zeros_like(t[:, 5]))
    col.shutdown()


def test_sb3_vecenv_ppo_learns_across_episode_ends():
    pytest.importorskip("stable_baselines3")  # the train extra (absent from .venv-benchmarl)
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv

    from hazard_search_env.vector.sb3_env import HazardSearchSB3VecEnv

    venv = HazardSearchSB3VecEnv(2, "paper", seed=4, max_cycles=6)
    assert isinstance(venv, VecEnv) and venv.num_envs == 8
    obs = venv.reset()
    assert obs.shape == (8, venv.observation_space.shape[0])
    ends = 0
    for _ in range(6):
        obs, r, dones, infos = venv.step(np.zeros((8, 2), np.float32))
        ends += int(dones.sum())
    assert ends == 8 and "terminal_observation" in infos[0]
    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=32, n_epochs=1, seed=0, device="cpu",
                policy_kwargs={"net_arch": [16]})
    model.learn(total_timesteps=64)
