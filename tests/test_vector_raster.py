"""The quiet update in rounds and the kept global rasters of the large grids (``large``)."""

from __future__ import annotations

import torch

from hazard_search_env.vector import make_vec
from hazard_search_env.vector.observe import spread_global
from hazard_search_env.vector.update import quiet_update, quiet_update_in_rounds

torch.set_num_threads(1)


def _deliveries(gen, n_nodes, m, K, w):
    node = torch.sort(torch.randint(0, n_nodes, (K,), generator=gen)).values
    # distinct cells per window, some off the grid, some with v = 0
    cells = torch.stack([torch.randperm(m, generator=gen)[:w] for _ in range(K)])
    cells[:, :3] = -1
    values = torch.rand((K, w), generator=gen, dtype=torch.float64) * 0.9
    values[:, 3] = 0.0
    return node, cells, values


def test_rounds_equal_the_log_sum_update_and_report_each_change_once():
    gen = torch.Generator().manual_seed(1)
    n_nodes, m, K, w = 7, 200, 30, 25
    belief = torch.rand((n_nodes, m), generator=gen, dtype=torch.float64)
    node, cells, values = _deliveries(gen, n_nodes, m, K, w)
    ref = belief.clone()
    quiet_update(ref, torch.zeros(n_nodes * m + 1, dtype=torch.float64), node, cells, values)
    got = belief.clone()
    total = torch.zeros(n_nodes * m, dtype=torch.float64)
    quiet_update_in_rounds(got, node, cells, values,
                           on_change=lambda f, d: total.index_add_(0, f, d))
    assert torch.allclose(got, ref, rtol=1e-13, atol=0.0)
    assert torch.allclose(total, (got - belief).reshape(-1), rtol=0.0, atol=1e-15)
    assert torch.equal(got == belief, ref == belief)  # untouched entries keep their bits


def _full(env, belief, grid):
    c, (gx, gy) = env.config, env.spec.global_shape
    x0 = torch.arange(gx, dtype=torch.float64) * (c.width / gx)
    y0 = torch.arange(gy, dtype=torch.float64) * (c.height / gy)
    return spread_global(grid, belief, x0, x0 + c.width / gx, y0, y0 + c.height / gy)


def test_kept_rasters_follow_the_beliefs_through_failures_and_resets():
    env = make_vec(2, "large", seed=3, metrics="never", max_cycles=25)
    assert all(r is not None for r in env._rasters)
    gen = torch.Generator().manual_seed(0)
    worst, events, failures = 0.0, 0, 0
    for _ in range(35):  # an auto-reset at step 25
        _, _, _, _, info = env.step(torch.rand((2, env.n_robots, 2), generator=gen) * 2 - 1)
        events = max(events, int(env.log_z.sum()))  # detections so far in the episodes
        failures += int(info["failed"].sum())
        for raster, belief, grid in zip(env._rasters, (env.P, env.R),
                                        (env.spec.target, env.spec.hazard), strict=True):
            worst = max(worst, float((raster.value - _full(env, belief, grid)).abs().max()))
    assert failures >= 1 and events >= 1, (failures, events)
    assert worst <= 1e-13


def test_paper_keeps_no_raster():
    env = make_vec(2, "paper", seed=3)
    assert env._rasters == (None, None)
