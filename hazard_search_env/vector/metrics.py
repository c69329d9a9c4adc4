"""Episode-end metrics of the batched simulator: each robot's estimate (the factored belief's
local occupancy maxima, :meth:`.FactoredBelief.map_positions`) and its OSPA/GOSPA against the
truth (:func:`.metrics.ospa_and_gospa`, c = 10 m, p = 1).

The estimate's greedy separation and the optimal assignment are sequential, so they run on the
host, only for the environments that end (one transfer per episode end).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import torch

from hazard_search_env.beliefs.factored.belief import FactoredBelief
from hazard_search_env.core.grids import RegularGrid
from hazard_search_env.core.metrics import ospa_and_gospa

__all__ = ["map_positions", "episode_metrics"]


def map_positions(config, p: np.ndarray) -> np.ndarray:
    """The estimate ``(k, 2)`` of one target occupancy vector ``p (m_t,)`` (the single env's
    own code, :meth:`.FactoredBelief._peaks`)."""
    grid = _grid(config)
    fake = SimpleNamespace(config=config, target_grid=grid, _p=np.asarray(p, dtype=np.float64))
    return np.array(FactoredBelief._peaks(fake))


_GRIDS: dict = {}


def _grid(config) -> RegularGrid:
    key = (config.width, config.height, config.min_leaf_size)
    g = _GRIDS.get(key)
    if g is None:
        g = _GRIDS[key] = RegularGrid.with_side(config.width, config.height,
                                                config.min_leaf_size, config.sample_spacing)
    return g


def episode_metrics(config, P: torch.Tensor, targets: torch.Tensor, tmask: torch.Tensor
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """OSPA, GOSPA and the estimate's size for beliefs ``P (B, N, m_t)`` against the true
    targets ``(B, T, 2)`` with mask: three ``(B, N)`` arrays."""
    p = P.detach().to("cpu", torch.float64).numpy()
    tg = targets.detach().to("cpu", torch.float64).numpy()
    tm = tmask.detach().cpu().numpy()
    B, N, _ = p.shape
    ospa = np.zeros((B, N))
    gospa = np.zeros((B, N))
    n_est = np.zeros((B, N), dtype=np.int64)
    for b in range(B):
        truth = tg[b][tm[b]]
        for i in range(N):
            est = map_positions(config, p[b, i])
            ospa[b, i], gospa[b, i] = ospa_and_gospa(est, truth)
            n_est[b, i] = len(est)
    return ospa, gospa, n_est
