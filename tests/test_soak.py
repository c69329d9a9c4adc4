"""A long episode stays bounded (slow; run with ``pytest -m slow tests/test_soak.py``)."""

import time

import numpy as np
import pytest

from hazard_search_env.env.parallel import HazardSearchParallelEnv


def rss_mib() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    pytest.skip("no /proc/self/status")


@pytest.mark.slow
def test_5000_steps_memory_and_outboxes_stay_bounded():
    steps = 5000
    rss0 = rss_mib()  # the interpreter and its imports
    env = HazardSearchParallelEnv(max_cycles=steps, metrics_every=50)
    env.reset(seed=11)
    est = env.config.memory_estimate()["total"] / 2**20
    rng = np.random.default_rng(11)
    heading = rng.uniform(-1, 1, (env.config.n_robots, 2))
    rss, outbox, t0 = {}, [], time.perf_counter()
    while env.agents:
        heading = np.clip(heading + rng.normal(0, 0.3, heading.shape), -1, 1)
        env.step({a: heading[i] for i, a in enumerate(env.agents)})
        outbox.append(sum(len(log) for log in env.comms.own_logs))
        if env.t in (1, 1000, 2500, steps):
            rss[env.t] = rss_mib()
    seconds = time.perf_counter() - t0
    print(f"\nsoak: {steps} steps in {seconds:.0f} s; RSS MiB before the env {rss0:.0f}, "
          f"then {rss}; estimate {est:.0f} MiB; outbox max {max(outbox)}, last {outbox[-1]}; "
          f"failures {env.world.failures.sum()}")
    assert rss[steps] - rss0 < est  # the config's upper estimate holds over a long episode
    assert rss[steps] - rss[2500] < rss[2500] - rss[1]  # levels off
    # an outbox keeps only what some node has not got yet: far below every reading taken
    assert max(outbox) < 0.1 * env.config.n_robots * steps
    c = env.comms
    for r, steps_r in enumerate(c._steps):
        others = np.delete(c.delivered[r], r)
        assert all(s > others.min() for s in steps_r)
