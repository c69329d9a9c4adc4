"""Size limits of a configuration: upper bounds per field and the memory a whole env will need.

Both are the belief kind's (:mod:`~hazard_search_env.core.kinds`: each kind brings its
``field_limits`` and ``memory_estimate``, in its own folder's ``limits.py``); this module looks
them up and holds what the kinds share: the bounds of the fields that do not depend on the
belief, the smallest lengths, the lattice and log counts, and the over-budget message.

:class:`~hazard_search_env.core.config.HazardSearchConfig` checks both when it is built (before
anything is allocated) and refuses a config whose estimate exceeds ``memory_budget`` with a
``ValueError`` naming the largest parts, the fields behind them, the computed size and the
budget.
"""

from __future__ import annotations

import math

from hazard_search_env.core import kinds

__all__ = ["COMMON", "DEFAULT_MEMORY_BUDGET", "MIN_LENGTHS", "field_limits", "memory_estimate",
           "reachable_leaves", "format_bytes", "budget_error", "lattice_count",
           "episode_log_bytes"]

#: Default ``memory_budget`` of a config: 4 GiB.
DEFAULT_MEMORY_BUDGET = 4 * 2**30

#: Upper bounds of the fields that do not depend on the belief kind.
COMMON = {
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
               "min_leaf_size": 1e-3, "sensor_radius": 1e-3, "hazard_radius": 1e-3}


def field_limits(belief: str = "exact") -> dict[str, float]:
    """Upper bound (inclusive) of every size-like field for beliefs of kind ``belief``.

    Lengths are in metres; counts are integers.  The bounds keep every derived quantity finite
    (squares of lengths, lattice counts) and the exact belief's set counts computable; the
    memory budget decides the rest (:func:`memory_estimate`).
    """
    return dict(kinds.get(belief).field_limits)


def memory_estimate(config, belief: str | None = None) -> dict[str, int]:
    """Upper estimate in bytes of what an env of ``config`` allocates, by part (see the kind's
    ``limits`` module), with ``"total"`` their sum; ``belief`` defaults to ``config.belief``."""
    return kinds.get(config.belief if belief is None else belief).memory_estimate(config)


def reachable_leaves(config) -> list[int]:
    """Every target leaf count a quadtree can reach: the root grid plus 3 per split, up to the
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


def lattice_count(side_x: float, side_y: float, spacing: float) -> float:
    """Sample points of one ``side_x x side_y`` cell on a lattice no coarser than ``spacing``
    (the count of :func:`~hazard_search_env.core.models.lattice_samples`)."""
    return max(1.0, math.ceil(side_x / spacing - 1e-9)) * max(
        1.0, math.ceil(side_y / spacing - 1e-9))


def episode_log_bytes(n_robots: int, max_cycles: int, beliefs: int) -> int:
    """A full episode's measurement records, belief logs and key sets, outboxes, trajectories
    and histories: linear in ``n_robots * max_cycles``."""
    records = n_robots * max_cycles
    # per belief and record: a log entry and a key in the belief's key set (up to ~100 B each
    # after the set resizes)
    return int(records * (320 + 16 + beliefs * 200) + 8 * records * 6)


def format_bytes(n: float) -> str:
    """``n`` bytes in the largest binary unit below it (``"3.2 GiB"``)."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    return f"{n:.1f} PiB"  # pragma: no cover


def budget_error(config, parts: dict[str, int], budget: float) -> str:
    """The message of a config over its memory budget: the parts, their fields, what to do
    (the belief kind's fields and hint)."""
    kind = kinds.get(config.belief)
    big = sorted(((v, k) for k, v in parts.items() if k != "total"), reverse=True)[:3]
    detail = "; ".join(f"{k} {format_bytes(v)} ({', '.join(kind.part_fields.get(k, ()))})"
                       for v, k in big)
    return (f"config needs about {format_bytes(parts['total'])} ({parts['total']} bytes), over "
            f"memory_budget={format_bytes(budget)} ({int(budget)} bytes); largest parts: "
            f"{detail}. Lower the fields named with the largest parts, or raise memory_budget "
            f"if the machine has the memory. {kind.budget_hint}").rstrip()


def __getattr__(name: str):
    if name == "BELIEF_KINDS":  # the tuple the belief-kind registry replaced
        import warnings

        warnings.warn("limits.BELIEF_KINDS is deprecated: use hazard_search_env.core.kinds."
                      "names()", DeprecationWarning, stacklevel=2)
        return kinds.names()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
