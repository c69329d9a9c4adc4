"""The belief protocol: everything the env, the renderer and the policies may ask of a belief.

A belief is one robot's (or the base station's, or the team's) knowledge of the targets and the
hazards.  The RL side talks to beliefs only through :class:`Belief`, so a second filter (a
factored, per-cell belief that scales to large worlds) can replace today's exact RFS filter
(:class:`~hazard_search_env.beliefs.exact.belief.ExactBelief`) without the env, the observations,
the
rewards, the infos, the rendering or any policy changing.

Conventions:

* Target cells and hazard cells are axis-aligned boxes ``[x0, y0, x1, y1]`` in world metres,
  in label order; their number may change after :meth:`Belief.incorporate` (grid adaptation).
* ``q`` is always an ``(n, 2)`` array of robot positions in metres.
* Every array a belief returns is either fresh or read-only; callers never modify it.
* :attr:`Belief.version` changes whenever the state does, so a cache keyed on it is never
  stale; two beliefs with equal versions (a copy and its original) hold equal states.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from hazard_search_env.core._stamps import new_stamp
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.core.pixels import PixelGrid
from hazard_search_env.core.world import Measurement

__all__ = ["Belief", "IncorporateResult", "new_stamp"]

@dataclass(frozen=True)
class IncorporateResult:
    """What one :meth:`Belief.incorporate` call did.

    ``entropy_before`` and ``entropy_measured`` are the target entropies (nats) before and
    after the Bayes update, both on the cells as they were before adaptation, so their difference
    is the information the measurements brought and excludes the entropy that refinement or
    merging creates or removes.  ``entropy_after`` is the entropy after adaptation.
    """

    n_new: int
    entropy_before: float
    entropy_measured: float
    entropy_after: float
    splits: int
    merges: int


@runtime_checkable
class Belief(Protocol):
    """A robot's belief about the targets and the hazards (see the module docstring).

    Filtering
        :meth:`incorporate` a batch of measurements (eqs. 9-11; each measurement key at most
        once, the result independent of the batch's order); :attr:`log` what was incorporated.
    Summaries
        :meth:`target_occupancy` and :meth:`hazard_occupancy` (eq. 14) on the cells
        :attr:`target_bounds` and :attr:`hazard_bounds`; :meth:`expected_targets`,
        :meth:`entropy`, the target-set estimate :meth:`map_positions`, and
        :meth:`coarse_maps` on a pixel grid.
    Models on its cells
        the cell-average rows ``mu`` (eq. 8) and ``alpha`` (eq. 7) with their gradients.
    Information
        :meth:`information` of one robot's reading (eqs. 6, 15) and the clique MI gradient of
        :meth:`information_gradient` (eqs. 16-22) for an approximation and an adjacency.
    State
        :meth:`copy` (and pickling), :attr:`version`.
    """

    config: HazardSearchConfig

    @property
    def version(self) -> object:
        """A hashable value that changes whenever the state does."""
        ...

    # ---- cells ----------------------------------------------------------------------------
    @property
    def cells_key(self) -> object:
        """A hashable key of the cells: beliefs with equal keys have identical target and
        hazard cells, hence identical model rows (the env asks one of them per step)."""
        ...

    @property
    def target_bounds(self) -> np.ndarray:
        """``(m_T, 4)`` target cells ``[x0, y0, x1, y1]`` in label order (read-only)."""
        ...

    @property
    def target_centers(self) -> np.ndarray:
        """``(m_T, 2)`` centres of the target cells."""
        ...

    @property
    def n_target_cells(self) -> int:
        """Number of target cells ``m_T``."""
        ...

    @property
    def hazard_bounds(self) -> np.ndarray:
        """``(m_H, 4)`` hazard cells in label order (read-only)."""
        ...

    # ---- filtering ---------------------------------------------------------------------------
    def incorporate(self, measurements: Iterable[Measurement], adapt: bool = True
                    ) -> IncorporateResult:
        """Apply every measurement not seen before as one batch (eq. 11), then adapt the cells."""
        ...

    @property
    def log(self) -> Sequence[Measurement]:
        """Every measurement incorporated, in arrival order (read-only)."""
        ...

    # ---- summaries -------------------------------------------------------------------------
    def target_occupancy(self) -> np.ndarray:
        """``P(j in X)`` for every target cell (eq. 14), read-only."""
        ...

    def hazard_occupancy(self) -> np.ndarray:
        """``P(k in H)`` for every hazard cell (eq. 14), read-only."""
        ...

    def expected_targets(self) -> float:
        """``E|X|``."""
        ...

    def entropy(self) -> float:
        """Entropy of the target belief in nats."""
        ...

    def map_positions(self) -> np.ndarray:
        """The target-set estimate as ``(|X|, 2)`` positions (read-only)."""
        ...

    def coarse_maps(self, grid: PixelGrid) -> tuple[np.ndarray, np.ndarray]:
        """Expected targets and hazards per pixel of ``grid``, each ``(nx * ny,)`` (cached per
        grid: for grids that stay, like the observation's global one)."""
        ...

    def pixel_maps(self, grid: PixelGrid) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`coarse_maps` of a passing grid (an egocentric one), not cached."""
        ...

    # ---- models on its cells (eqs. 7-8) ---------------------------------------------------
    def mu(self, q) -> np.ndarray:
        """``mu (n, m_T)``: detection probability of a robot at ``q_i`` given a target in j."""
        ...

    def alpha(self, q) -> np.ndarray:
        """``alpha (n, m_H)``: failure probability of a robot at ``q_i`` given a hazard in k."""
        ...

    def mu_and_gradient(self, q) -> tuple[np.ndarray, np.ndarray]:
        """``mu (n, m_T)`` and its gradient ``(n, m_T, 2)`` with respect to ``q_i``."""
        ...

    def alpha_and_gradient(self, q) -> tuple[np.ndarray, np.ndarray]:
        """``alpha (n, m_H)`` and its gradient ``(n, m_H, 2)``."""
        ...

    # ---- information (eqs. 6, 15-22) ------------------------------------------------------
    def information(self, q) -> float:
        """``I[X; z]`` of one robot's reading at ``q (2,)``, failure marginalized (eq. 6)."""
        ...

    def information_gradient(self, q, approximation: str, adjacency=None
                             ) -> tuple[np.ndarray, float]:
        """Robot 0's MI gradient ``(2,)`` under ``approximation`` (Sec. VI, the rules of
        :mod:`~hazard_search_env.beliefs.approximations`) for the robots at ``q (n, 2)`` (row 0
        the robot itself) with communication ``adjacency (n, n)``, and ``I[X; z_0]`` there."""
        ...

    # ---- state -----------------------------------------------------------------------------
    def copy(self) -> Belief:
        """An exact, independent copy (equal version until either changes)."""
        ...
