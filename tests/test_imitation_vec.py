"""Imitation data from the batched simulator (baselines/imitation_vec.py): labels and inputs at
the first step equal the ParallelEnv twin's (an independent path: its own views and features),
environment b's rows do not depend on the batch, and DAgger's mixture hands robot-steps to the
learner."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from agents.learned import LearnedPolicy
from agents.learned.features import FeatureExtractor
from agents.mi_gradient import MIGradientPolicy
from baselines.imitation_data import KEYS
from baselines.imitation_vec import episode_id, rollout_vec
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.vector.env import VecHazardSearchEnv
from tests.test_vector_replay import twins

torch.set_num_threads(1)

MODEL = "models/learned_default"
CFG = HazardSearchConfig.from_scenario("paper", belief="factored", max_cycles=6)


@pytest.fixture(scope="module")
def batch():
    return rollout_vec(CFG, 10021, 2)


def test_rows_cover_every_robot_step_with_unique_episode_ids(batch):
    data, summ = batch
    E, N, T = 2, CFG.n_robots, CFG.max_cycles
    assert set(data) == set(KEYS) and len(data["y"]) == E * N * T
    assert sorted(np.unique(data["seed"]).tolist()) == [episode_id(10021, b) for b in range(E)]
    assert data["nbr"].shape == (E * N * T, N - 1, 4)
    assert np.all(data["count"] <= N - 1) and np.all(data["round"] == 0)
    assert [s["learner_share"] for s in summ] == [0.0, 0.0]
    assert all(0.0 <= s["team_final_ospa"] <= 10.0 for s in summ)


def test_first_step_labels_and_inputs_equal_the_parallel_envs(batch):
    data, _ = batch
    vec = VecHazardSearchEnv(CFG, 2, metrics="end", autoreset=False)
    vec.reset(seed=10021)
    refs, _, first = twins(vec)
    fx = FeatureExtractor()
    for b, env in enumerate(refs):
        expert = MIGradientPolicy()
        expert.reset(episode_id(10021, b))
        want = expert.act({a: env.view(a) for a in env.agents}, first[b])
        rows = np.flatnonzero((data["seed"] == episode_id(10021, b)) & (data["t"] == 0))
        for i, a in zip(data["robot"][rows], env.agents, strict=True):
            r = rows[i]
            np.testing.assert_allclose(data["y"][r], want[a], rtol=0, atol=1e-6)
            x, nbr = fx(env.view(a), first[b][a])
            np.testing.assert_allclose(data["x"][r], x, rtol=1e-5, atol=1e-5)
            assert data["count"][r] == len(nbr)
            np.testing.assert_allclose(data["nbr"][r][:len(nbr)], nbr, rtol=1e-5, atol=1e-6)


def test_environment_zero_does_not_depend_on_the_batch(batch):
    data, _ = batch
    one, _ = rollout_vec(CFG, 10021, 1)
    zero = data["seed"] == episode_id(10021, 0)
    for k in KEYS:
        np.testing.assert_array_equal(data[k][zero], one[k], err_msg=k)


def test_dagger_mixture_hands_robot_steps_to_the_learner():
    learner = LearnedPolicy.load(MODEL)
    cfg = CFG.replace(max_cycles=4)
    data, summ = rollout_vec(cfg, 10022, 2, learner, beta=0.0, round_=2)
    assert [s["learner_share"] for s in summ] == [1.0, 1.0]
    assert np.all(data["round"] == 2)
    with pytest.raises(ValueError, match="beta"):
        rollout_vec(cfg, 10022, 1, learner, beta=1.5)
    with pytest.raises(ValueError, match="belief"):
        rollout_vec(cfg.replace(belief="exact"), 10022, 1)


def test_imitate_on_the_batched_simulator_from_a_shipped_model(tmp_path):
    import json

    from baselines import imitate

    out = tmp_path / "model"
    imitate.main(["--quick", "--sim", "vector", "--batch-envs", "2", "--config",
                  "belief=factored", "--init", MODEL, "--out", str(out)])
    meta = json.loads((out / "meta.json").read_text())
    assert meta["sim"] == "vector" and meta["init"] == MODEL
    assert meta["expert_seeds"] == [episode_id(10000, 0), episode_id(10000, 1)]
    assert meta["dagger_seeds"] == {"1": [episode_id(11100, 0), episode_id(11100, 1)]}
    assert meta["labels_per_round"] == [60, 60]  # 2 envs x 2 robots x 15 steps per round
    assert np.isfinite(meta["rounds"][1]["eval_team_final_ospa"])
    LearnedPolicy.load(out)
    assert meta["rounds"][0]["rollout_learner_share"] == 0.0  # the reference drove round 0
    with pytest.raises(ValueError, match="belief=factored"):
        imitate.main(["--quick", "--sim", "vector", "--out", str(tmp_path / "x")])
    with pytest.raises(ValueError, match="--batch-envs"):
        imitate.main(["--quick", "--sim", "vector", "--batch-envs", "0", "--config",
                      "belief=factored", "--out", str(tmp_path / "x")])


def test_imitate_first_round_driven_by_the_init_model(tmp_path):
    """``--expert-beta 0`` with ``--init``: the shipped model drives every robot-step of the
    first episodes, and every one of them still carries the reference's label."""
    import json

    from baselines import imitate

    out = tmp_path / "model"
    imitate.main(["--quick", "--sim", "vector", "--batch-envs", "2", "--config",
                  "belief=factored", "--init", MODEL, "--expert-beta", "0",
                  "--dagger-rounds", "0", "--out", str(out)])
    meta = json.loads((out / "meta.json").read_text())
    first = meta["rounds"][0]
    assert first["beta"] == 0.0 and first["rollout_learner_share"] == 1.0
    assert meta["labels_per_round"] == [60]
    data = np.load(out / "data" / "round_0.npz")
    assert np.isfinite(data["y"]).all() and len(data["y"]) == 60
    with pytest.raises(ValueError, match="--expert-beta must be in"):
        imitate.main(["--quick", "--expert-beta", "1.5", "--out", str(tmp_path / "x")])
    with pytest.raises(ValueError, match="needs --init"):
        imitate.main(["--quick", "--expert-beta", "0.5", "--out", str(tmp_path / "x")])
