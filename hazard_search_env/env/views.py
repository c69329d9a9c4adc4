"""What one robot may know, as a read-only view: the only thing a belief-based policy receives.

A policy never gets the env.  ``env.view(agent)`` returns a :class:`RobotView`: the robot's own
belief (through :class:`ReadOnlyBelief`, which exposes the queries of the
:class:`~hazard_search_env.beliefs.protocol.Belief` protocol and none of its mutations), its own
position,
the ids and positions of the robots it knows of (within ``R_c``, with whom it exchanges
positions under Alg. 1), the step, and the config.  Ground truth (true targets and hazards, the
robots it cannot hear) is not in it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hazard_search_env.beliefs.approximations import renamed_method
from hazard_search_env.beliefs.protocol import Belief
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.core.pixels import PixelGrid
from hazard_search_env.core.world import Measurement

__all__ = ["ReadOnlyBelief", "RobotView"]


class ReadOnlyBelief:
    """The queries of a :class:`~hazard_search_env.beliefs.protocol.Belief`, without
    ``incorporate``.

    Every call goes to the wrapped belief, so the answers are the belief's own, bit for bit.
    """

    __slots__ = ("_belief",)

    def __init__(self, belief: Belief) -> None:
        self._belief = belief

    def __repr__(self) -> str:
        return f"ReadOnlyBelief({type(self._belief).__name__}, version={self.version})"

    @property
    def config(self) -> HazardSearchConfig:
        return self._belief.config

    @property
    def version(self) -> object:
        return self._belief.version

    @property
    def target_bounds(self) -> np.ndarray:
        return self._belief.target_bounds

    @property
    def target_centers(self) -> np.ndarray:
        return self._belief.target_centers

    @property
    def n_target_cells(self) -> int:
        return self._belief.n_target_cells

    @property
    def hazard_bounds(self) -> np.ndarray:
        return self._belief.hazard_bounds

    @property
    def log(self) -> Sequence[Measurement]:
        return tuple(self._belief.log)

    def target_occupancy(self) -> np.ndarray:
        return self._belief.target_occupancy()

    def hazard_occupancy(self) -> np.ndarray:
        return self._belief.hazard_occupancy()

    def expected_targets(self) -> float:
        return self._belief.expected_targets()

    def entropy(self) -> float:
        return self._belief.entropy()

    def map_positions(self) -> np.ndarray:
        return self._belief.map_positions()

    def coarse_maps(self, grid: PixelGrid) -> tuple[np.ndarray, np.ndarray]:
        return self._belief.coarse_maps(grid)

    def pixel_maps(self, grid: PixelGrid) -> tuple[np.ndarray, np.ndarray]:
        return self._belief.pixel_maps(grid)

    def mu(self, q) -> np.ndarray:
        return self._belief.mu(q)

    def alpha(self, q) -> np.ndarray:
        return self._belief.alpha(q)

    def mu_and_gradient(self, q) -> tuple[np.ndarray, np.ndarray]:
        return self._belief.mu_and_gradient(q)

    def alpha_and_gradient(self, q) -> tuple[np.ndarray, np.ndarray]:
        return self._belief.alpha_and_gradient(q)

    def information(self, q) -> float:
        return self._belief.information(q)

    def information_gradient(self, q, approximation: str | None = None, adjacency=None, *,
                             method=None) -> tuple[np.ndarray, float]:
        approximation = renamed_method(approximation, method, "information_gradient")
        return self._belief.information_gradient(q, approximation, adjacency)


@dataclass(frozen=True, eq=False)
class RobotView:
    """One robot's knowledge at one step (built by ``env.view(agent)``; arrays read-only).

    Attributes
    ----------
    agent : str
        The agent id.
    index : int
        Its index ``i`` (``robot_i``).
    position : numpy.ndarray
        Its own position ``(2,)`` in metres.
    belief : ReadOnlyBelief
        Its own belief (the team belief under ``shared_belief``).
    neighbors : tuple of str
        Ids of the other robots it knows of now (within ``R_c``), by index.
    neighbor_indices : numpy.ndarray
        Their indices ``(k,)``.
    neighbor_positions : numpy.ndarray
        Their positions ``(k, 2)`` (exchanged under Alg. 1).
    t : int
        Steps since reset.
    config : HazardSearchConfig
        The env's configuration.
    """

    agent: str
    index: int
    position: np.ndarray
    belief: ReadOnlyBelief
    neighbors: tuple[str, ...]
    neighbor_indices: np.ndarray
    neighbor_positions: np.ndarray
    t: int
    config: HazardSearchConfig

    @property
    def neighbor_offsets(self) -> np.ndarray:
        """Positions of the known robots relative to this one, ``(k, 2)``."""
        return self.neighbor_positions - self.position

    @property
    def team_positions(self) -> np.ndarray:
        """This robot then the robots it knows of, ``(1 + k, 2)`` (the rows of a clique)."""
        return np.vstack([self.position[None], self.neighbor_positions])
