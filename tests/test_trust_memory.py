"""Long runs stay under their documented caps (slow: ``pytest -m slow``).

What grows in a long episode, and its cap (README, "Limits"): the memo of set enumerations
(``sets.CACHE_MAX_BYTES``, 256 MiB, shared by the process), the model memo (4,096 rows and 32
likelihoods), and what is linear in the steps taken: every belief's log and key set, the
outboxes' records, trajectories and histories (``limits.episode_log_bytes``, counted in the
config's ``memory_estimate`` for ``max_cycles`` steps).  The RSS curve is printed.
"""

import time

import numpy as np
import pytest

from hazard_search_env.core import limits, sets
from hazard_search_env.env.parallel import HazardSearchParallelEnv
from tests.test_soak import rss_mib


def _soak(steps: int, **fields):
    rss0 = rss_mib()
    env = HazardSearchParallelEnv(**fields, max_cycles=steps, metrics_every=100)
    env.reset(seed=11)
    rng = np.random.default_rng(11)
    heading = rng.uniform(-1, 1, (env.config.n_robots, 2))
    curve, t0 = {}, time.perf_counter()
    while env.agents:
        heading = np.clip(heading + rng.normal(0, 0.3, heading.shape), -1, 1)
        env.step({a: heading[i] for i, a in enumerate(env.agents)})
        if env.t % (steps // 10) == 0:
            curve[env.t] = round(rss_mib() - rss0, 1)
    est = env.config.memory_estimate()
    print(f"\n{fields or 'paper'}: {steps} steps in {time.perf_counter() - t0:.0f} s; RSS above "
          f"the interpreter (MiB) {curve}; estimate {est['total'] / 2**20:.0f} MiB, of which "
          f"episode logs {est['episode_logs'] / 2**20:.0f} MiB; set memo "
          f"{sum(e.nbytes for e in sets._CACHE.values()) / 2**20:.0f} MiB; log lengths "
          f"{[len(b.log) for b in env.beliefs[:2]]}")
    return env, curve, est


@pytest.mark.slow
def test_20000_step_paper_episode_stays_under_its_caps():
    steps = 20_000
    env, curve, est = _soak(steps)
    assert curve[steps] < est["total"] / 2**20
    assert sum(e.nbytes for e in sets._CACHE.values()) <= sets.CACHE_MAX_BYTES
    # past the memos' fill-up, growth is the linear part: at most its documented bytes
    n = env.config.n_robots
    per_step = limits.episode_log_bytes(n, 1, n + 1) / 2**20
    assert curve[steps] - curve[steps // 2] <= per_step * steps / 2 + 16


@pytest.mark.slow
def test_5000_step_large_episode_stays_under_its_caps():
    steps = 5000
    env, curve, est = _soak(steps, scenario="large")
    assert curve[steps] < est["total"] / 2**20
    n = env.config.n_robots
    per_step = limits.episode_log_bytes(n, 1, n + 1) / 2**20
    assert curve[steps] - curve[steps // 2] <= per_step * steps / 2 + 16
