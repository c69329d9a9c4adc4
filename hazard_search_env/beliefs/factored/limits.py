"""The factored belief's size limits and memory estimate (its
:class:`~hazard_search_env.core.kinds.BeliefKind`): one number per cell, so counts and grids
are bounded by memory alone.

The estimate counts, for ``B`` beliefs (``n_robots + 1``, or 1 under ``shared_belief``; an
evaluation harness's team belief is one more, which the budget's margin covers): the occupancy
vectors (and an update's copy), the shared row memo, one step's windows, the rasters and a
full episode's logs.
"""

from __future__ import annotations

from hazard_search_env.core.grids import window_shape
from hazard_search_env.core.limits import COMMON, episode_log_bytes, lattice_count
from hazard_search_env.core.pixels import GLOBAL_SHAPE, ego_pixels

_GLOBAL = GLOBAL_SHAPE[0] * GLOBAL_SHAPE[1]

__all__ = ["FIELD_LIMITS", "PART_FIELDS", "memory_estimate"]

#: Upper bounds of the size-like fields.
FIELD_LIMITS = {**COMMON, "max_targets": 1000, "max_hazards": 1000, "root_cells": 64,
                "hazard_cells": 400, "max_leaves": 100_000, "target_grid": 1000}

#: ``RowMemo``'s default cap (``beliefs.factored.belief.RowMemo``).
MEMO_ROWS = 4096
#: What one memo entry holds besides its rows: its key (a tuple and a bytes object), an
#: ``OrderedDict`` slot, a ``(cells, values)`` tuple and two array views (measured 0.5-1 KiB).
MEMO_ENTRY_BYTES = 1024


def memory_estimate(config) -> dict[str, int]:
    """Upper estimate in bytes of what an env of ``config`` allocates under the factored
    belief, by part, with ``"total"`` their sum."""
    c = config
    n = c.n_robots
    b = 1 if c.shared_belief else n + 1
    m_t = c.target_grid_shape[0] * c.target_grid_shape[1]
    hx, hy = c.hazard_cells
    m_h = hx * hy
    cell_t = (c.width / c.target_grid_shape[0], c.height / c.target_grid_shape[1])
    s_t = lattice_count(*cell_t, c.sample_spacing)
    s_h = lattice_count(*c.hazard_cell_size, c.sample_spacing)
    wx, wy = window_shape(cell_t, c.sensor_radius)
    w_t = wx * wy
    wx, wy = window_shape(c.hazard_cell_size, c.hazard_radius)
    w_h = wx * wy
    rows = n + 2  # readings in one batch, as for the exact belief
    ego = ego_pixels(c.sensor_radius)
    obs = 4 * ego * ego + 2 * _GLOBAL + 4
    parts = {
        "distributions": 8 * 3 * b * (m_t + m_h),
        "row_memo": MEMO_ROWS * (16 * (w_t + w_h) + MEMO_ENTRY_BYTES),
        "step_temporaries": int(8 * rows * (w_t * s_t * 6 + w_h * s_h * 6) + 8 * 3 * (m_t + m_h)),
        "rasters": int(4 * 2 * n * obs + 8 * b * 2 * _GLOBAL),
        "episode_logs": episode_log_bytes(n, c.max_cycles, b),
    }
    parts["total"] = sum(parts.values())
    return parts


#: The config fields behind each part of :func:`memory_estimate` (for the over-budget message).
PART_FIELDS = {
    "distributions": ("min_leaf_size", "width", "height", "hazard_cells", "n_robots"),
    "row_memo": ("sensor_radius", "min_leaf_size", "hazard_radius", "hazard_cells"),
    "step_temporaries": ("sensor_radius", "min_leaf_size", "sample_spacing", "hazard_radius",
                         "n_robots"),
    "rasters": ("sensor_radius", "n_robots"),
    "episode_logs": ("max_cycles", "n_robots"),
}

#: What to do when over budget.
BUDGET_HINT = ("The factored belief's cost is linear in the target cells "
               "(width * height / min_leaf_size^2) and the robots.")
