"""PPO on the batched simulator (agents/learned/vec_rl.py, baselines/train_rl.py): the slots'
inputs give the shipped policy's actions, the final-OSPA reward term, episode ends and
resets, seed rules, and a tiny training run that writes loadable models."""

from __future__ import annotations

import numpy as np
import pytest
import torch

pytest.importorskip("stable_baselines3")

from agents.learned import LearnedPolicy  # noqa: E402
from agents.learned.features import NEIGHBOUR_DIM, self_size  # noqa: E402
from agents.learned.rl import split_flat  # noqa: E402
from agents.learned.vec_rl import (  # noqa: E402
    LearnedFeatureVecEnv,
    evaluate_net,
    flat_inputs,
    unit,
)
from baselines import train_rl  # noqa: E402
from hazard_search_env.vector.bridge import views  # noqa: E402

torch.set_num_threads(1)
MODEL = "models/learned_default"


@pytest.fixture(scope="module")
def policy():
    return LearnedPolicy.load(MODEL)


def test_flat_inputs_give_the_shipped_policys_actions(policy):
    """The padded layout (``k = N``, own row masked) through the net equals the policy acting
    on the bridged views of every environment, at several states."""
    env = LearnedFeatureVecEnv(3, "paper", seed=10001, ospa_weight=1.0)
    vec = env.vec
    obs, _ = vec.reset(seed=10001)
    rng = np.random.default_rng(3)
    N, sd = vec.n_robots, self_size(vec.config)
    for _ in range(4):
        flat = flat_inputs(vec, obs).reshape(vec.num_envs * N, -1)
        x, nbr, mask = split_flat(flat, sd, N)
        assert not mask.reshape(vec.num_envs, N, N).diagonal(dim1=1, dim2=2).any()
        with torch.no_grad():
            mine = unit(policy.net(x, nbr, mask)).numpy().reshape(vec.num_envs, N, 2)
        for b in range(vec.num_envs):
            vw = views(vec, b)
            o = {a: obs[b, i].numpy() for i, a in enumerate(vw)}
            acts = policy.act(vw, o)
            ref = np.stack([acts[a] for a in vw])
            np.testing.assert_allclose(mine[b], ref, atol=2e-4)
        obs, *_ = vec.step(torch.as_tensor(rng.uniform(-1, 1, (vec.num_envs, N, 2))))


def test_episode_end_reward_resets_and_seeds():
    """Across two episode ends: the last step's reward is the env's minus ``w`` times each
    robot's final OSPA, ``dones`` mark every slot of the ended env, the env restarts, and the
    same seed gives the same slots' observations and rewards."""
    runs = {}
    for w in (0.0, 3.0):
        env = LearnedFeatureVecEnv(2, "paper", seed=10002, ospa_weight=w, max_cycles=6)
        obs0 = env.reset()
        assert obs0.shape == (8, env.observation_space.shape[0])
        rng = np.random.default_rng(0)
        rows = []
        for t in range(1, 14):
            env.step_async(rng.uniform(-1, 1, (8, 2)))
            obs, r, dones, infos = env.step_wait()
            assert np.isfinite(obs).all() and np.isfinite(r).all()
            assert dones.all() == (t % 6 == 0) and dones.any() == (t % 6 == 0)
            if t % 6 == 0:
                assert all(i["TimeLimit.truncated"] is False for i in infos)
                assert all("terminal_observation" in i for i in infos)
                assert int(env.vec.t.max()) == 0
            rows.append((obs, r))
        runs[w] = (rows, [f[0] for f in env.finished])
    (a, fin_a), (b, fin_b) = runs[0.0], runs[3.0]
    assert len(fin_a) == 4 and fin_a == fin_b
    for t, ((oa, ra), (ob, rb)) in enumerate(zip(a, b, strict=True), start=1):
        np.testing.assert_array_equal(oa, ob)
        if t % 6:
            np.testing.assert_array_equal(ra, rb)
        else:
            gap = ra - rb
            assert (gap > 0).all()  # minus 3 x OSPA (> 0 here: no map is exact so early)
    # the terminal term's size: 3 x the mean OSPA of the env's robots, averaged over robots
    gaps = [(a[t - 1][1] - b[t - 1][1]).reshape(2, 4).mean(axis=1) for t in (6, 12)]
    np.testing.assert_allclose(np.concatenate(gaps), 3.0 * np.array(fin_a), rtol=1e-5)


