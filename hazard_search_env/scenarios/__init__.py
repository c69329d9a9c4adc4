"""Scenarios: named presets of the config (``SCENARIOS``), each a class in the registry.

May import: ``core`` and itself.
"""

from hazard_search_env.scenarios.presets import SCENARIOS

__all__ = ["SCENARIOS"]
