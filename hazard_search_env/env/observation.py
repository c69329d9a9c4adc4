"""The observation layout: named channels at fixed offsets, and the belief rasters behind them.

A pixel of a belief raster holds the expected number of targets (hazards) in it: each leaf's
occupancy ``phi(j in X)`` (``psi(k in H)``) is spread uniformly over the leaf's area, so a pixel
gets ``sum_j phi(j in X) |leaf_j ∩ pixel| / |leaf_j|``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.core.pixels import (
    GLOBAL_SHAPE,
    PixelGrid,
    Spreader,
    ego_pixels,
    pixel_bounds,
    spread_over_pixels,
)

__all__ = [
    "GLOBAL_SHAPE", "Channel", "ObservationLayout", "PixelGrid", "Spreader", "spread_over_pixels",
    "pixel_bounds",
]


@dataclass(frozen=True)
class Channel:
    """One named block of the flat observation: ``obs[offset:offset + size].reshape(shape)``."""

    name: str
    offset: int
    shape: tuple[int, ...]
    description: str

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    @property
    def slice(self) -> slice:
        return slice(self.offset, self.offset + self.size)


class ObservationLayout(Mapping):
    """The documented layout of every agent's flat float32 observation.

    A read-only mapping from channel name to :class:`Channel`, in the order of the flat vector
    (``layout["ego_targets"].slice``, ``list(layout)``, ``layout.items()``, ``"state" in
    layout``); ``layout.channels`` is the same mapping as a read-only view.  Two layouts are
    equal when their resolution and channels are.

    Channels, in order (``P = ceil(2 R / 1 m)`` egocentric pixels per side over ``+-R``, ``R`` the
    sensor radius; ``G`` = :data:`GLOBAL_SHAPE` = 8 x 8 coarse global pixels over the world,
    whatever its size):

    ========================  ============  ====================================================
    name                      shape         content
    ========================  ============  ====================================================
    ``ego_targets``           (P, P)        expected number of targets per 1 m pixel, own belief
    ``ego_hazards``           (P, P)        expected number of hazards per pixel, own belief
    ``ego_outside``           (P, P)        1 where the pixel centre is outside the world
    ``ego_robots``            (P, P)        number of other robots known (within ``R_c``) there
    ``global_targets``        (Gx, Gy)      expected targets per coarse cell over the world
    ``global_hazards``        (Gx, Gy)      expected hazards per coarse cell over the world
    ``state``                 (4,)          ``x / W``, ``y / H``, ``t / max_cycles``,
                                            ``steps since replaced / max_cycles``
    ========================  ============  ====================================================

    Raster axes are ``[ix, iy]`` (x first), pixel ``[0, 0]`` at the lower-left.
    """

    def __init__(self, config: HazardSearchConfig, resolution: float = 1.0) -> None:
        self.resolution = float(resolution)
        self.ego_pixels = ego_pixels(config.sensor_radius, self.resolution)
        self.ego_extent = self.ego_pixels * self.resolution / 2.0
        self.global_shape = GLOBAL_SHAPE
        p = (self.ego_pixels, self.ego_pixels)
        specs = [
            ("ego_targets", p, "expected targets per pixel (own belief)"),
            ("ego_hazards", p, "expected hazards per pixel (own belief)"),
            ("ego_outside", p, "1 outside the world"),
            ("ego_robots", p, "other robots known within R_c"),
            ("global_targets", self.global_shape, "expected targets per coarse cell"),
            ("global_hazards", self.global_shape, "expected hazards per coarse cell"),
            ("state", (4,), "x/W, y/H, t/max_cycles, age/max_cycles"),
        ]
        channels: dict[str, Channel] = {}
        off = 0
        for name, shape, desc in specs:
            ch = Channel(name, off, tuple(shape), desc)
            channels[name] = ch
            off += ch.size
        self._channels = channels
        self.size = off

    @property
    def channels(self) -> Mapping[str, Channel]:
        """The channels by name, in order (a read-only view)."""
        return MappingProxyType(self._channels)

    def __getitem__(self, name: str) -> Channel:
        return self._channels[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._channels)

    def __len__(self) -> int:
        return len(self._channels)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ObservationLayout):
            return NotImplemented
        return (self.resolution, self.size, tuple(self._channels.values())) == (
            other.resolution, other.size, tuple(other._channels.values()))

    def __hash__(self) -> int:
        return hash((self.resolution, self.size, tuple(self._channels.values())))

    def __repr__(self) -> str:
        """The channels, one per line: name, slice of the flat vector, shape, content."""
        w = max(len(n) for n in self.channels)
        rows = [f"  {c.name:<{w}}  [{c.offset}:{c.offset + c.size})".ljust(w + 17)
                + f"{str(c.shape):<10}  {c.description}" for c in self.channels.values()]
        return (f"ObservationLayout(size={self.size}, {self.ego_pixels} x {self.ego_pixels} "
                f"ego pixels of {self.resolution:g} m, global {self.global_shape[0]} x "
                f"{self.global_shape[1]}):\n" + "\n".join(rows))

    def unpack(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """Split a flat observation (or a batch ``(..., size)``) into named arrays."""
        obs = np.asarray(obs)
        lead = obs.shape[:-1]
        return {n: obs[..., c.slice].reshape(lead + c.shape) for n, c in self.channels.items()}

    def ego_grid(self, q: np.ndarray) -> PixelGrid:
        """The egocentric pixel grid around ``q`` (``P x P`` pixels over ``q +- R``)."""
        lo = np.asarray(q, dtype=np.float64) - self.ego_extent
        return PixelGrid((float(lo[0]), float(lo[1])), (self.resolution, self.resolution),
                         (self.ego_pixels, self.ego_pixels))

    def ego_pixel_bounds(self, q: np.ndarray) -> np.ndarray:
        """``(P * P, 4)`` bounds of the egocentric pixels around ``q``, ``[ix, iy]`` order."""
        return self.ego_grid(q).bounds()
