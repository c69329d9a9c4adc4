"""PPO: the VecEnv adapter, seeded determinism, and train -> save -> load -> evaluate.

Everything runs on the evaluation harness's tiny ``--quick`` world so the file stays fast.
"""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402

from agents.ppo import (  # noqa: E402
    ParallelEnvVecEnv,
    PPOPolicy,
    RasterFeaturesExtractor,
    layout_spec,
)
from baselines import train_ppo  # noqa: E402
from baselines.evaluate import QUICK  # noqa: E402
from hazard_search_env.core.config import HazardSearchConfig  # noqa: E402
from hazard_search_env.env.parallel import HazardSearchParallelEnv  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SMALL = HazardSearchConfig().replace(**QUICK, max_cycles=5)
FAST = ["--quick", "--n-steps", "16", "--batch-size", "32", "--n-epochs", "2",
        "--no-progress-bar", "--net-arch", "32", "32"]


def _venv(n_envs=1, config=SMALL, **kw):
    return ParallelEnvVecEnv([lambda: HazardSearchParallelEnv(config) for _ in range(n_envs)],
                             **kw)


def _actions(t, n_slots):
    """Fixed, step-dependent actions, the same for the adapter and the direct env."""
    rng = np.random.default_rng(1000 + t)
    return rng.uniform(-1, 1, (n_slots, 2)).astype(np.float32)


# ---- the VecEnv adapter ---------------------------------------------------------------------
def test_vecenv_slots_spaces_and_reset_match_the_env():
    venv = _venv(n_envs=2)
    assert venv.num_envs == 2 * SMALL.n_robots
    env = HazardSearchParallelEnv(SMALL)
    assert venv.observation_space == env.observation_space("robot_0")
    assert venv.action_space == env.action_space("robot_0")
    seeds = venv.seed(3)
    assert seeds == [3, 3, 4, 4]  # env copy k gets seed + k, one per slot
    obs = venv.reset()
    assert obs.shape == (4, env.observation_layout.size) and obs.dtype == np.float32
    for k in range(2):
        ref, _ = env.reset(seed=3 + k)
        for j, a in enumerate(env.possible_agents):
            np.testing.assert_array_equal(obs[2 * k + j], ref[a])
    assert len(venv.reset_infos) == 4 and "entropy" in venv.reset_infos[0]


def test_vecenv_steps_auto_resets_with_terminal_observation():
    venv = _venv(seed_offset=100)
    venv.seed(7)
    obs = venv.reset()
    env = HazardSearchParallelEnv(SMALL)
    ref, _ = env.reset(seed=107)
    agents = env.possible_agents
    np.testing.assert_array_equal(obs, np.stack([ref[a] for a in agents]))
    for t in range(SMALL.max_cycles + 2):  # crosses one episode end
        act = _actions(t, venv.num_envs)
        venv.step_async(act)
        obs, rew, done, infos = venv.step_wait()
        ref, r, term, trunc, info = env.step({a: act[j] for j, a in enumerate(agents)})
        np.testing.assert_allclose(rew, [r[a] for a in agents], rtol=1e-6)
        ended = t + 1 == SMALL.max_cycles
        assert done.tolist() == [ended] * len(agents)
        if ended:
            for j, a in enumerate(agents):
                np.testing.assert_array_equal(infos[j]["terminal_observation"], ref[a])
                assert infos[j]["TimeLimit.truncated"] is True
                assert infos[j]["ospa"] == info[a]["ospa"]
            ref, _ = env.reset()  # the env's own generator continues, as in the adapter
        else:
            assert all("terminal_observation" not in i for i in infos)
        np.testing.assert_array_equal(obs, np.stack([ref[a] for a in agents]))


def test_vecenv_attributes_methods_and_errors():
    venv = _venv(n_envs=2)
    assert venv.get_attr("config", indices=[0, 3]) == [SMALL, SMALL]
    venv.set_attr("tag", "x", indices=2)
    assert venv.get_attr("tag", indices=[2, 3]) == ["x", "x"]
    assert not hasattr(venv.envs[0], "tag")
    venv.reset()
    assert venv.env_method("information_gain", 0, indices=[0, 1]) == [
        venv.envs[0].information_gain(0)] * 2
    assert venv.env_is_wrapped(object) == [False] * 4
    with pytest.raises(ValueError, match="expected 4 actions"):
        venv.step_async(np.zeros((3, 2)))
    with pytest.raises(RuntimeError, match="step_async"):
        venv.step_wait()
    with pytest.raises(ValueError, match="at least one"):
        ParallelEnvVecEnv([])


def test_raster_extractor_reads_channels_by_name():
    spec = layout_spec(SMALL)
    env = HazardSearchParallelEnv(SMALL)
    fe = RasterFeaturesExtractor(env.observation_space("robot_0"), spec, features_dim=16)
    obs = torch.zeros(3, env.observation_layout.size)
    assert fe(obs).shape == (3, 16)
    off, shape = spec["ego_hazards"]
    stacked = fe._stack(obs + torch.arange(obs.shape[1]), fe.EGO)
    assert stacked.shape == (3, 4, *shape)
    assert stacked[0, 1, 0, 0].item() == off  # channel 1 is ego_hazards, from its own offset


