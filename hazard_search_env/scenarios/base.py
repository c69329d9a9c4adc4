"""The scenario contract and its registry.

A scenario is a class (MPE2 and VMAS scenarios are the model): a ``name``, a one-paragraph
``purpose`` (the question it tests), the config ``fields`` it sets (the rest keep their
defaults) and, optionally, a ``reset_options`` hook that draws the start and the truth of each
episode (robots, targets, hazards: the env's reset options).  Adding one is one file::

    from hazard_search_env.scenarios import Scenario, register

    @register
    class Corridor(Scenario):
        name = "corridor"
        purpose = "A 60 m x 10 m corridor: does the team spread along one axis?"
        fields = {"width": 60.0, "height": 10.0, "belief": "factored"}

        def reset_options(self, config, rng):
            return {"hazards": [[30.0, 5.0]]}  # one hazard in the middle, every episode

then ``parallel_env(scenario="corridor")`` (or ``scenario=Corridor()``).  The env calls the
hook at every reset with a child of its generator (``Generator.spawn``, which takes no draw
from the env's stream), only when a scenario overrides it; options given to ``reset`` win
over the hook's.  A config built with ``HazardSearchConfig.from_scenario`` carries the fields
only: hooks run when the env is given the scenario.

May import: ``core`` and itself.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np

__all__ = ["Scenario", "register", "get", "names", "scenario_fields"]


class Scenario:
    """A named preset: config fields and optional per-episode hooks (see the module notes)."""

    name: ClassVar[str] = ""
    purpose: ClassVar[str] = ""
    fields: ClassVar[Mapping[str, Any]] = MappingProxyType({})

    def config(self, **overrides: Any):
        """The scenario's config with ``overrides`` applied (validated; unknown keys raise)."""
        from hazard_search_env.core.config import HazardSearchConfig

        return HazardSearchConfig.from_dict({**self.fields, **overrides})

    def reset_options(self, config, rng: np.random.Generator) -> dict[str, Any]:
        """Reset options (``robots``, ``targets``, ``hazards``) drawn for one episode; the
        default draws nothing (the world samples its own truth and the config's start)."""
        return {}

    @property
    def has_reset_hook(self) -> bool:
        """Whether this scenario overrides :meth:`reset_options`."""
        return type(self).reset_options is not Scenario.reset_options

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"


_REGISTRY: dict[str, type[Scenario]] = {}


def register(cls: type[Scenario]) -> type[Scenario]:
    """Add a :class:`Scenario` subclass to the registry (a class decorator)."""
    if not (isinstance(cls, type) and issubclass(cls, Scenario)):
        raise TypeError(f"register takes a Scenario subclass, got {cls!r}")
    if not cls.name or not isinstance(cls.name, str):
        raise ValueError(f"{cls.__name__}.name must be a non-empty string")
    if cls.name in _REGISTRY and _REGISTRY[cls.name] is not cls:
        raise ValueError(f"scenario {cls.name!r} is registered already "
                         f"({_REGISTRY[cls.name].__qualname__})")
    cls.fields = MappingProxyType(dict(cls.fields))
    _REGISTRY[cls.name] = cls
    return cls


def names() -> tuple[str, ...]:
    """The registered scenarios, in registration order."""
    return tuple(_REGISTRY)


def get(scenario) -> Scenario:
    """A :class:`Scenario` instance from a name or an instance (``ValueError`` naming the
    registered scenarios, with the closest name)."""
    if isinstance(scenario, Scenario):
        return scenario
    cls = _REGISTRY.get(scenario) if isinstance(scenario, str) else None
    if cls is None:
        import difflib

        close = difflib.get_close_matches(str(scenario), list(_REGISTRY), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(f"scenario must be one of {sorted(_REGISTRY)}, got {scenario!r}{hint}")
    return cls()


def scenario_fields(name) -> dict[str, Any]:
    """A fresh dict of the fields of scenario ``name``."""
    return dict(get(name).fields)