def test_nan_actions_raise():
    env = LearnedFeatureVecEnv(1, "paper", seed=10003)
    env.reset()
    with pytest.raises(ValueError, match="NaN"):
        env.step_async(np.full((4, 2), np.nan))


def test_evaluate_net_is_deterministic(policy):
    a = evaluate_net(policy.net, "paper", num_envs=2, seed=10004, max_cycles=8)
    b = evaluate_net(policy.net, "paper", num_envs=2, seed=10004, max_cycles=8)
    np.testing.assert_array_equal(a["ospa"], b["ospa"])
    assert a["ospa"].shape == (2,) and np.all((a["ospa"] >= 0) & (a["ospa"] <= 10))


@pytest.mark.parametrize("flag,value", [("--seed", "9500"), ("--eval-seed", "5003"),
                                        ("--seed", "10")])
def test_training_and_validation_seeds_are_checked(flag, value):
    with pytest.raises(ValueError, match=flag):
        train_rl.main(["--init", MODEL, flag, value, "--out", "/nonexistent"])


def test_tiny_training_run_writes_loadable_models(tmp_path, policy):
    out = tmp_path / "rl"
    meta = train_rl.main(["--init", MODEL, "--out", str(out), "--agent-steps", "128",
                          "--num-envs", "2", "--n-steps", "8", "--batch-size", "32",
                          "--epochs", "1", "--critic-warmup", "1", "--eval-envs", "2",
                          "--eval-every", "1", "--config", "max_cycles=6"])
    assert meta["agent_steps"] == 128  # two rollouts of 2 envs x 4 robots x 8 steps
    assert [r["rollout"] for r in meta["curve"]] == [0, 1, 2]
    for name in ("best", "final"):
        pol = LearnedPolicy.load(out / name)
        assert pol.net.self_dim == policy.net.self_dim
    assert (out / "curve.csv").read_text().startswith("rollout,agent_steps,ospa")
    # the critic warm-up left the actor as the clone after the first rollout; the second moved
    first = LearnedPolicy.load(out / "final").net.state_dict()
    moved = max(float((first[k] - v).abs().max()) for k, v in policy.net.state_dict().items())
    assert moved > 0
    assert NEIGHBOUR_DIM == 4
    # a continued stage: from the RL checkpoint, anchored at the clone, its curve following on
    more = train_rl.main(["--init", str(out / "final"), "--anchor", MODEL,
                          "--prior-agent-steps", "128", "--out", str(tmp_path / "rl2"),
                          "--agent-steps", "64", "--num-envs", "2", "--n-steps", "8",
                          "--batch-size", "32", "--epochs", "1", "--critic-warmup", "0",
                          "--eval-envs", "2", "--eval-every", "1", "--config", "max_cycles=6"])
    assert more["agent_steps"] == 192 and more["prior_agent_steps"] == 128
    assert [r["agent_steps"] for r in more["curve"]] == [128, 192]
    assert more["anchor"] == MODEL and more["init"] == str(out / "final")
    # its learning-curve figure, the earlier stage as its own series, a baseline on one of the
    # two validation episodes
    import json

    from baselines import rl_report

    fig = rl_report.main(["--run", str(tmp_path / "rl2"), "--policies", "lawnmower",
                          "--baseline-envs", "1", "--before", str(out)])
    assert fig.stat().st_size > 0
    cached = json.loads((tmp_path / "rl2" / "validation_baselines.json").read_text())
    assert len(cached["lawnmower"]["ospa"]) == 1
    with pytest.raises(ValueError, match="--baseline-envs"):
        rl_report.main(["--run", str(tmp_path / "rl2"), "--policies", "lawnmower",
                        "--baseline-envs", "3"])
    with pytest.raises(ValueError, match="--prior-agent-steps"):
        train_rl.main(["--init", MODEL, "--prior-agent-steps", "-1", "--out", "/nonexistent"])


