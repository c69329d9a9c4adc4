"""The learned policy's own factored belief (agents/learned/shadow.py): it follows a robot's
factored env belief bit for bit, is rebuilt when the robot is replaced, and is what a model
trained on the factored belief reads its inputs from in the exact env."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from test_learned import _policy  # noqa: E402

from agents.learned import LearnedPolicy  # noqa: E402
from agents.learned.net import DeepSetPolicyNet  # noqa: E402
from agents.learned.shadow import BELIEF_CHANNELS, ShadowBeliefs  # noqa: E402
from baselines.common import check_policy_spec, make_policy  # noqa: E402
from hazard_search_env.core.config import HazardSearchConfig  # noqa: E402
from hazard_search_env.env.parallel import HazardSearchParallelEnv  # noqa: E402

torch.set_num_threads(1)


def _net(config: HazardSearchConfig, seed: int = 0) -> DeepSetPolicyNet:
    return _policy(config, seed).net  # test_learned's small random model


def _follow(seed: int, steps: int = 200):
    """Lawnmower episode of the factored paper env; per step and agent the largest difference
    between the shadow's maps and the env belief's, split at the agent's first rebuild."""
    env = HazardSearchParallelEnv(belief="factored")
    obs, _ = env.reset(seed=seed)
    sh = ShadowBeliefs(env.config)
    pol = make_policy("lawnmower")
    pol.reset(seed)
    before, after, obs_diff = 0.0, 0.0, 0.0
    rebuilt: set[str] = set()
    for _ in range(steps):
        seen = int(env.world.failures.sum())  # replacements the shadows have met so far
        views = {a: env.view(a) for a in obs}
        for a in obs:
            was = sh.rebuilds
            b = sh.update(views[a], obs[a])
            d = max(np.abs(b.target_occupancy() - views[a].belief.target_occupancy()).max(),
                    np.abs(b.hazard_occupancy() - views[a].belief.hazard_occupancy()).max())
            if sh.rebuilds == was and a not in rebuilt:
                before = max(before, d)
                _, o = sh.inputs(views[a], obs[a])
                obs_diff = max(obs_diff, float(np.abs(o - obs[a]).max()))
            else:
                rebuilt.add(a)
                after = max(after, d)
        obs, *_ = env.step(pol.act(views, obs))
        if not obs:
            break
    return before, after, obs_diff, sh.rebuilds, seen


@pytest.mark.parametrize("seed", [1])
def test_the_shadow_follows_the_env_belief_and_is_rebuilt_on_replacement(seed):
    before, after, obs_diff, rebuilds, failures = _follow(seed)
    assert failures > 0 and rebuilds == failures  # every replacement's shadow was rebuilt
    assert before == 0.0  # the same batches in the same order: bit for bit
    assert obs_diff == 0.0  # and the recomputed observation is the env's
    # a replacement's shadow regroups the base's readings by step (the base's batches are
    # not in the log): close, not equal
    assert 0.0 <= after < 0.1


def test_a_factored_model_reads_its_inputs_from_shadows_in_the_exact_env():
    cfg = HazardSearchConfig(belief="factored")
    own = LearnedPolicy(_net(cfg), config=cfg, inputs="factored")
    raw = LearnedPolicy(_net(cfg), config=cfg)
    exact = HazardSearchParallelEnv()
    obs, _ = exact.reset(seed=2)
    for _ in range(12):
        views = {a: exact.view(a) for a in obs}
        obs, *_ = exact.step(raw.act(views, obs))
    views = {a: exact.view(a) for a in obs}
    a = exact.agents[0]
    assert own.shadow_for(exact.config) is not None and raw.shadow_for(exact.config) is None
    s_auto, _ = own.inputs(views, obs, [a])
    s_raw, _ = raw.inputs(views, obs, [a])
    assert not np.array_equal(s_auto[0], s_raw[0])  # the exact belief's maps were replaced
    # the non-belief channels (robots, outside, state) are the env's
    sh = own.shadow_for(exact.config)
    _, o = sh.inputs(views[a], obs[a])
    lay = sh.layout
    for name in lay:
        if name not in BELIEF_CHANNELS:
            np.testing.assert_array_equal(o[lay[name].slice], obs[a][lay[name].slice])
    # in the factored env the model reads the env's belief: no shadow
    fact = HazardSearchParallelEnv(belief="factored")
    assert own.shadow_for(fact.config) is None
    # reset forgets the episode's shadows
    own.act(views, obs)
    assert sh._tracks
    own.reset(0)
    assert not sh._tracks


def test_the_inputs_option_of_the_spec():
    check_policy_spec("learned:models/rl_paper?inputs=factored")
    pol = make_policy("learned:models/rl_paper?inputs=factored")
    assert pol.inputs_from == "factored" and pol.name.endswith("?inputs=factored")
    assert make_policy("learned:models/rl_paper").inputs_from == "env"
    with pytest.raises(ValueError, match="inputs=env or"):
        check_policy_spec("learned:models/rl_paper?inputs=shadow")
    with pytest.raises(ValueError, match="inputs must be one of"):
        LearnedPolicy(_net(HazardSearchConfig()), inputs="nope")
