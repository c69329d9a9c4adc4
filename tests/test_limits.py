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


# a small world of coarse cells (small windows: the memo's per-row overhead dominates) with
# every robot within R_c of every other (each belief logs and keys every reading)
CROWDED = dict(belief="factored", width=10.0, height=10.0, min_leaf_size=2.5,
               hazard_cells=(4, 4), max_targets=2, max_hazards=1, hazard_base_clearance=2.0,
               start_layout="lattice", n_robots=32, max_cycles=40)
# (the factored estimate once counted 16 B x window per row memo entry and 100 B per belief
# per record; an entry also holds its key, an OrderedDict slot, a tuple and two array views,
# and a belief's key set costs up to ~100 B per key after a resize: both are counted now)


def test_factored_row_memo_part_bounds_a_full_memo():
    from hazard_search_env.beliefs.factored.belief import MEMO_BATCH, FactoredBelief, RowMemo

    cfg = HazardSearchConfig(**CROWDED)
    b = FactoredBelief(cfg)
    b.target_rows(np.array([[1.0, 1.0]]))  # warm
    q = np.random.default_rng(0).uniform([0, 0], [cfg.width, cfg.height], (2048, 2))
    tracemalloc.start()
    try:
        memo = RowMemo()
        b._memo = memo
        c0 = tracemalloc.get_traced_memory()[0]
        for k in range(0, len(q), MEMO_BATCH):  # 2048 points, two grids: the memo is full
            b.target_rows(q[k:k + MEMO_BATCH])
            b.hazard_rows(q[k:k + MEMO_BATCH])
        held = tracemalloc.get_traced_memory()[0] - c0
    finally:
        tracemalloc.stop()
    assert len(memo._rows) == memo.max_rows == 4096
    assert held <= memory_estimate(cfg, "factored")["row_memo"]  # 3.4-3.8 MB measured


@pytest.mark.slow
def test_factored_estimate_bounds_a_crowded_small_world():
    _check(HazardSearchConfig(**CROWDED))  # 10.7 MB measured; ~15 s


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
