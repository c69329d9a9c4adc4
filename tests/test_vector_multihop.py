"""Multi-hop communication (``comm_multihop=True``) in the batched simulator: it and the
ParallelEnv replay the same episodes (same truth, actions and uniforms; the replay of
``tests/test_vector_replay.py``) to within 1e-9 in float64, beliefs, observations and rewards
at every step, across an episode end; readings are relayed (more than one hop), none reaches a
node twice, and a step with no slot left for its reading is refused."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hazard_search_env.env.parallel import HazardSearchParallelEnv
from hazard_search_env.vector import env as vec_env
from hazard_search_env.vector import make_vec
from tests.test_vector_replay import LARGE, TOL, _actions, _Draws

torch.set_num_threads(1)


def _references(vec, cfg):
    """One ParallelEnv per environment, started from the batched env's current episode."""
    refs = []
    for b in range(vec.num_envs):
        env = HazardSearchParallelEnv(cfg)
        tm, hm = vec.target_mask[b].numpy(), vec.hazard_mask[b].numpy()
        o, _ = env.reset(seed=0, options={
            "robots": vec.q[b].numpy(), "targets": vec.targets[b].numpy()[tm],
            "hazards": vec.hazards[b].numpy()[hm]})
        d = _Draws()
        env.world.rng = d
        refs.append((env, d, o))
    return refs


def _counted(vec, act, stats):
    """``vec.step(act)``, counting the readings delivered by a node other than the one that
    took them (a relay: never under one hop) and the relayed failure notices."""
    real = vec_env.route_multihop

    def counting(held, failures, t, near, failed):
        adj, d = real(held, failures, t, near, failed)
        N = failed.shape[1]
        active = torch.cat([~failed, torch.ones_like(failed[:, :1])], dim=1)
        contact = near & active[:, :, None] & active[:, None, :]
        j = d.node - d.env * (N + 1)
        relayed = (j != d.sender) & ~contact[d.env, j, d.sender]
        stats["deliveries"] += int(d.node.numel() + d.notice_node.numel())
        stats["relayed"] += int(relayed.sum())
        stats["relayed_notices"] += int((d.notice_step != t[d.notice_env]).sum())
        return adj, d

    vec_env.route_multihop = counting
    try:
        return vec.step(torch.as_tensor(act))
    finally:
        vec_env.route_multihop = real


def _replay_episodes(scenario, steps, episodes, n_envs, options, goal, seed, ref_cfg=None,
                     **overrides):
    """Replay ``episodes`` episodes of ``steps`` steps; returns the largest difference seen
    and counts of what happened (failures, relayed deliveries, notices relayed)."""
    vec = make_vec(n_envs, scenario, seed=seed, max_cycles=steps, **overrides)
    obs, _ = vec.reset(seed=seed, options=options)
    cfg = vec.config
    N = cfg.n_robots
    stats = {"failures": 0, "relayed": 0, "relayed_notices": 0, "deliveries": 0}
    worst = 0.0
    rng = np.random.default_rng(seed + 17)
    for episode in range(episodes):
        refs = _references(vec, ref_cfg or cfg)
        for b, (env, _, o) in enumerate(refs):
            for i, a in enumerate(env.agents):
                np.testing.assert_allclose(obs[b, i].numpy(), o[a], rtol=2e-7, atol=TOL)
        for step in range(1, steps + 1):
            act = _actions(rng, vec.q.numpy(), goal, n_envs)
            obs, rew, _, trunc, info = _counted(vec, act, stats)
            last = step == steps
            seen = obs  # the next episode's first observation, after the end
            if last:
                assert bool(trunc.all())
                seen = info["final_observation"]
            for b, (env, draws, _) in enumerate(refs):
                draws.u = vec.last_uniforms[b].numpy().copy()
                o, r, _, tr, inf = env.step({a: act[b, i] for i, a in enumerate(env.agents)})
                assert tr[env.possible_agents[0]] == last
                stats["failures"] += int(sum(inf[a]["failed"] for a in env.possible_agents))
                for i, a in enumerate(env.possible_agents):
                    dr = abs(float(rew[b, i]) - r[a])
                    worst = max(worst, dr)
                    assert dr <= TOL, (episode, step, b, i, dr)
                    np.testing.assert_allclose(seen[b, i].numpy(), o[a], rtol=2e-7, atol=TOL,
                                               err_msg=f"obs ep {episode} step {step} env {b}")
                if last:
                    continue
                for i in range(N + 1):
                    bel = env.beliefs[i] if i < N else env.base_belief
                    dp = np.abs(vec.P[b, i].numpy() - bel.p).max()
                    dh = np.abs(vec.R[b, i].numpy() - bel.r).max()
                    worst = max(worst, dp, dh)
                    assert dp <= TOL and dh <= TOL, (episode, step, b, i, dp, dh)
                    held = set(bel.keys)
                    assert int((vec.arrived[b, i] >= 0).sum()) == len(held), (step, b, i)
                np.testing.assert_allclose(vec.q[b].numpy(), env.world.positions, rtol=0,
                                           atol=1e-12)
    return worst, stats


