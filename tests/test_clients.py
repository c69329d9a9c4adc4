"""Other libraries driving the env for many steps: fixed info shapes across episode ends.

Gymnasium's ``make_vec`` (sync and async, both ids), TorchRL's ``PettingZooWrapper``, SuperSuit
with SB3's vector envs, and this project's SB3 adapter all stack the per-agent infos into
fixed-size buffers, so every info key must have the same shape and dtype at reset and at every
step of every episode.  The checkers step too few times to see a changing shape.
"""

import os
import warnings

import gymnasium as gym
import numpy as np
import pytest

import hazard_search_env  # noqa: F401  (registers the Gymnasium ids)
from hazard_search_env import hazard_search_v0
from hazard_search_env.core.metrics import ospa_and_gospa

os.environ.setdefault("OMP_NUM_THREADS", "1")

# a small world with short episodes: 1000 steps cross dozens of episode ends, and the estimate
# grows and shrinks between 0 and max_targets on the way
SMALL = dict(width=10.0, height=10.0, root_cells=(2, 2), max_leaves=16, max_targets=2,
             max_hazards=1, hazard_cells=(4, 4), max_cycles=25, hazard_base_clearance=2.0)


def signature(info: dict) -> dict:
    """``{key: (type, shape, dtype)}`` of one agent's info."""
    out = {}
    for k, v in info.items():
        if isinstance(v, np.ndarray):
            out[k] = ("array", v.shape, v.dtype)
        else:
            out[k] = (type(v).__name__, (), None)
    return out


def test_every_info_key_has_one_shape_and_dtype_and_map_targets_is_padded():
    env = hazard_search_v0.parallel_env(n_robots=2, **SMALL)
    obs, infos = env.reset(seed=0)
    ref = signature(infos["robot_0"])
    assert ref["map_targets"] == ("array", (SMALL["max_targets"], 2), np.dtype(np.float64))
    assert ref["n_map_targets"] == ("int", (), None)
    rng = np.random.default_rng(0)
    counts = set()
    for episode in range(4):
        if episode:
            obs, infos = env.reset(seed=episode)
        while True:
            for i, a in enumerate(env.possible_agents):
                info = infos[a]
                assert signature(info) == ref, a
                n = info["n_map_targets"]
                counts.add(n)
                est = env.beliefs[i].map_positions()
                np.testing.assert_array_equal(info["map_targets"][:n], est)
                assert (info["map_targets"][n:] == -1.0).all()  # padding
                if env.t % env.config.metrics_every == 0:  # metrics of the unpadded estimate
                    o, g = ospa_and_gospa(est, env.world.targets)
                    assert (info["ospa"], info["gospa"]) == (o, g)
            if not env.agents:
                break
            obs, _, _, _, infos = env.step(
                {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents})
    assert len(counts) > 1, "the estimate's size never changed; the test shows nothing"


@pytest.mark.parametrize("mode", ["sync", "async"])
@pytest.mark.parametrize("env_id", ["HazardSearch-v0", "HazardSearchTeam-v0"])
def test_gymnasium_make_vec_runs_1000_steps_across_episode_ends(env_id, mode):
    kwargs = dict(SMALL, n_robots=2) if env_id == "HazardSearchTeam-v0" else SMALL
    envs = gym.make_vec(env_id, num_envs=2, vectorization_mode=mode, **kwargs)
    try:
        envs.action_space.seed(0)
        obs, infos = envs.reset(seed=0)
        ends = 0
        for _ in range(1000):
            obs, rew, term, trunc, infos = envs.step(envs.action_space.sample())
            ends += int(np.sum(term | trunc))
            assert obs.shape == envs.observation_space.shape
        leaf = infos["agents"]["robot_0"] if env_id == "HazardSearchTeam-v0" else infos
        assert leaf["map_targets"].shape == (2, SMALL["max_targets"], 2)
        assert leaf["n_map_targets"].shape == (2,)
        # next-step autoreset: an episode takes max_cycles steps and one reset step
        assert ends == 2 * (1000 // (SMALL["max_cycles"] + 1))
    finally:  # a failed step leaves async workers mid-call: terminate them, never wait
        envs.close(terminate=True) if mode == "async" else envs.close()


def test_torchrl_pettingzoo_wrapper_rollout_of_500_steps():
    pytest.importorskip("torchrl")
    import torch
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper

    torch.set_num_threads(1)
    env = PettingZooWrapper(env=hazard_search_v0.parallel_env(n_robots=2, **SMALL),
                            return_state=True, use_mask=False)
    from torchrl.envs.utils import check_env_specs

    check_env_specs(env)
    env.set_seed(0)
    td = env.rollout(500, break_when_any_done=False)
    assert td.batch_size == torch.Size([500])
    group = next(iter(env.group_map))
    info = td["next", group, "info"]
    assert info["map_targets"].shape == (500, 2, SMALL["max_targets"], 2)
    assert info["n_map_targets"].shape == (500, 2)
    assert int(td["next", "done"].sum()) >= 500 // SMALL["max_cycles"] - 1
    # the padded rows (-1, outside the world) are exactly those past the count
    n = info["n_map_targets"].reshape(-1)
    m = info["map_targets"].reshape(-1, SMALL["max_targets"], 2)
    rows = torch.arange(SMALL["max_targets"])[None, :] >= n[:, None]
    assert torch.equal(m[..., 0] == -1.0, rows)
    assert len(set(n.tolist())) > 1
    env.close()


def test_supersuit_vector_env_under_sb3_runs_across_episode_ends():
    ss = pytest.importorskip("supersuit")
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import VecMonitor

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        venv = ss.pettingzoo_env_to_vec_env_v1(hazard_search_v0.parallel_env(n_robots=2,
                                                                              **SMALL))
        venv = ss.concat_vec_envs_v1(venv, 2, num_cpus=0, base_class="stable_baselines3")
        venv = VecMonitor(venv)
    assert venv.num_envs == 4
    venv.reset()
    rng = np.random.default_rng(0)
    dones = 0
    for _ in range(3 * SMALL["max_cycles"] + 2):
        obs, rew, done, infos = venv.step(rng.uniform(-1, 1, (4, 2)).astype(np.float32))
        dones += int(done.sum())
        assert obs.shape == (4, *venv.observation_space.shape)
        assert all(i["map_targets"].shape == (SMALL["max_targets"], 2) for i in infos)
    assert dones == 3 * 4
    venv.close()


def test_project_sb3_adapter_infos_keep_their_shapes():
    pytest.importorskip("stable_baselines3")
    from agents.ppo import ParallelEnvVecEnv

    venv = ParallelEnvVecEnv([lambda: hazard_search_v0.parallel_env(n_robots=2, **SMALL)] * 2)
    venv.seed(0)
    venv.reset()
    ref = signature(venv.reset_infos[0])
    for _ in range(2 * SMALL["max_cycles"] + 1):
        _, _, dones, infos = venv.step(np.zeros((4, 2), dtype=np.float32))
        for info in infos:
            sig = signature({k: v for k, v in info.items()
                             if k not in ("terminal_observation", "TimeLimit.truncated")})
            assert sig == ref
    venv.close()
