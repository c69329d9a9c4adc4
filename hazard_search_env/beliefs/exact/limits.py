"""The exact belief's size limits and memory estimate (its
:class:`~hazard_search_env.core.kinds.BeliefKind`).

The estimate counts (bytes; ``S_T = n_sets(m_T, max_targets)`` at the largest reachable leaf
count ``m_T``, ``S_H = n_sets(m_H, max_hazards)``, ``B`` beliefs = ``n_robots + 1``, or 1 under
``shared_belief``):

* ``target_sets`` / ``hazard_sets``: the canonical enumerations the beliefs use
  (:mod:`~hazard_search_env.core.sets`): ``(S, k)`` labels, their transposed columns, sizes, the
  sparse incidence (``~ 8 + 28 k`` bytes per set), the row maps of projections (at most
  ``sets.PROJECTIONS_MAX_BYTES`` each), for the ``min(B + 1, levels)`` largest leaf counts that
  beliefs can hold at once, plus the memo of enumerations (``sets.CACHE_MAX_BYTES``);
* ``distributions``: ``B`` target and hazard probability vectors, twice (an update's new
  vector);
* ``likelihood_memo``: the remembered batch likelihoods and rows (``ModelMemo``'s caps);
* ``step_temporaries``: a batch's log-sum tables (one row per detection, ``n_robots + 2``
  rows assumed), a split's remapped vectors and the reward's information terms;
* ``samples``: the sample lattices of every tree (eqs. 7-8) and the cell-average work arrays;
* ``rasters``: the observations, the egocentric overlaps and the coarse-map spreaders;
* ``batch_invariant_epochs`` (only with ``batch_invariant``): each belief's epoch prior,
  integer sums and dead flags (17 bytes per set) and a batch's per-reading log-likelihoods;
* ``episode_logs``: a full episode's measurement records, belief logs and key sets,
  outboxes, trajectories and histories (linear in ``n_robots * max_cycles``).
"""

from __future__ import annotations

from math import comb

from hazard_search_env.core.limits import COMMON, episode_log_bytes, lattice_count, reachable_leaves
from hazard_search_env.core.pixels import ego_pixels
from hazard_search_env.core.sets import CACHE_MAX_BYTES, PROJECTIONS_MAX_BYTES

__all__ = ["FIELD_LIMITS", "PART_FIELDS", "memory_estimate"]

#: Upper bounds of the size-like fields: the exact RFS enumerates its sets in full (eq. 24).
FIELD_LIMITS = {**COMMON, "max_targets": 6, "max_hazards": 4, "root_cells": 64,
                "hazard_cells": 64, "max_leaves": 96}

#: ``ModelMemo``'s default caps (``beliefs.exact.belief.ModelMemo``).
MEMO_LIKELIHOODS = 32
MEMO_ROWS = 4096

def _n_sets(m: int, k: int) -> int:
    return sum(comb(m, j) for j in range(min(k, m) + 1))


def _enumeration_bytes(m: int, k: int) -> int:
    s = _n_sets(m, k)
    # sets (S, k) intp, columns (k, S) intp, sizes (S,) intp, incidence data 8 + indices 4
    # per label, indptr; projections capped per enumeration
    return s * (8 + 16 * k + 12 * k) + 8 * (m + 1) + min(PROJECTIONS_MAX_BYTES, 8 * s * 32)


def memory_estimate(config) -> dict[str, int]:
    """Upper estimate in bytes of what an env of ``config`` allocates, by part (see the module
    notes), with ``"total"`` their sum."""
    c = config
    n = c.n_robots
    b = 1 if c.shared_belief else n + 1
    levels = reachable_leaves(c)
    m_t = levels[-1]
    hx, hy = c.hazard_cells
    m_h = hx * hy
    s_t = _n_sets(m_t, c.max_targets)
    s_h = _n_sets(m_h, c.max_hazards)
    alive = levels[-min(b + 1, len(levels)):]
    enum_t = sum(_enumeration_bytes(m, c.max_targets) for m in alive)
    memo_t = min(CACHE_MAX_BYTES, sum(_enumeration_bytes(m, c.max_targets) for m in levels))
    parts = {
        "target_sets": enum_t + memo_t,
        "hazard_sets": _enumeration_bytes(m_h, c.max_hazards),
        "distributions": 2 * 8 * b * (s_t + s_h),
        "likelihood_memo": 8 * MEMO_LIKELIHOODS * max(s_t, s_h) + 8 * MEMO_ROWS * (m_t + m_h),
        "step_temporaries": 8 * max(s_t, s_h) * (n + 2 + 8),
    }
    if c.batch_invariant:  # each belief's epoch (prior, int64 sums, dead flags) and a batch's
        # per-reading log-likelihoods (Alg. 1 can deliver every robot's last readings at once)
        parts["batch_invariant_epochs"] = 17 * b * (s_t + s_h) + 8 * max(s_t, s_h) * (2 * n + 2)
    sx, sy = c.root_cell_size
    p_t = m_t * lattice_count(sx, sy, c.sample_spacing)
    hsx, hsy = c.hazard_cell_size
    p_h = m_h * lattice_count(hsx, hsy, c.sample_spacing)
    # points (16 B) and the cell of each point (8 B) per tree; g and the mask per query row
    parts["samples"] = int(24 * ((b + 1) * p_t + p_h) + 16 * (n + 1) * max(p_t, p_h))
    ego = ego_pixels(c.sensor_radius)  # 1 m pixels over +-R
    obs = 4 * ego * ego + 2 * m_h + 4
    g = m_h  # the coarse maps use the hazard grid's pixels
    parts["rasters"] = int(4 * 2 * n * obs + 8 * 2 * ego * (m_t + m_h)
                           + 8 * g * (b * m_t + m_h) + 4 * n * 2 * m_h)
    parts["episode_logs"] = episode_log_bytes(n, c.max_cycles, b)
    parts["total"] = sum(parts.values())
    return parts



#: The config fields behind each part of :func:`memory_estimate` (for the over-budget message).
PART_FIELDS = {
    "target_sets": ("max_targets", "max_leaves", "root_cells", "min_leaf_size"),
    "hazard_sets": ("max_hazards", "hazard_cells"),
    "distributions": ("max_targets", "max_leaves", "max_hazards", "hazard_cells", "n_robots"),
    "likelihood_memo": ("max_targets", "max_leaves", "max_hazards", "hazard_cells"),
    "step_temporaries": ("max_targets", "max_leaves", "max_hazards", "hazard_cells",
                         "n_robots"),
    "batch_invariant_epochs": ("max_targets", "max_leaves", "max_hazards", "hazard_cells",
                               "n_robots"),
    "samples": ("sample_spacing", "width", "height", "max_leaves", "hazard_cells", "n_robots"),
    "rasters": ("sensor_radius", "hazard_cells", "max_leaves", "n_robots"),
    "episode_logs": ("max_cycles", "n_robots"),
}

#: What to do when over budget.
BUDGET_HINT = ("The exact belief's set counts grow as C(max_leaves, max_targets) and "
               "C(hazard_cells, max_hazards); the factored belief (belief=\"factored\") keeps "
               "one number per cell and fits large worlds.")
