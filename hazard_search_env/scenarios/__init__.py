"""Scenarios: named presets as classes in a registry (``base``): config fields, a purpose, and
optional per-episode hooks for the start and the truth.  One file each (``paper``, ``large``,
``dense_hazards``, ``many_targets``, ``sparse_comms``, ``huge``; ``docs/scenarios.md``);
``SCENARIOS`` maps the names to their fields.

May import: ``core`` and itself.
"""

from hazard_search_env.scenarios import paper  # noqa: F401, I001  (registers first)
from hazard_search_env.scenarios import large  # noqa: F401, I001
from hazard_search_env.scenarios import dense_hazards  # noqa: F401, I001
from hazard_search_env.scenarios import many_targets  # noqa: F401, I001
from hazard_search_env.scenarios import sparse_comms  # noqa: F401, I001
from hazard_search_env.scenarios import huge  # noqa: F401, I001
from hazard_search_env.scenarios.base import Scenario, get, names, register, scenario_fields
from hazard_search_env.scenarios.presets import SCENARIOS

__all__ = ["SCENARIOS", "Scenario", "get", "names", "register", "scenario_fields"]
