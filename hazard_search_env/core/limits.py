"""Size limits of a configuration: upper bounds per field and the memory a whole env will need.

Two functions, both keyed by the *belief kind* (``"exact"``, the
:class:`~.estimator.ExactBelief`, or ``"factored"``, the :class:`~.factored.FactoredBelief`,
whose costs are linear in cells), so each kind's bounds live in one place:

* :func:`field_limits` -- the upper bound of every size-like config field;
* :func:`memory_estimate` -- an upper estimate, in bytes, of what an env built from the config
  allocates: every belief at its caps plus one step's temporaries, the sample lattices, the
  observation rasters and the logs of a full episode.

:class:`~.config.HazardSearchConfig` checks both when it is built (before anything is
allocated) and refuses a config whose estimate exceeds ``memory_budget`` with a ``ValueError``
naming the largest parts, the fields behind them, the computed size and the budget.

The estimate counts (bytes; ``S_T = n_sets(m_T, max_targets)`` at the largest reachable leaf
count ``m_T``, ``S_H = n_sets(m_H, max_hazards)``, ``B`` beliefs = ``n_robots + 1``, or 1 under
``shared_belief``):

* ``target_sets`` / ``hazard_sets``: the canonical enumerations the beliefs use
  (:mod:`.sets`): ``(S, k)`` labels, their transposed columns, sizes, the sparse incidence
  (``~ 8 + 28 k`` bytes per set), the row maps of projections (at most 64 MiB each), for the
  ``min(B + 1, levels)`` largest leaf counts that beliefs can hold at once, plus the 256 MiB
  memo of enumerations;
* ``distributions``: ``B`` target and hazard probability vectors, twice (an update's new
  vector);
* ``likelihood_memo``: the 32 remembered batch likelihoods (``ModelMemo``);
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

import math
from math import comb

__all__ = ["BELIEF_KINDS", "DEFAULT_MEMORY_BUDGET", "field_limits", "memory_estimate",
           "reachable_leaves", "format_bytes"]

#: The belief kinds whose sizes are known here.
BELIEF_KINDS = ("exact", "factored")
#: Default ``memory_budget`` of a config: 4 GiB.
DEFAULT_MEMORY_BUDGET = 4 * 2**30

_MiB = 2**20
_ENUM_MEMO = 256 * _MiB  # sets._CACHE_MAX_BYTES
_PROJECTIONS = 64 * _MiB  # sets._PROJECTIONS_MAX_BYTES, per enumeration
_LIKELIHOODS = 32  # ModelMemo.max_likelihoods
_ROWS = 4096  # ModelMemo.max_rows


def field_limits(belief: str = "exact") -> dict[str, float]:
    """Upper bound (inclusive) of every size-like field for beliefs of kind ``belief``.

    Lengths are in metres; counts are integers.  The bounds keep every derived quantity finite
    (squares of lengths, lattice counts) and the exact belief's set counts computable; the
    memory budget decides the rest (:func:`memory_estimate`).
    """
    if belief not in BELIEF_KINDS:
        raise ValueError(f"belief must be one of {BELIEF_KINDS}, got {belief!r}")
    if belief == "factored":  # one number per cell: counts and grids are bounded by memory
        return {**_COMMON, "max_targets": 1000, "max_hazards": 1000, "root_cells": 64,
                "hazard_cells": 400, "max_leaves": 100_000, "target_grid": 1000}
    return {**_COMMON,
            # the exact RFS: sets enumerated in full (eq. 24)
            "max_targets": 6, "max_hazards": 4, "root_cells": 64, "hazard_cells": 64,
            "max_leaves": 96}


_COMMON = {
    # world and models (independent of the belief)
    "width": 1e4, "height": 1e4, "n_robots": 64,
    "target_min_separation": 1e4, "hazard_base_clearance": 1e4, "start_arc_radius": 1e4,
    "sensor_sigma": 1e4, "sensor_radius": 1e4, "hazard_sigma": 1e4, "hazard_radius": 1e4,
    "step_size": 1e4, "epsilon": 1e6, "comm_radius": 1e6,
    "max_cycles": 10_000_000, "metrics_every": 10_000_000, "comm_delay": 10_000_000,
    "memory_budget": float(2**50),
}


#: Smallest lengths that keep ``d^2 / sigma^2`` and the lattice counts finite.
MIN_LENGTHS = {"sensor_sigma": 1e-3, "hazard_sigma": 1e-3, "sample_spacing": 1e-3,
               "min_leaf_size": 1e-3}


def reachable_leaves(config) -> list[int]:
    """Every target leaf count a belief can reach: the root grid plus 3 per split, up to the
    ``max_leaves`` cap and the ``min_leaf_size`` depth."""
    nx, ny = config.root_cells
    n_root = nx * ny
    sx, sy = config.root_cell_size
    depth = 0
    while depth < 64 and min(sx, sy) / 2 ** (depth + 1) >= config.min_leaf_size - 1e-9:
        depth += 1
    full = n_root * 4**depth
    top = min(config.max_leaves, full)
    return list(range(n_root, top + 1, 3)) if top >= n_root else [n_root]


def _n_sets(m: int, k: int) -> int:
    return sum(comb(m, j) for j in range(min(k, m) + 1))


def _enumeration_bytes(m: int, k: int) -> int:
    s = _n_sets(m, k)
    # sets (S, k) intp, columns (k, S) intp, sizes (S,) intp, incidence data 8 + indices 4
    # per label, indptr; projections capped per enumeration
    return s * (8 + 16 * k + 12 * k) + 8 * (m + 1) + min(_PROJECTIONS, 8 * s * 32)


def _lattice(side_x: float, side_y: float, spacing: float) -> float:
    return max(1.0, math.ceil(side_x / spacing - 1e-9)) * max(
        1.0, math.ceil(side_y / spacing - 1e-9))


def memory_estimate(config, belief: str = "exact") -> dict[str, int]:
    """Upper estimate in bytes of what an env of ``config`` allocates, by part (see the module
    notes), with ``"total"`` their sum."""
    if belief not in BELIEF_KINDS:
        raise ValueError(f"belief must be one of {BELIEF_KINDS}, got {belief!r}")
    if belief == "factored":
        return _factored_estimate(config)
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
    memo_t = min(_ENUM_MEMO, sum(_enumeration_bytes(m, c.max_targets) for m in levels))
    parts = {
        "target_sets": enum_t + memo_t,
        "hazard_sets": _enumeration_bytes(m_h, c.max_hazards),
        "distributions": 2 * 8 * b * (s_t + s_h),
        "likelihood_memo": 8 * _LIKELIHOODS * max(s_t, s_h) + 8 * _ROWS * (m_t + m_h),
        "step_temporaries": 8 * max(s_t, s_h) * (n + 2 + 8),
    }
    if c.batch_invariant:  # each belief's epoch (prior, int64 sums, dead flags) and a batch's
        # per-reading log-likelihoods (Alg. 1 can deliver every robot's last readings at once)
        parts["batch_invariant_epochs"] = 17 * b * (s_t + s_h) + 8 * max(s_t, s_h) * (2 * n + 2)
    sx, sy = c.root_cell_size
    p_t = m_t * _lattice(sx, sy, c.sample_spacing)
    hsx, hsy = c.hazard_cell_size
    p_h = m_h * _lattice(hsx, hsy, c.sample_spacing)
    # points (16 B) and the cell of each point (8 B) per tree; g and the mask per query row
    parts["samples"] = int(24 * ((b + 1) * p_t + p_h) + 16 * (n + 1) * max(p_t, p_h))
    ego = math.ceil(2 * c.sensor_radius - 1e-9)  # 1 m pixels over +-R
    obs = 4 * ego * ego + 2 * m_h + 4
    g = m_h  # the coarse maps use the hazard grid's pixels
    parts["rasters"] = int(4 * 2 * n * obs + 8 * 2 * ego * (m_t + m_h)
                           + 8 * g * (b * m_t + m_h) + 4 * n * 2 * m_h)
    records = n * c.max_cycles
    parts["episode_logs"] = int(records * (320 + 16 + b * 100) + 8 * n * c.max_cycles * 6)
    parts["total"] = sum(parts.values())
    return parts


def _factored_estimate(config) -> dict[str, int]:
    """:func:`memory_estimate` of the factored belief: per belief two occupancy vectors (and an
    update's copy), the shared row memo, one step's windows, the rasters and the logs."""
    c = config
    n = c.n_robots
    b = (1 if c.shared_belief else n + 1) + 1  # + the harness's team belief
    m_t = c.target_grid_shape[0] * c.target_grid_shape[1]
    hx, hy = c.hazard_cells
    m_h = hx * hy
    sx = c.width / c.target_grid_shape[0]
    sy = c.height / c.target_grid_shape[1]
    s_t = _lattice(sx, sy, c.sample_spacing)
    s_h = _lattice(*c.hazard_cell_size, c.sample_spacing)
    w_t = (math.floor(2 * c.sensor_radius / sx) + 2) * (math.floor(2 * c.sensor_radius / sy) + 2)
    hsx, hsy = c.hazard_cell_size
    w_h = (math.floor(2 * c.hazard_radius / hsx) + 2) * (math.floor(2 * c.hazard_radius / hsy)
                                                        + 2)
    rows = n + 2  # readings in one batch, as for the exact belief
    ego = math.ceil(2 * c.sensor_radius - 1e-9)
    obs = 4 * ego * ego + 2 * 64 + 4
    parts = {
        "distributions": 8 * 3 * b * (m_t + m_h),
        "row_memo": _ROWS * 16 * (w_t + w_h),
        "step_temporaries": int(8 * rows * (w_t * s_t * 6 + w_h * s_h * 6) + 8 * 3 * (m_t + m_h)),
        "rasters": int(4 * 2 * n * obs + 8 * b * 2 * 64),
    }
    records = n * c.max_cycles
    parts["episode_logs"] = int(records * (320 + 16 + b * 100) + 8 * n * c.max_cycles * 6)
    parts["total"] = sum(parts.values())
    return parts


#: The config fields behind each part of :func:`memory_estimate` (for the error message).
PART_FIELDS = {
    "target_sets": ("max_targets", "max_leaves", "root_cells", "min_leaf_size"),
    "hazard_sets": ("max_hazards", "hazard_cells"),
    "distributions": ("max_targets", "max_leaves", "max_hazards", "hazard_cells", "n_robots"),
    "likelihood_memo": ("max_targets", "max_leaves", "max_hazards", "hazard_cells"),
    "step_temporaries": ("max_targets", "max_leaves", "max_hazards", "hazard_cells",
                         "n_robots"),
    "samples": ("sample_spacing", "width", "height", "max_leaves", "hazard_cells", "n_robots"),
    "rasters": ("sensor_radius", "hazard_cells", "max_leaves", "n_robots"),
    "episode_logs": ("max_cycles", "n_robots"),
    "row_memo": ("sensor_radius", "min_leaf_size", "hazard_radius", "hazard_cells"),
}


def format_bytes(n: float) -> str:
    """``n`` bytes in the largest binary unit below it (``"3.2 GiB"``)."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    return f"{n:.1f} PiB"  # pragma: no cover


def budget_error(config, parts: dict[str, int], budget: float) -> str:
    """The message of a config over its memory budget: the parts, their fields, what to do."""
    big = sorted(((v, k) for k, v in parts.items() if k != "total"), reverse=True)[:3]
    detail = "; ".join(f"{k} {format_bytes(v)} ({', '.join(PART_FIELDS[k])})" for v, k in big)
    return (f"config needs about {format_bytes(parts['total'])} ({parts['total']} bytes), over "
            f"memory_budget={format_bytes(budget)} ({int(budget)} bytes); largest parts: "
            f"{detail}. Lower the fields named with the largest parts (the exact belief's set "
            f"counts grow as C(max_leaves, max_targets) and C(hazard_cells, max_hazards)), or "
            f"raise memory_budget if the machine has the memory."
            + (" The factored belief (belief=\"factored\") keeps one number per cell and "
               "fits large worlds." if config.belief == "exact" else ""))
