"""The acceptance test of the batched simulator: it and the ParallelEnv (belief=factored)
replay the same episodes (same truth, actions and uniforms) to within 1e-9 in float64.

The ParallelEnv's sensing draws ``world.rng.random((2, n))`` are replaced by the batched env's
keyed uniforms of the same environment and step; everything else is the single env's code.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hazard_search_env.env.parallel import HazardSearchParallelEnv
from hazard_search_env.vector import make_vec

torch.set_num_threads(1)

TOL = 1e-9


class _Draws:
    """Stands in for the world's generator: ``random((2, n))`` returns the given uniforms."""

    def __init__(self) -> None:
        self.u = None

    def random(self, shape):
        assert self.u is not None and self.u.shape == tuple(shape)
        u, self.u = self.u, None
        return u


def twins(vec) -> tuple[list, list, list]:
    """One ParallelEnv per batched environment with the same config, robots, targets and
    hazards, its sensing draws replaced by a :class:`_Draws`: ``(envs, draws, first
    observations)``."""
    refs, draws, first = [], [], []
    for b in range(vec.num_envs):
        env = HazardSearchParallelEnv(vec.config)
        tm, hm = vec.target_mask[b].numpy(), vec.hazard_mask[b].numpy()
        o, _ = env.reset(seed=0, options={"robots": vec.q[b].numpy(),
                                          "targets": vec.targets[b].numpy()[tm],
                                          "hazards": vec.hazards[b].numpy()[hm]})
        d = _Draws()
        env.world.rng = d
        refs.append(env)
        draws.append(d)
        first.append(o)
    return refs, draws, first


def _actions(rng, q, goal, n_envs):
    d = goal - q
    a = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-9)
    return a + rng.normal(0.0, 0.6, a.shape)  # some beyond [-1, 1]: clipped by both


def _replay(scenario, steps, n_envs, options, goal, seed, perturb=None, **overrides):
    vec = make_vec(n_envs, scenario, seed=seed, max_cycles=steps, **overrides)
    obs, _ = vec.reset(seed=seed, options=options)
    cfg = vec.config
    N = cfg.n_robots
    refs, draws, first = twins(vec)
    for b, (env, o) in enumerate(zip(refs, first, strict=True)):
        for i, a in enumerate(env.agents):
            np.testing.assert_allclose(obs[b, i].numpy(), o[a], rtol=2e-7, atol=TOL)
    rng = np.random.default_rng(seed + 17)
    stats = {"failures": 0, "contacts": 0, "events": 0}
    worst = 0.0
    for step in range(1, steps + 1):
        act = _actions(rng, vec.q.numpy(), goal, n_envs)
        obs, rew, term, trunc, info = vec.step(torch.as_tensor(act))
        last = step == steps
        if last:
            assert bool(trunc.all())
            obs = info["final_observation"]
        for b, env in enumerate(refs):
            u = vec.last_uniforms[b].numpy().copy()
            if perturb == "draw" and step == steps // 2 and b == 0:
                u[0, 0] = 0.0  # robot 0 fails in the single env only
            draws[b].u = u
            o, r, _, tr, inf = env.step({a: act[b, i] for i, a in enumerate(env.agents)})
            assert tr[env.possible_agents[0]] == last
            stats["failures"] += int(sum(inf[a]["failed"] for a in env.possible_agents))
            stats["contacts"] += int(inf[env.possible_agents[0]]["comm_graph"].sum())
            stats["events"] += sum(m.z for m in env.last_readings)
            for i, a in enumerate(env.possible_agents):
                assert abs(float(rew[b, i]) - r[a]) <= TOL, (step, b, i)
                np.testing.assert_allclose(obs[b, i].numpy(), o[a], rtol=2e-7, atol=TOL,
                                           err_msg=f"obs step {step} env {b} robot {i}")
            if last:
                continue
            for i in range(N + 1):
                bel = env.beliefs[i] if i < N else env.base_belief
                dp = np.abs(vec.P[b, i].numpy() - bel.p).max()
                dr = np.abs(vec.R[b, i].numpy() - bel.r).max()
                worst = max(worst, dp, dr)
                assert dp <= TOL and dr <= TOL, (step, b, i, dp, dr)
            np.testing.assert_allclose(vec.q[b].numpy(), env.world.positions, rtol=0, atol=1e-12)
    return stats, worst


PAPER = {"targets": [[8.0, 8.0], [14.0, 5.0]], "hazards": [[6.0, 6.0]]}
LARGE = {"targets": [[55.0, 55.0], [45.0, 58.0], [60.0, 45.0], [20.0, 20.0]],
         "hazards": [[43.0, 42.0], [57.5, 58.0]]}


def test_replay_paper_factored():
    stats, worst = _replay("paper", 60, 2, PAPER, np.array([12.0, 12.0]), seed=11)
    assert stats["failures"] >= 1 and stats["contacts"] > 0 and stats["events"] > 0, stats


def test_replay_paper_drawn_truth():
    stats, _ = _replay("paper", 40, 3, None, np.array([15.0, 10.0]), seed=23)
    assert stats["contacts"] > 0


def test_replay_large():
    stats, _ = _replay("large", 45, 1, LARGE, np.array([50.0, 50.0]), seed=5)
    assert stats["failures"] >= 1 and stats["contacts"] > 0 and stats["events"] > 0, stats


def test_replay_can_fail_on_a_draw():
    """One changed uniform in one environment's middle step must break the replay."""
    with pytest.raises(AssertionError):
        _replay("paper", 30, 1, PAPER, np.array([12.0, 12.0]), seed=11, perturb="draw")


def test_replay_can_fail_on_the_event_batching(monkeypatch):
    """Projecting after every event instead of per group of 6 must break the replay."""
    from hazard_search_env.vector import update

    monkeypatch.setattr(update, "EVENT_GROUP", 1)
    with pytest.raises(AssertionError):
        _replay("paper", 60, 2, PAPER, np.array([12.0, 12.0]), seed=11)
