"""The bridge: environment ``b``'s bridged views against the ParallelEnv
replaying the same episode (the replay test's machinery): the same belief logs (keys, order,
readings), the same reference-policy actions, and the learned policy's features computed from
the batched state equal to those from the views."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from agents.learned.batched import learned_features, neighbour_features
from hazard_search_env.vector import make_vec
from hazard_search_env.vector.bridge import beliefs, node_log, views
from tests.test_vector_replay import LARGE, PAPER, _actions, twins

torch.set_num_threads(1)


def _episode(scenario, steps, n_envs, options, goal, seed):
    """Yields ``(step, vec, vec_obs, refs, ref_obs)`` after every step of both envs."""
    vec = make_vec(n_envs, scenario, seed=seed, max_cycles=steps + 1)
    vec.reset(seed=seed, options=options)
    refs, draws, _ = twins(vec)
    rng = np.random.default_rng(seed + 17)
    for step in range(1, steps + 1):
        act = _actions(rng, vec.q.numpy(), goal, n_envs)
        obs, *_ = vec.step(torch.as_tensor(act))
        ref_obs = []
        for b, env in enumerate(refs):
            draws[b].u = vec.last_uniforms[b].numpy().copy()
            o, *_ = env.step({a: act[b, i] for i, a in enumerate(env.agents)})
            ref_obs.append(o)
        yield step, vec, obs, refs, ref_obs


def _same_log(got, want):
    assert [m.key for m in got] == [m.key for m in want]
    assert [(m.z, m.f) for m in got] == [(m.z, m.f) for m in want]
    if want:
        np.testing.assert_allclose([m.position for m in got], [m.position for m in want],
                                   rtol=0, atol=1e-12)


@pytest.mark.parametrize("scenario,steps,n_envs,options,goal,seed", [
    ("paper", 60, 2, PAPER, (12.0, 12.0), 11),
    ("large", 30, 1, LARGE, (50.0, 50.0), 5),
])
def test_bridged_logs_and_beliefs_equal_the_parallel_envs(scenario, steps, n_envs, options,
                                                         goal, seed):
    seen = {"failures": 0, "entries": 0}
    for _step, vec, _obs, refs, _ in _episode(scenario, steps, n_envs, options,
                                              np.array(goal), seed):
        for b, env in enumerate(refs):
            bels = beliefs(vec, b)
            for j in range(vec.n_robots + 1):
                ref = env.estimators[j] if j < vec.n_robots else env.base_belief
                _same_log(bels[j].log, list(ref.log))
                assert bels[j].keys == ref.keys
                np.testing.assert_allclose(bels[j].p, ref.p, rtol=0, atol=1e-9)
                np.testing.assert_allclose(bels[j].r, ref.r, rtol=0, atol=1e-9)
                seen["entries"] += len(ref.log)
            seen["failures"] += int(env._failed.sum())
    assert seen["failures"] >= 1 and seen["entries"] > 0, seen


def test_reference_policy_labels_bridged_states_as_on_the_parallel_env():
    from agents.mi_gradient import MIGradientPolicy

    on_ref, on_vec = MIGradientPolicy(), MIGradientPolicy()
    n = 0
    for step, vec, obs, refs, ref_obs in _episode("paper", 40, 2, PAPER, np.array([12.0, 12.0]),
                                                  11):
        if step % 4:
            continue
        for b, env in enumerate(refs):
            want = on_ref.act({a: env.view(a) for a in env.agents}, ref_obs[b])
            got = on_vec.act(views(vec, b),
                             {a: obs[b, i].numpy() for i, a in enumerate(env.agents)})
            for a in env.agents:
                np.testing.assert_allclose(got[a], want[a], rtol=0, atol=1e-9,
                                           err_msg=f"step {step} env {b} {a}")
                n += 1
    assert n >= 40


def test_learned_features_from_the_batched_state_equal_those_from_the_views():
    from agents.learned.features import FeatureExtractor

    fx = FeatureExtractor()
    checked = 0
    for step, vec, obs, refs, ref_obs in _episode("paper", 30, 2, PAPER, np.array([12.0, 12.0]),
                                                  23):
        if step % 3:
            continue
        feats = learned_features(vec, obs)
        rows, known = neighbour_features(vec)
        for b, env in enumerate(refs):
            bridged = views(vec, b)
            for i, a in enumerate(env.agents):
                want_self, want_nb = fx(env.view(a), ref_obs[b][a])
                got_b, _ = fx(bridged[a], obs[b, i].numpy())
                mine = feats[b, i].numpy()
                # the extractor returns float32: within its rounding of the float64 values
                np.testing.assert_allclose(mine, want_self.astype(np.float64), rtol=2e-7,
                                           atol=1e-9, err_msg=f"step {step} env {b} {a}")
                np.testing.assert_allclose(mine, got_b.astype(np.float64), rtol=2e-7, atol=1e-9)
                assert np.array_equal(mine.astype(np.float32)[:obs.shape[-1]],
                                      want_self[:obs.shape[-1]])
                np.testing.assert_allclose(rows[b, i][known[b, i]].numpy(), want_nb,
                                           rtol=2e-7, atol=1e-9)
                checked += 1
    assert checked >= 40


def test_node_log_is_empty_at_reset():
    vec = make_vec(2, "paper", seed=3)
    assert node_log(vec, 1, 0) == [] and node_log(vec, 0, vec.n_robots) == []


def test_incremental_node_logs_equal_rebuilt_ones_across_failures_and_resets():
    vec = make_vec(2, "paper", seed=11, max_cycles=61)
    rng = np.random.default_rng(3)
    failures = 0
    for episode_seed in (11, 12):
        vec.reset(seed=episode_seed, options=PAPER)
        for _ in range(60):
            act = _actions(rng, vec.q.numpy(), np.array([12.0, 12.0]), 2)
            vec.step(torch.as_tensor(act))
            for b in range(2):
                for node in range(vec.n_robots + 1):
                    got = node_log(vec, b, node)  # from the env's cache where the log grew
                    kept = vec.__dict__.pop("_bridge_logs")
                    _same_log(got, node_log(vec, b, node))  # rebuilt from scratch
                    vec._bridge_logs = kept
        failures += int(vec.failures.sum())
    assert failures >= 1
