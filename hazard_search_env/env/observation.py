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
    "BELIEF_CHANNELS", "GLOBAL_SHAPE", "Channel", "ObservationLayout", "PixelGrid", "Spreader",
    "global_grid", "observation_high", "pixel_bounds", "spread_over_pixels",
    "write_belief_channels",
]

#: The observation channels computed from the robot's belief (the others, robots, outside
#: and state, do not depend on it).
BELIEF_CHANNELS = ("ego_targets", "ego_hazards", "global_targets", "global_hazards")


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


def observation_high(config: HazardSearchConfig) -> np.float32:
    """The upper bound of every observation (and state) entry: ``max_targets + n_robots + 1``
    (a pixel's expected count, or the robots in it, cannot exceed it)."""
    return np.float32(config.max_targets + config.n_robots + 1)


def global_grid(config: HazardSearchConfig) -> PixelGrid:
    """The :data:`GLOBAL_SHAPE` coarse pixels over the whole ``width x height`` world."""
    return PixelGrid((0.0, 0.0), (config.width / GLOBAL_SHAPE[0],
                                  config.height / GLOBAL_SHAPE[1]), GLOBAL_SHAPE)


def write_belief_channels(layout: ObservationLayout, out: np.ndarray, belief, ego: PixelGrid,
                          coarse: PixelGrid) -> None:
    """Write the :data:`BELIEF_CHANNELS` of a robot into the flat observation ``out``.

    ``belief`` is anything with ``pixel_maps(grid)`` and ``coarse_maps(grid)`` (an estimator, a
    :class:`~hazard_search_env.env.views.ReadOnlyBelief`); ``ego`` is
    ``layout.ego_grid(q)`` at the robot's position ``q`` (the caller's, which the env also
    uses for the ``ego_outside`` channel); ``coarse`` is :func:`global_grid` of the config.
    Unclipped: the caller clips the whole observation to ``[0, observation_high(config)]``.
    The env and a policy that recomputes these channels from a belief of its own
    (``agents.learned.shadow``) both call this, so they agree bit for bit.
    """
    tgt, haz = belief.pixel_maps(ego)
    out[layout["ego_targets"].slice] = tgt
    out[layout["ego_hazards"].slice] = haz
    gt, gh = belief.coarse_maps(coarse)
    out[layout["global_targets"].slice] = gt
    out[layout["global_hazards"].slice] = gh