@pytest.mark.parametrize("scenario,steps,n_envs", [("paper", 40, 2), ("large", 12, 1)])
def test_team_belief_equals_the_harness_team_belief(scenario, steps, n_envs):
    """The batched team belief against ``run_episode``'s (a belief of the config's kind fed
    ``env.last_readings`` every step) on the same episodes as the replay test: same truth,
    actions and uniforms, within 1e-9, with failures and detections along the way."""
    from agents.learned.vec_rl import TeamBelief
    from hazard_search_env.vector import make_vec
    from tests.test_vector_replay import _actions, twins

    seed = 10007
    vec = make_vec(n_envs, scenario, seed=seed, max_cycles=steps + 1, autoreset=False)
    vec.reset(seed=seed)
    hazard = vec.q[0, 0].numpy() + 3.0  # next to robot 0's start: the robots drive into it
    vec.reset(seed=seed, options={"hazards": hazard[None]})
    team = TeamBelief(vec)
    refs, draws, _ = twins(vec)
    teams = [env.new_belief() for env in refs]
    goal = hazard
    rng = np.random.default_rng(seed)
    events = failures = 0
    for _ in range(steps):
        act = _actions(rng, vec.q.numpy(), goal, n_envs)
        vec.step(torch.as_tensor(act))
        team.update()
        for b, env in enumerate(refs):
            draws[b].u = vec.last_uniforms[b].numpy().copy()
            env.step({a: act[b, i] for i, a in enumerate(env.agents)})
            teams[b].incorporate(env.last_readings)
            events += sum(m.z for m in env.last_readings)
            failures += sum(m.f for m in env.last_readings)
            np.testing.assert_allclose(team.P[b].numpy(), teams[b].target_occupancy(),
                                       rtol=0, atol=1e-9)
    assert events > 0 and failures > 0
    ospa = team.ospa(torch.arange(n_envs))
    for b in range(n_envs):
        from hazard_search_env.core.metrics import ospa_and_gospa

        want = ospa_and_gospa(teams[b].map_positions(), refs[b].world.targets)[0]
        assert abs(ospa[b] - want) < 1e-9


def test_team_score_is_the_same_for_every_robot_of_an_env():
    runs = {}
    for w in (0.0, 2.0):
        env = LearnedFeatureVecEnv(2, "paper", seed=10008, ospa_weight=w, score="team",
                                   max_cycles=5)
        env.reset()
        rng = np.random.default_rng(1)
        for _ in range(5):
            env.step_async(rng.uniform(-1, 1, (8, 2)))
            _, r, dones, _ = env.step_wait()
        assert dones.all()
        runs[w] = (r, [f[0] for f in env.finished])
    gap = (runs[0.0][0] - runs[2.0][0]).reshape(2, 4)
    np.testing.assert_allclose(gap, np.repeat(2.0 * np.array(runs[0.0][1])[:, None], 4, 1),
                               rtol=1e-5)
    with pytest.raises(ValueError, match="score"):
        LearnedFeatureVecEnv(1, "paper", score="mine")


