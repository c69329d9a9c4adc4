"""The factored belief's entry in the belief-kind registry (``belief="factored"``)."""

from __future__ import annotations

from hazard_search_env.beliefs.factored import limits
from hazard_search_env.core import kinds
from hazard_search_env.core.limits import MIN_LENGTHS


def _check_config(config, lim: dict) -> None:
    """The quadtree is not used: ``min_leaf_size`` is the target grid's side, at most the
    world's, with at most ``target_grid`` cells along each axis."""
    from hazard_search_env.core.config import check_range

    check_range("min_leaf_size", config.min_leaf_size, MIN_LENGTHS["min_leaf_size"],
                min(config.width, config.height))
    for axis, cells in zip("xy", config.target_grid_shape, strict=True):
        if cells > lim["target_grid"]:
            raise ValueError(
                f"min_leaf_size={config.min_leaf_size} gives {cells} target cells along "
                f"{axis}; at most {lim['target_grid']} are allowed (min_leaf_size >= "
                f"{max(config.width, config.height) / lim['target_grid']:g} here)")


KIND = kinds.register(kinds.BeliefKind(
    name="factored",
    summary="independent Bernoulli cells on regular grids, for large worlds",
    belief="hazard_search_env.beliefs.factored.belief:FactoredBelief",
    memo="hazard_search_env.beliefs.factored.belief:RowMemo",
    field_limits=limits.FIELD_LIMITS,
    memory_estimate=limits.memory_estimate,
    part_fields=limits.PART_FIELDS,
    budget_hint=limits.BUDGET_HINT,
    check_config=_check_config,
    team_information="hazard_search_env.beliefs.factored.belief:reading_informations",
))
