"""The exact belief's entry in the belief-kind registry (``belief="exact"``)."""

from __future__ import annotations

from hazard_search_env.beliefs.exact import limits
from hazard_search_env.core import kinds
from hazard_search_env.core.limits import MIN_LENGTHS


def _check_config(config, lim: dict) -> None:
    """The quadtree's leaves are at least ``min_leaf_size`` and at most a root cell."""
    from hazard_search_env.core.config import check_range

    check_range("min_leaf_size", config.min_leaf_size, MIN_LENGTHS["min_leaf_size"],
                min(config.root_cell_size))


KIND = kinds.register(kinds.BeliefKind(
    name="exact",
    summary="the paper's RFS filters on an adaptive quadtree (eqs. 9-14, Alg. 3/4)",
    belief="hazard_search_env.beliefs.exact.belief:ExactBelief",
    memo="hazard_search_env.beliefs.exact.belief:ModelMemo",
    field_limits=limits.FIELD_LIMITS,
    memory_estimate=limits.memory_estimate,
    part_fields=limits.PART_FIELDS,
    budget_hint=limits.BUDGET_HINT,
    check_config=_check_config,
    prefetch_rows=True,
    batch_invariant=True,
))
