"""``SCENARIOS``: the registered scenarios' config fields by name, read-only (the mapping of
hazard-search 0.1, kept; the scenarios themselves are classes, ``scenarios/base.py``).

``hazard_search_v0.parallel_env(scenario="large", **overrides)``, ``gym.make(...,
scenario=)``, :meth:`HazardSearchConfig.from_scenario` and ``baselines.evaluate --scenario
NAME`` all start from one of these and apply the overrides on top; the config stays one
frozen, validated dataclass.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from types import MappingProxyType

from hazard_search_env.scenarios import base

__all__ = ["SCENARIOS", "scenario_fields"]

scenario_fields = base.scenario_fields


class _Fields(Mapping):
    """name -> the read-only fields of the registered scenario (live: new ones appear)."""

    def __getitem__(self, name: str) -> MappingProxyType:
        if name not in base.names():
            raise KeyError(name)
        return base.get(name).fields

    def __iter__(self) -> Iterator[str]:
        return iter(base.names())

    def __len__(self) -> int:
        return len(base.names())

    def __repr__(self) -> str:
        return f"SCENARIOS({dict(self)!r})"


#: The presets, read-only: name -> the config fields it sets (the rest keep their defaults).
SCENARIOS: Mapping = _Fields()