# ---- seeded training ------------------------------------------------------------------------
def _first_update(tmp_path, name, seed=0, policy="mlp"):
    args = train_ppo.parse_args([*FAST, "--total-timesteps", "32", "--seed", str(seed),
                                 "--out", str(tmp_path / name), "--eval-freq", "0",
                                 "--checkpoint-freq", "0", "--policy", policy])
    model = train_ppo.train(args)
    assert model.num_timesteps == 32  # one rollout of 16 steps x 2 robots, then one update
    return {k: v.clone() for k, v in model.policy.state_dict().items()}


def test_seeded_training_gives_identical_first_update_weights(tmp_path):
    a = _first_update(tmp_path, "a")
    b = _first_update(tmp_path, "b")
    c = _first_update(tmp_path, "c", seed=1)
    assert a.keys() == b.keys()
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=0, atol=0)
    assert any(not torch.equal(a[k], c[k]) for k in a)


def test_cnn_policy_trains_and_saves(tmp_path):
    _first_update(tmp_path, "cnn", policy="cnn")
    model = PPO.load(tmp_path / "cnn" / "model.zip", device="cpu")
    assert type(model.policy.features_extractor).__name__ == "RasterFeaturesExtractor"


def test_cli_help_lists_every_field_with_its_docstring():
    text = train_ppo.build_parser().format_help()
    for f in train_ppo.dataclasses.fields(train_ppo.Args):
        assert "--" + f.name.replace("_", "-") in text
    assert "total agent-steps" in text


# ---- train -> save -> load -> evaluate, as subprocesses ---------------------------------------
def test_train_script_and_evaluate_smoke(tmp_path):
    out = tmp_path / "ppo"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    cmd = [sys.executable, "-m", "baselines.train_ppo", "--total-timesteps", "256", "--seed", "0",
           "--out", str(out), *FAST, "--eval-freq", "128", "--eval-episodes", "1",
           "--checkpoint-freq", "128"]
    subprocess.run(cmd, check=True, cwd=ROOT, env=env, capture_output=True, timeout=120)
    for name in ("policy.json", "policy.pt", "normalization.npz", "model.zip", "vecnormalize.pkl",
                 "config.json", "meta.json", "progress.csv", "evals.csv", "learning_curve.png",
                 "best/policy.pt", "best/model.zip",
                 "checkpoints/ppo_256_steps.zip", "checkpoints/ppo_vecnormalize_256_steps.pkl"):
        assert (out / name).stat().st_size > 0, name
    saved = HazardSearchConfig.from_dict(json.loads((out / "config.json").read_text()))
    assert saved.width == QUICK["width"] and saved.n_robots == QUICK["n_robots"]
    assert json.loads((out / "meta.json").read_text())["timesteps"] == 256

    cmd = [sys.executable, "-m", "baselines.evaluate", "--policies", f"ppo:{out},random",
           "--quick", "--steps", "25", "--seeds", "1", "--workers", "1", "--out",
           str(tmp_path / "eval")]  # the training horizon (t / max_cycles is observed)
    subprocess.run(cmd, check=True, cwd=ROOT, env=env, capture_output=True, timeout=120)
    with open(tmp_path / "eval" / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["policy"] for r in rows] == [f"ppo:{out}", "random"]
    # its final OSPA, recomputed on a replay of the episode (seed 0) in this process
    from ospa_reference import replay

    from baselines.common import make_policy

    ref = replay(HazardSearchConfig(**QUICK, max_cycles=25), make_policy(f"ppo:{out}"),
                 int(rows[0]["seed"]))
    assert float(rows[0]["final_ospa"]) == pytest.approx(ref["robots"], abs=1e-9)
    assert float(rows[0]["team_final_ospa"]) == pytest.approx(ref["team"], abs=1e-9)

    # the saved model loads and acts in the env, deterministically, inside the action box
    policy = PPOPolicy.load(out)
    assert policy.config == saved and policy.obs_rms is not None
    env_ = HazardSearchParallelEnv(saved)
    obs, _ = env_.reset(seed=0)
    policy.reset(0)
    a1 = policy.act(env_, obs)
    a2 = policy.act(env_, obs)
    assert set(a1) == set(env_.agents)
    for a in a1:
        assert a1[a].shape == (2,) and a1[a].dtype == np.float32
        assert np.all(np.abs(a1[a]) <= 1.0)
        np.testing.assert_array_equal(a1[a], a2[a])
    while env_.agents:
        obs, *_ = env_.step(policy.act(env_, obs))
    # another world has the same observation size but another meaning (x / W, t / max_cycles):
    # refused, naming the field and both values; another sensor radius changes the size
    big = HazardSearchParallelEnv(HazardSearchConfig())
    with pytest.raises(ValueError, match=r"width=20\.0 \(trained: 10\.0\)"):
        policy.act(big, big.reset(seed=0)[0])
    with pytest.raises(ValueError, match="observation size"):
        odd = HazardSearchParallelEnv(saved.replace(sensor_radius=4.0))
        policy.act(odd, odd.reset(seed=0)[0])
    other = HazardSearchParallelEnv(saved.replace(max_cycles=7))
    for _ in range(2):  # refused every time, not only the first
        with pytest.raises(ValueError, match="max_cycles"):
            policy.act(other, other.reset(seed=0)[0])
    with pytest.raises(FileNotFoundError, match="train_ppo"):
        PPOPolicy.load(tmp_path / "missing")
