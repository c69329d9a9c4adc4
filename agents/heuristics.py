"""Heuristic baselines: uniform random motion and a lawnmower (boustrophedon) sweep."""

from __future__ import annotations

import numpy as np

from .base import views_for

__all__ = ["RandomPolicy", "LawnmowerPolicy"]


class RandomPolicy:
    """Uniform random actions in ``[-1, 1]^2``, from a generator seeded by ``reset(seed)``."""

    name = "random"

    def __init__(self) -> None:
        self.rng = np.random.default_rng()

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def act(self, views, observations):
        return {a: self.rng.uniform(-1.0, 1.0, 2).astype(np.float32) for a in sorted(observations)}


class LawnmowerPolicy:
    """A boustrophedon sweep of the world split into one vertical strip per robot.

    Robot ``i`` sweeps strip ``[i W / n, (i + 1) W / n]`` in lanes ``lane_spacing`` apart
    (default: the sensor's ``sigma * 2``, where detection is still likely), up and down, and
    starts over when done.  A replaced robot heads from the base to the waypoint it was going to.
    Motion is full speed towards the current waypoint.
    """

    name = "lawnmower"

    def __init__(self, lane_spacing: float | None = None) -> None:
        self.lane_spacing = lane_spacing
        self._routes: list[np.ndarray] | None = None
        self._next: list[int] = []

    def reset(self, seed: int | None = None) -> None:
        self._routes = None

    def _build(self, cfg) -> None:
        n = cfg.n_robots
        spacing = self.lane_spacing or 2.0 * cfg.sensor_sigma
        self._routes = []
        for i in range(n):
            x0, x1 = i * cfg.width / n, (i + 1) * cfg.width / n
            n_lanes = max(1, int(np.ceil((x1 - x0) / spacing)))
            xs = x0 + (np.arange(n_lanes) + 0.5) * (x1 - x0) / n_lanes
            lo, hi = min(spacing / 2, cfg.height / 2), max(cfg.height - spacing / 2, cfg.height / 2)
            pts = []
            for k, x in enumerate(xs):
                ys = (lo, hi) if k % 2 == 0 else (hi, lo)
                pts += [(x, ys[0]), (x, ys[1])]
            self._routes.append(np.array(pts))
        self._next = [0] * n

    def act(self, views, observations):
        views = views_for(views, observations)
        out = {}
        for agent in observations:
            v = views[agent]
            if self._routes is None:
                self._build(v.config)
            i = v.index
            q = v.position
            route = self._routes[i]
            while np.linalg.norm(route[self._next[i]] - q) < 0.5 * v.config.step_size:
                self._next[i] = (self._next[i] + 1) % len(route)
            d = route[self._next[i]] - q
            out[agent] = (d / max(np.linalg.norm(d), 1e-12)).astype(np.float32)
        return out
