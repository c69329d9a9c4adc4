"""Your own policies, as ``package.module:ClassName`` specs.

From the repository root (``python -m`` puts the current directory on the path; for the
``hazard-search`` command add it with ``PYTHONPATH=.``)::

    python -m baselines.evaluate --policies examples.my_policies:Still,random --seeds 5

A policy class is built without arguments and has ``reset(seed)`` and
``act(views, observations) -> {agent: action}`` (the interface of :mod:`agents.base`): each
action a float32 array of shape ``(2,)`` in ``[-1, 1]`` (a velocity, scaled by the config's
``step_size``).  ``views[agent]`` is the robot's read-only view (its belief, position, the
robots it knows of); the policy never receives the env.
"""

from __future__ import annotations

import numpy as np


class Still:
    """Never moves: every robot stays where it starts (a floor for any search policy)."""

    name = "still"

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, views, observations):
        return {a: np.zeros(2, dtype=np.float32) for a in observations}


class AwayFromBase:
    """Each robot heads straight away from the base station at full speed, then stops at the
    world's edge: uses only the robot's own view (position and config)."""

    name = "away_from_base"

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, views, observations):
        out = {}
        for a in observations:
            v = views[a]
            d = np.asarray(v.position, float) - np.asarray(v.config.base_station, float)
            n = float(np.linalg.norm(d))
            out[a] = (d / n if n > 1e-9 else np.array([1.0, 1.0]) / np.sqrt(2)).astype(np.float32)
        return out
