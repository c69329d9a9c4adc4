"""The batched simulator's interface: seeds, shapes, auto-reset, refusals, float32."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hazard_search_env.vector import make_vec

torch.set_num_threads(1)


def _run(num_envs, steps, seed, scenario="paper", **kw):
    env = make_vec(num_envs, scenario, seed=seed, max_cycles=steps, **kw)
    gen = torch.Generator().manual_seed(4)
    out = []
    for _ in range(steps):
        a = torch.rand((1, env.n_robots, 2), generator=gen) * 2 - 1
        o, r, _, _, info = env.step(a.expand(num_envs, -1, -1))
        out.append((o[0].clone(), r[0].clone(), env.P[0].clone(), env.R[0].clone()))
    return out, info


def test_env_zero_of_a_batch_of_8_equals_a_batch_of_1_bit_for_bit():
    a, _ = _run(8, 25, seed=3)
    b, _ = _run(1, 25, seed=3)
    for x, y in zip(a, b, strict=True):
        for u, v in zip(x, y, strict=True):
            assert torch.equal(u, v)


def test_same_seed_same_batch_other_seed_other_batch():
    e1 = make_vec(4, seed=5)
    e2 = make_vec(4, seed=5)
    e3 = make_vec(4, seed=6)
    assert torch.equal(e1.targets, e2.targets) and not torch.equal(e1.targets, e3.targets)
    a = torch.zeros((4, 4, 2)) + 0.3
    assert torch.equal(e1.step(a)[0], e2.step(a)[0])


def test_shapes_and_auto_reset_keep_the_final_observation():
    env = make_vec(3, "paper", seed=1, max_cycles=4)
    obs, info = env.reset(seed=1)
    assert obs.shape == (3, 4, env.observation_layout.size) and obs.dtype == torch.float32
    for _k in range(4):
        obs, r, term, trunc, info = env.step(np.full((3, 4, 2), 0.7))
        assert r.shape == (3, 4) and term.shape == trunc.shape == (3,)
    assert bool(trunc.all()) and bool(info["_final_observation"].all())
    assert not torch.equal(info["final_observation"], obs)
    assert bool((env.t == 0).all()) and bool(info["metrics_mask"].all())
    assert torch.isfinite(info["ospa"]).all()
    # the fresh episode is a new one (episode counter in the key), not the same truth again
    assert bool((env.episode == 1).all())


def test_reset_at_resets_only_those():
    env = make_vec(3, "paper", seed=2)
    env.step(np.full((3, 4, 2), 0.5))
    before = env.P.clone()
    env.reset_at([1])
    assert env.t.tolist() == [1, 0, 1]
    assert torch.equal(env.P[0], before[0]) and not torch.equal(env.P[1], before[1])
    with pytest.raises(ValueError, match="indices"):
        env.reset_at([3])


def test_refusals_name_the_field():
    with pytest.raises(ValueError, match="belief must be 'factored'.*enumerates sets"):
        make_vec(2, "paper", belief="exact")
    for field, value in (("comm_drop_prob", 0.1), ("comm_delay", 1),
                         ("comm_radio_failure_prob", 0.1), ("batch_invariant", True),
                         ("shared_belief", True)):
        with pytest.raises(ValueError, match=field):
            make_vec(2, "paper", **{field: value})
    with pytest.raises(ValueError, match="num_envs"):
        make_vec(0)
    env = make_vec(2, seed=0)
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.full((2, 4, 2), np.nan))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((2, 3, 2)))
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)


def test_actions_are_clipped():
    a = make_vec(1, seed=8)
    b = make_vec(1, seed=8)
    a.step(np.full((1, 4, 2), 5.0))
    b.step(np.full((1, 4, 2), 1.0))
    assert torch.equal(a.q, b.q)


def test_float32_stays_close_to_float64():
    """The float32 option's error against float64 on one paper episode segment."""
    a, _ = _run(2, 30, seed=7)
    b, _ = _run(2, 30, seed=7, dtype=torch.float32)
    err_p = max(float((x[2] - y[2].double()).abs().max()) for x, y in zip(a, b, strict=True))
    err_r = max(float((x[1] - y[1].double()).abs().max()) for x, y in zip(a, b, strict=True))
    assert err_p < 1e-4 and err_r < 1e-4, (err_p, err_r)


def test_float32_senses_as_float64_does():
    """Positions, truth and the sensing comparisons are float64 in the float32 mode, and the
    event update's signed subset sums too: the same draws give the same readings, and the
    beliefs stay within float32 rounding (large: clustered events, failures)."""
    envs = {}
    for dt in (torch.float64, torch.float32):
        env = make_vec(2, "large", seed=7, max_cycles=31, dtype=dt, metrics="never")
        gen = torch.Generator().manual_seed(4)
        for _ in range(30):
            env.step(torch.rand((2, env.n_robots, 2), generator=gen, dtype=torch.float64) * 2 - 1)
        envs[dt] = env
    a, b = envs[torch.float64], envs[torch.float32]
    assert b.q.dtype == torch.float64 and b.P.dtype == torch.float32
    assert torch.equal(a.log_z, b.log_z) and torch.equal(a.log_f, b.log_f)
    assert torch.equal(a.log_q, b.log_q) and int(a.log_z.sum()) > 0
    assert float((a.P - b.P.double()).abs().max()) < 1e-5


@pytest.mark.parametrize("p_fp,p_f", [(0.01, 0.001), (0.001, 0.01), (0.1, 1e-4), (0.3, 0.2)])
def test_reward_rule_with_its_dropped_nodes_matches_the_reference(p_fp, p_f):
    """The batched reward (nodes dropped only where their terms are provably below 1e-13,
    Mellin-Barnes moments by powers) against :func:`factored.information.reading_information`
    on random windows, one environment of 6 robots as the single env's one call per step."""
    from hazard_search_env.beliefs.factored.information import reading_information as ref
    from hazard_search_env.vector.information import InformationRule, reading_information

    rng = np.random.default_rng(3)
    rule = InformationRule(p_fp, p_f, "cpu", torch.float64)
    for peak in (0.05, 0.6):
        n, M, K = 6, (90 if peak < 0.1 else 6), 9
        p = rng.uniform(0, 1, (n, M)) ** rng.uniform(0.2, 4, (n, 1))
        p[:, :5] = rng.choice([0.0, 1.0, 1e-14, 1 - 1e-14], (n, 5))
        mu = peak * rng.uniform(0, 1, (n, M)) * (rng.uniform(0, 1, (n, M)) < 0.8)
        r = rng.uniform(0, 1, (n, K)) ** 3
        al = 0.1 * rng.uniform(0, 1, (n, K))
        want = ref(np.where(mu > 0, p, 0.0), r, mu, al, p_fp=p_fp, p_f=p_f)
        got = reading_information(rule, *(torch.as_tensor(x)[None] for x in
                                          (np.where(mu > 0, p, 0.0), mu, r, al)))[0].numpy()
        assert want.max() > 1e-4
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-11)