def test_replay_large_multihop_across_an_episode_end():
    worst, stats = _replay_episodes("large", 24, 2, 1, LARGE, np.array([50.0, 50.0]), seed=5,
                                    comm_multihop=True)
    print(f"multihop replay: max |difference| {worst:.3e}, {stats}")
    assert worst <= TOL
    assert stats["failures"] >= 1 and stats["relayed"] > 0, stats


def test_replay_sparse_comms_multihop_two_envs():
    worst, stats = _replay_episodes("sparse-comms", 24, 2, 2, None, np.array([30.0, 30.0]),
                                    seed=3, comm_multihop=True)
    print(f"multihop replay sparse-comms: max |difference| {worst:.3e}, {stats}")
    assert stats["relayed"] > 0, stats


def test_replay_fails_against_the_one_hop_parallel_env():
    """The same batched multi-hop episode against a one-hop ParallelEnv must break the replay
    (the relays change the beliefs)."""
    vec = make_vec(1, "large", seed=5, max_cycles=24, comm_multihop=True)
    one_hop = vec.config.replace(comm_multihop=False)
    with pytest.raises(AssertionError):
        _replay_episodes("large", 24, 1, 1, LARGE, np.array([50.0, 50.0]), seed=5,
                         ref_cfg=one_hop, comm_multihop=True)


def test_no_reading_reaches_a_node_twice(monkeypatch):
    """Every reading a multi-hop exchange delivers is one its receiver does not hold."""
    calls = []
    real = vec_env.route_multihop

    def checked(held, failures, t, near, failed):
        adj, d = real(held, failures, t, near, failed)
        N = failed.shape[1]
        j = d.node - d.env * (N + 1)
        assert not bool(held[d.env, j, d.sender, d.step - 1].any())
        nj = d.notice_node - d.notice_env * (N + 1)
        assert not bool(held[d.notice_env, nj, d.notice_sender, d.notice_step - 1].any())
        keys = torch.cat([d.node * N * held.shape[-1] + d.sender * held.shape[-1] + d.step,
                          d.notice_node * N * held.shape[-1] + d.notice_sender * held.shape[-1]
                          + d.notice_step])
        assert keys.unique().numel() == keys.numel()
        calls.append(int(keys.numel()))
        return adj, d

    monkeypatch.setattr(vec_env, "route_multihop", checked)
    env = make_vec(3, "sparse-comms", seed=2, max_cycles=20, comm_multihop=True,
                   start_layout="arc")
    rng = np.random.default_rng(0)
    for _ in range(45):  # two episode ends
        env.step(torch.as_tensor(rng.uniform(-1, 1, (3, env.n_robots, 2))))
    assert len(calls) == 45 and sum(calls) > 0


def test_one_hop_is_unchanged_and_a_step_without_a_slot_is_refused():
    a = make_vec(2, "paper", seed=4, max_cycles=12)
    b = make_vec(2, "paper", seed=4, max_cycles=12, comm_multihop=False)
    rng = np.random.default_rng(1)
    for _ in range(12):
        act = torch.as_tensor(rng.uniform(-1, 1, (2, a.n_robots, 2)))
        a.step(act)
        b.step(act)
    assert torch.equal(a.P, b.P) and torch.equal(a.R, b.R)
    env = make_vec(1, "paper", seed=4, max_cycles=3, autoreset=False, comm_multihop=True)
    for _ in range(3):
        env.step(torch.zeros((1, env.n_robots, 2)))
    with pytest.raises(RuntimeError, match="max_cycles"):
        env.step(torch.zeros((1, env.n_robots, 2)))
