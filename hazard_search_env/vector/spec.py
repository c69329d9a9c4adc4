"""The constants of a batched simulator: one validated config turned into grid shapes, windows
and model parameters (no state).

Everything here mirrors the single env's objects: the target grid is
``RegularGrid.with_side(W, H, min_leaf_size)``, the hazard grid ``hazard_cells``, each cell's
sample lattice the one of :func:`~hazard_search_env.models.lattice_samples` (eqs. 7-8), the
observation layout :class:`~hazard_search_env.observation.ObservationLayout`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.core.grids import RegularGrid
from hazard_search_env.env.observation import GLOBAL_SHAPE, ObservationLayout

__all__ = ["GridSpec", "VecSpec", "check_config"]


def check_config(config: HazardSearchConfig) -> None:
    """Refuse what the batched simulator does not implement, naming the field.

    Raises
    ------
    ValueError
        ``belief`` other than ``"factored"`` (the exact belief enumerates sets of cells, whose
        number and shape change with every split of the quadtree: that does not batch into
        fixed-shape tensors), communication faults, ``batch_invariant``, ``shared_belief``.
    """
    c = config
    if c.belief != "factored":
        raise ValueError(
            f"belief must be 'factored' for the batched simulator, got {c.belief!r}: the exact "
            "belief enumerates sets of cells on an adaptive quadtree, whose size and shape change "
            "per environment and step, which does not batch into fixed-shape tensors")
    for name in ("comm_drop_prob", "comm_radio_failure_prob"):
        if getattr(c, name) != 0.0:
            raise ValueError(f"{name} must be 0 in the batched simulator (communication faults "
                             f"are not implemented there), got {getattr(c, name)!r}")
    if c.comm_delay != 0:
        raise ValueError(f"comm_delay must be 0 in the batched simulator, got {c.comm_delay!r}")
    if c.batch_invariant:
        raise ValueError("batch_invariant must be False in the batched simulator (the exact "
                         "fixed-point sums are not implemented there)")
    if c.shared_belief:
        raise ValueError("shared_belief must be False in the batched simulator")


@dataclass(frozen=True)
class GridSpec:
    """A regular grid and the window a model of radius ``radius`` sees on it.

    Attributes
    ----------
    shape : (nx, ny)
    cell : (sx, sy) cell sides
    window : (wx, wy) the fixed block of :meth:`.RegularGrid.window`
    pattern : (S, 2) sample offsets inside a cell (eqs. 7-8)
    peak, sigma, radius : the truncated Gaussian ``g`` on this grid
    """

    shape: tuple[int, int]
    cell: tuple[float, float]
    window: tuple[int, int]
    pattern: np.ndarray
    peak: float
    sigma: float
    radius: float

    @property
    def n_cells(self) -> int:
        return self.shape[0] * self.shape[1]

    @property
    def n_window(self) -> int:
        return self.window[0] * self.window[1]

    @property
    def area(self) -> float:
        return self.cell[0] * self.cell[1]

    @classmethod
    def of(cls, grid: RegularGrid, model) -> GridSpec:
        wx, wy = grid._window_shape(model.radius)
        return cls(grid.shape, grid.cell_size, (wx, wy), np.array(grid.pattern),
                   float(model.peak), float(model.sigma), float(model.radius))


class VecSpec:
    """The fixed numbers of a batched simulator for ``config`` on ``device`` in ``dtype``."""

    def __init__(self, config: HazardSearchConfig, device: torch.device | str = "cpu",
                 dtype: torch.dtype = torch.float64) -> None:
        check_config(config)
        if dtype not in (torch.float64, torch.float32):
            raise ValueError(f"dtype must be torch.float64 or torch.float32, got {dtype}")
        c = config
        self.config = c
        self.device = torch.device(device)
        self.dtype = dtype
        self.cdtype = torch.complex128 if dtype == torch.float64 else torch.complex64
        self.n = c.n_robots
        tg = RegularGrid.with_side(c.width, c.height, c.min_leaf_size, c.sample_spacing)
        hg = RegularGrid(c.width, c.height, c.hazard_cells, c.sample_spacing)
        self.target = GridSpec.of(tg, c.sensor_model)
        self.hazard = GridSpec.of(hg, c.failure_model)
        self.layout = ObservationLayout(c)
        self.global_shape = GLOBAL_SHAPE
        self.obs_high = float(np.float32(c.max_targets + c.n_robots + 1))
        self.base = (float(c.base_station[0]), float(c.base_station[1]))
        self.max_targets = int(c.max_targets)
        self.max_hazards = int(c.max_hazards)
        self.max_cycles = int(c.max_cycles)
        self.target_sep = max(c.target_min_separation, c.min_leaf_size)

    def tensor(self, x, dtype: torch.dtype | None = None) -> torch.Tensor:
        """``x`` as a tensor of this spec's device (and ``dtype``, default the float type)."""
        return torch.as_tensor(x, dtype=self.dtype if dtype is None else dtype,
                               device=self.device)

    def ego_cells(self, grid: GridSpec) -> tuple[int, int]:
        """How many cells along x and y an egocentric raster of ``2 * ego_extent`` can touch."""
        span = 2.0 * self.layout.ego_extent
        return (min(grid.shape[0], math.ceil(span / grid.cell[0]) + 1),
                min(grid.shape[1], math.ceil(span / grid.cell[1]) + 1))
