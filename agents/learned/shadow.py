"""A learned policy's own factored belief, for a model trained on the factored belief and run
in an env of another belief (the default env's exact one): ``learned:DIR?inputs=factored``.

The learned policy's inputs are read off the robot's belief: the env's observation rasters
(``ego_targets``, ``ego_hazards``, ``global_targets``, ``global_hazards``) and the target leaves
of :mod:`agents.learned.features`.  Under the exact belief these have another distribution than
under the factored one (5 m root cells refined where mass concentrates, a uniform cardinality
prior, against a fixed 1.25 m grid and a product prior), so a model trained on the batched
simulator, which runs the factored belief only, meets inputs it has never seen.

A :class:`ShadowBeliefs` keeps, per robot, a factored belief (``FactoredBelief``) of the
readings the robot's own belief holds: every step it incorporates, as one batch, the entries
that the view's ``belief.log`` gained since the last step (the readings the robot took and
heard, exactly what its env belief incorporated, one batch per step as the factored env does).
Where the robot is a new one (its age, the last entry of the observation's ``state`` channel,
says it was born after the shadow's robot: it was replaced at the base station and started from
a copy of the base's belief) or the episode restarted, the shadow is rebuilt from the new log,
its readings grouped by the step they were taken at. (Logs cannot tell a replacement by
themselves: robots start at the base station, so a robot's log and the base's share their first
entries; a log whose entry at the followed length is not the one followed, another belief's,
also rebuilds it.) The policy then rewrites the belief-derived channels of the observation
from the shadow and computes its features from it: inputs from the distribution it was trained
on, built from nothing the robot does not know. The env's belief (and so every metric) is
untouched.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hazard_search_env.beliefs.factored.belief import FactoredBelief, RowMemo
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.env.observation import (
    BELIEF_CHANNELS,
    ObservationLayout,
    global_grid,
    observation_high,
    write_belief_channels,
)
from hazard_search_env.env.views import ReadOnlyBelief, RobotView

__all__ = ["ShadowBeliefs", "BELIEF_CHANNELS"]


class _Track:
    """One robot's shadow: the belief, the log length it has followed, the robot's birth step
    and the last step seen."""

    __slots__ = ("belief", "n", "birth", "t", "last_key")

    def __init__(self, belief: FactoredBelief, birth: int, t: int) -> None:
        self.belief = belief
        self.n = 0
        self.birth = birth
        self.t = t
        self.last_key = None


class ShadowBeliefs:
    """Per-agent factored beliefs mirroring the readings of each robot's env belief.

    Parameters
    ----------
    config : the env's config; the shadows use it with ``belief="factored"`` (the model's
        training belief; the factored grids follow from the config's own fields).
    """

    def __init__(self, config: HazardSearchConfig) -> None:
        self.env_config = config
        self.config = config.replace(belief="factored")
        self.layout = ObservationLayout(config)
        self.high = observation_high(config)
        self.grid = global_grid(config)
        #: the model rows of a reading, shared by the shadows (a reading recurs in every
        #: robot that hears it), as an env's beliefs share theirs
        self.memo = RowMemo()
        self._tracks: dict[str, _Track] = {}
        #: shadows rebuilt after a replacement (for reports and tests)
        self.rebuilds = 0

    def reset(self) -> None:
        """Forget every shadow (a new episode)."""
        self._tracks.clear()
        self.rebuilds = 0

    def belief(self, agent: str) -> FactoredBelief:
        """The shadow of ``agent`` (after :meth:`update`)."""
        return self._tracks[agent].belief

    def birth(self, view: RobotView, obs: np.ndarray) -> int:
        """The step ``view``'s robot was born at, from the observation's age channel."""
        age = float(np.asarray(obs).ravel()[self.layout["state"].slice][3])
        return int(view.t) - int(round(age * self.env_config.max_cycles))

    def update(self, view: RobotView, obs: np.ndarray) -> FactoredBelief:
        """Bring ``view.agent``'s shadow up to the readings of ``view.belief.log`` (``obs``:
        the robot's observation, whose age channel tells a replaced robot)."""
        log = view.belief.log
        tr = self._tracks.get(view.agent)
        birth = self.birth(view, obs)
        if (tr is None or birth != tr.birth or view.t < tr.t or len(log) < tr.n
                or (tr.n and log[tr.n - 1].key != tr.last_key)):  # another belief's log
            if tr is not None:
                self.rebuilds += 1
            tr = self._tracks[view.agent] = _Track(FactoredBelief(self.config, self.memo), birth,
                                                      view.t)
            # a fresh start (reset) or a copy of the base's belief (replacement): its readings
            # in the order they were taken, one batch per step
            by_step: dict[int, list] = {}
            for m in log:
                by_step.setdefault(int(m.key[2]), []).append(m)
            for step in sorted(by_step):
                tr.belief.incorporate(by_step[step])
        elif len(log) > tr.n:
            tr.belief.incorporate(list(log[tr.n:]))
        tr.n = len(log)
        tr.t = int(view.t)
        tr.last_key = log[-1].key if log else None
        return tr.belief

    def inputs(self, view: RobotView, obs: np.ndarray) -> tuple[RobotView, np.ndarray]:
        """``view`` with the shadow as its belief and ``obs`` with the belief channels
        recomputed from it (as the env computes them, clipped to the observation space)."""
        b = self.update(view, obs)
        lay = self.layout
        out = np.array(obs, dtype=np.float32, copy=True).ravel()
        write_belief_channels(lay, out, b, lay.ego_grid(np.asarray(view.position,
                                                                   dtype=np.float64)),
                              self.grid)
        np.clip(out, 0.0, self.high, out=out)
        shadow_view = dataclasses.replace(view, belief=ReadOnlyBelief(b), config=self.config)
        return shadow_view, out
