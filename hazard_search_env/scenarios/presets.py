"""Named scenario presets: dicts of config fields (``SCENARIOS``).

``hazard_search_v0.parallel_env(scenario="large", **overrides)``, ``gym.make(..., scenario=)``,
:meth:`HazardSearchConfig.from_scenario` and ``baselines.evaluate --scenario NAME`` all start
from one of these and apply the overrides on top; the config stays one frozen, validated
dataclass.

``"paper"``
    The paper's Sec. VI world (the config's defaults): 20 m x 20 m, 4 robots, 1-4 targets,
    0-2 hazards, the exact RFS filters on an adaptive quadtree.
``"large"``
    100 m x 100 m, 32 robots, 20 targets, 6 hazards, the factored belief on a 80 x 80 target
    grid (1.25 m cells) and a 40 x 40 hazard grid (2.5 m, the paper's hazard cell), the base
    station in the middle, the robots starting on a 6 x 6 lattice (16.7 m apart: farther than
    two sensor footprints, so the team starts as 32 cliques of one), 300 steps (the team sweeps
    about 190 m^2 per step with 12 m footprints at 0.5 m per step: about three passes).
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

__all__ = ["SCENARIOS", "scenario_fields"]

SCENARIOS: MappingProxyType = MappingProxyType({
    "paper": MappingProxyType({}),
    "large": MappingProxyType({
        "width": 100.0, "height": 100.0, "n_robots": 32, "base_station": (50.0, 50.0),
        "n_targets": 20, "max_targets": 40, "n_hazards": 6, "max_hazards": 12,
        "hazard_base_clearance": 10.0, "belief": "factored", "min_leaf_size": 1.25,
        "hazard_cells": (40, 40), "start_layout": "lattice", "max_cycles": 300,
    }),
})
"""The presets, read-only: name -> the config fields it sets (the rest keep their defaults)."""


def scenario_fields(name: str) -> dict[str, Any]:
    """A fresh dict of the fields of preset ``name`` (``ValueError`` naming the presets)."""
    if name not in SCENARIOS:
        raise ValueError(f"scenario must be one of {sorted(SCENARIOS)}, got {name!r}")
    return dict(SCENARIOS[name])
