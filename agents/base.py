"""The common policy interface.

A policy maps what each robot knows to its action; it never receives the env::

    policy.reset(seed)                          # at the start of each episode
    views = {a: env.view(a) for a in observations}
    actions = policy.act(views, observations)   # {agent: np.ndarray (2,) in [-1, 1]}

``views[a]`` is a read-only :class:`~hazard_search_env.views.RobotView`: robot ``a``'s own
belief (the queries of the :class:`~hazard_search_env.belief.Belief` protocol), its own
position, the ids and positions of the robots it knows of (within ``R_c``), the step and the
config.  Policies that need only observations (PPO, random motion) ignore ``views``.

For convenience ``act`` also accepts the env itself (or a wrapper of it) in place of the views:
:func:`views_for` converts it at the boundary, so the policy still sees only views.  Statistics
that need the ground truth are the evaluation harness's business (``baselines.common``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol, runtime_checkable

import numpy as np

from hazard_search_env.config import HazardSearchConfig
from hazard_search_env.views import RobotView

__all__ = ["Policy", "config_of", "unwrap", "views_for"]


@runtime_checkable
class Policy(Protocol):
    """Maps ``(views, observations)`` to ``{agent: action}``; ``reset(seed)`` starts an episode."""

    name: str

    def reset(self, seed: int | None = None) -> None: ...

    def act(self, views: Mapping[str, RobotView], observations: dict[str, np.ndarray]
            ) -> dict[str, np.ndarray]: ...


def unwrap(env):
    """The underlying parallel env of a (possibly wrapped) hazard-search env."""
    while hasattr(env, "env") and not hasattr(env, "view"):
        env = env.env
    return getattr(env, "unwrapped", env) if not hasattr(env, "view") else env


def views_for(source, observations) -> dict[str, RobotView]:
    """The views of the agents in ``observations``: ``source`` itself when it is a mapping of
    views, else built from ``source`` as an env (``env.view(agent)``)."""
    if isinstance(source, Mapping):
        return source
    if source is None:
        raise ValueError("this policy needs the robots' views: act(views, observations)")
    env = unwrap(source)
    return {a: env.view(a) for a in observations}


def config_of(source) -> HazardSearchConfig | None:
    """The env config behind ``source`` (a mapping of views or an env), or ``None``."""
    if isinstance(source, Mapping):
        return next(iter(source.values())).config if source else None
    if source is None:
        return None
    return getattr(unwrap(source), "config", None)
