"""``core/limits.memory_estimate`` for the factored belief is an upper bound of what building
and running an env (with the harness's team belief) allocates, measured with ``tracemalloc``
(numpy reports its buffers to it)."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.core.limits import memory_estimate
from hazard_search_env.env.parallel import HazardSearchParallelEnv

CONFIGS = {
    "default": dict(belief="factored", max_cycles=20),
    "shared": dict(belief="factored", max_cycles=20, shared_belief=True),
    "lattice9": dict(belief="factored", width=40.0, height=40.0, n_robots=9, max_cycles=15,
                     start_layout="lattice"),
    "fine": dict(belief="factored", min_leaf_size=0.5, sample_spacing=0.25, max_cycles=15),
}


def _measured_peak(cfg: HazardSearchConfig, seed: int = 0) -> int:
    """Peak traced bytes over building, resetting and running a whole episode of random
    actions, with a team belief fed every reading (as ``baselines.common.run_episode``)."""
    warm = HazardSearchParallelEnv(cfg.replace(n_robots=1, max_cycles=2))  # lazy imports
    warm.reset(seed=seed)
    warm.step({a: np.zeros(2) for a in warm.agents})
    del warm
    rng = np.random.default_rng(seed)
    tracemalloc.start()
    try:
        env = HazardSearchParallelEnv(cfg)
        env.reset(seed=seed)
        team = env.new_belief()
        while env.agents:
            env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
            team.incorporate(env.last_readings)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def _check(cfg: HazardSearchConfig) -> None:
    est = memory_estimate(cfg, "factored")
    assert est == cfg.memory_estimate()
    assert est["total"] == sum(v for k, v in est.items() if k != "total")
    peak = _measured_peak(cfg)
    assert peak <= est["total"], (peak, est)
    assert est["total"] <= 16 * peak, (peak, est)  # an upper bound, not a vacuous one


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_factored_estimate_bounds_the_measured_allocation(name):
    _check(HazardSearchConfig(**CONFIGS[name]))


def test_factored_estimate_bounds_a_short_large_episode():
    _check(HazardSearchConfig.from_scenario("large", max_cycles=12))


@pytest.mark.slow
def test_factored_estimate_bounds_a_full_large_episode():
    _check(HazardSearchConfig.from_scenario("large"))  # 300 steps, about 90 s under tracing


def test_factored_estimate_grows_with_what_it_counts():
    base = HazardSearchConfig(belief="factored")
    e0 = memory_estimate(base, "factored")
    assert memory_estimate(base.replace(n_robots=8), "factored")["total"] > e0["total"]
    assert memory_estimate(base.replace(max_cycles=400), "factored")["episode_logs"] > \
        e0["episode_logs"]
    finer = memory_estimate(base.replace(min_leaf_size=0.5), "factored")
    assert finer["distributions"] > e0["distributions"]
    with pytest.raises(ValueError, match="belief must be one of"):
        memory_estimate(base, "gaussian")
