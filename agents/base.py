"""The common policy interface.

A policy maps what each robot knows to its action; it never receives the env::

    policy.reset(seed)                          # at the start of each episode
    views = {a: env.view(a) for a in observations}
    actions = policy.act(views, observations)   # {agent: np.ndarray (2,) in [-1, 1]}

``views[a]`` is a read-only :class:`~hazard_search_env.env.views.RobotView`: robot ``a``'s own
belief (the queries of the :class:`~hazard_search_env.beliefs.protocol.Belief` protocol), its own
position, the ids and positions of the robots it knows of (within ``R_c``), the step and the
config.  Policies that need only observations (PPO, random motion) ignore ``views``.

For convenience ``act`` also accepts the env itself (or a wrapper of it) in place of the views:
:func:`views_for` converts it at the boundary, so the policy still sees only views.  Statistics
that need the ground truth are the evaluation harness's business (``baselines.common``).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import Protocol, runtime_checkable

import numpy as np

from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.env.views import RobotView

__all__ = ["OBS_FIELDS", "Policy", "check_trained_config", "config_of", "unwrap", "views_for"]

#: Config fields that change what an observation means (its size, scaling or geometry).  A PPO
#: policy evaluated on a config that differs from its training config in one of these is refused
#: (``ValueError``); a policy built to generalize names its own, shorter, tuple.
OBS_FIELDS = ("width", "height", "sensor_radius", "hazard_cells", "max_cycles", "comm_radius",
              "max_targets", "max_hazards")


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


def check_trained_config(name: str, views, size: int, expected: int,
                         trained: HazardSearchConfig | None, checked: set,
                         fields: tuple[str, ...] = OBS_FIELDS, strict: bool = True) -> None:
    """A learned policy's guard: raise if the observation ``size`` is not the ``expected`` one,
    and, once per env config (remembered in ``checked``), if it differs from the ``trained``
    config in one of ``fields`` (a ``ValueError`` naming the fields and both values; with
    ``strict=False`` a warning)."""
    if size != expected:
        raise ValueError(f"observation size {size} does not match the policy's {expected}; "
                         "evaluate on the config it was trained on (see its config.json)")
    config = config_of(views)
    if config is None or trained is None or config in checked:
        return
    diff = {f: (getattr(config, f), getattr(trained, f)) for f in fields
            if getattr(config, f) != getattr(trained, f)}
    if diff:
        text = ", ".join(f"{f}={env!r} (trained: {tr!r})" for f, (env, tr) in diff.items())
        msg = (f"{name}: env config differs from the training config in {sorted(diff)}: {text}; "
               "evaluate on the config it was trained on (see its config.json)")
        if strict:
            raise ValueError(msg)
        warnings.warn(msg, stacklevel=4)
    checked.add(config)
