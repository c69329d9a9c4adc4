"""The common policy interface.

A policy maps the env (the unwrapped :class:`~hazard_search_env.env.HazardSearchParallelEnv`,
for policies that read the beliefs) and the current observations to an action dict::

    policy.reset(seed)                       # at the start of each episode
    actions = policy.act(env, observations)  # {agent: np.ndarray (2,) in [-1, 1]}

Policies that need only observations ignore ``env``; belief-based policies (the reference
MI-gradient controller) read only what robot ``i`` may know: its own estimator
``env.estimators[i]``, its own position, and the positions of the robots within ``R_c``
(``env.known_robots(i)``).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["Policy", "unwrap"]


@runtime_checkable
class Policy(Protocol):
    """Maps ``(env, observations)`` to ``{agent: action}``; ``reset(seed)`` starts an episode."""

    name: str

    def reset(self, seed: int | None = None) -> None: ...

    def act(self, env, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]: ...


def unwrap(env):
    """The underlying parallel env of a (possibly wrapped) hazard-search env."""
    while hasattr(env, "env") and not hasattr(env, "estimators"):
        env = env.env
    return getattr(env, "unwrapped", env) if not hasattr(env, "estimators") else env