def test_paired_comparison_against_a_hand_computation(tmp_path):
    from scipy import stats

    from baselines import paired

    rng = np.random.default_rng(5)
    a, b = rng.uniform(0.5, 3, 12), rng.uniform(0.5, 3, 12)
    fa, fb = rng.integers(0, 4, 12), rng.integers(0, 4, 12)
    rows = []
    for s in range(12):
        rows.append({"policy": "x", "seed": 5000 + s, "final_ospa": a[s], "failures": fa[s],
                     "act_seconds": 0.1})
        rows.append({"policy": "ref", "seed": 5000 + s, "final_ospa": b[s],
                     "failures": fb[s], "act_seconds": 2.0})
    rows.append({"policy": "ref", "seed": 7, "final_ospa": 9.0, "failures": 0,
                 "act_seconds": 1.0})  # unpaired: ignored
    res = paired.paired(rows, "x", "ref")
    d = a - b
    assert res["n"] == 12 and res["better"] == int((d < 0).sum())
    assert res["diff"] == pytest.approx(d.mean())
    assert res["diff_ci95"] == pytest.approx(stats.t.ppf(0.975, 11) * d.std(ddof=1) / 12 ** 0.5)
    assert res["ratio"] == pytest.approx(a.mean() / b.mean())
    assert res["failures_diff"] == pytest.approx((fa - fb).mean())
    assert res["decision_speedup"] == pytest.approx(20.0)
    with pytest.raises(ValueError, match="no rows of policy 'y'"):
        paired.paired(rows, "y", "ref")


def test_shipped_rl_model_loads_and_records_its_stages():
    import json
    from pathlib import Path

    pol = LearnedPolicy.load("models/rl_paper")
    meta = json.loads(Path("models/rl_paper/meta.json").read_text())
    assert [s["stage"] for s in meta["stages"]][1:] == ["rl", "rl, continued"]
    assert meta["stages"][1]["agent_steps"] == 5_734_400
    assert meta["agent_steps"] == meta["stages"][2]["agent_steps"] == 10_240_000 >= 10**7
    curve = Path("models/rl_paper/curve.csv").read_text().splitlines()
    assert curve[0].startswith("rollout,agent_steps,ospa") and len(curve) == 12
    assert [int(r.split(",")[1]) for r in curve[1:]] == [5_120_000 + 512_000 * k
                                                         for k in range(11)]
    stage1 = Path("models/rl_paper/stage1_curve.csv").read_text().splitlines()
    assert stage1[0].startswith("rollout,agent_steps,ospa") and len(stage1) == 13
    assert pol.net.self_dim == LearnedPolicy.load(MODEL).net.self_dim


SEEN: list[float] = []  # what the policies below saw, in call order (outside any copy)


class _Counting:
    """A policy with per-agent state keyed by name (as the reference's planner mode is): its
    direction follows the parity of its agent's calls.  Each call notes a checksum of the
    observations it got in :data:`SEEN`."""

    def reset(self, seed=None):
        self.calls = {}

    def act(self, views, observations):
        SEEN.append(float(sum(np.asarray(o, dtype=np.float64).sum() * (k + 1)
                              for k, o in enumerate(observations.values()))))
        out = {}
        for a in views:
            self.calls[a] = self.calls.get(a, 0) + 1
            out[a] = np.array([1.0, 0.0]) if self.calls[a] % 2 else np.array([0.0, 1.0])
        return out


def test_evaluate_policy_gives_each_environment_its_own_policy_state():
    # env 0's episode must not depend on the other environments of the batch: a shared
    # policy object counted env 1's calls as env 0's robots'
    from agents.learned.vec_rl import evaluate_policy

    kw = dict(seed=10007, max_cycles=12)
    SEEN.clear()
    evaluate_policy(_Counting(), "paper", num_envs=2, **kw)
    in_batch = SEEN[0::2]  # env 0, env 1, env 0, ... at each step
    SEEN.clear()
    evaluate_policy(_Counting(), "paper", num_envs=1, **kw)
    assert len(SEEN) == 12 and in_batch == SEEN


@pytest.mark.slow
def test_evaluate_policy_reference_alone_and_in_a_batch():
    # the reference keeps its planner mode per agent name (a shared object gave env 0
    # 5.27 m in a batch of 3 against 5.52 m alone)
    from agents.learned.vec_rl import evaluate_policy
    from agents.registry import make_policy

    kw = dict(seed=10007, max_cycles=60)
    two = evaluate_policy(make_policy("mi_gradient"), "paper", num_envs=2, **kw)
    one = evaluate_policy(make_policy("mi_gradient"), "paper", num_envs=1, **kw)
    assert two["ospa"][0] == one["ospa"][0]
