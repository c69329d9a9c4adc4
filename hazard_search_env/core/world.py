"""Ground truth of the hazard world: targets, hazards, robots, and sampling of ``z`` and ``f``.

The world is continuous (point models ``g_s``, ``g_h`` of Sec. VI over the true positions); the
beliefs are discrete.  All randomness comes from the generator passed in (the env's, seeded by
``reset(seed=...)``).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from hazard_search_env.core._validation import as_float_array, real_array
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.core.control import displacement

__all__ = ["Measurement", "World", "new_readings", "start_positions"]


@dataclass(frozen=True, slots=True)
class Measurement:
    """One robot's reading at one step, the unit that Alg. 1 exchanges (slotted: a long
    episode holds one record per robot and step, shared by every belief's log).

    Attributes
    ----------
    key : (robot, incarnation, step)
        Unique identity; an estimator never incorporates a key twice.
    position : (x, y)
        Where the robot was when it measured (or failed).
    z : int
        Binary detection (0 for a failed robot, which gives no target information).
    f : int
        Failure status: 1 if the robot failed at this step (its position is then the failure site).
    """

    key: tuple[int, int, int]
    position: tuple[float, float]
    z: int
    f: int

    @property
    def robot(self) -> int:
        return self.key[0]

    @property
    def step(self) -> int:
        return self.key[2]


def new_readings(measurements, seen) -> tuple[list[Measurement], list[Measurement], np.ndarray,
                                               np.ndarray, np.ndarray]:
    """The readings of ``measurements`` whose keys are not in ``seen``, checked, touching
    nothing: a belief's ``incorporate`` checks all of them before it changes anything, so a
    refused batch leaves no key and no log entry behind (a corrected retry is applied).

    Returns ``(new, batch, q, z, f)``: the new readings in arrival order (the first of
    repeated keys), the same in key order, and their positions ``(n, 2)``, detections and
    failures ``(n,)`` bool in key order.  Raises ``ValueError`` naming the bad field.
    """
    new: list[Measurement] = []
    fresh: set = set()
    for m in measurements:
        key = m.key
        if key not in seen and key not in fresh:
            fresh.add(key)
            new.append(m)
    batch = sorted(new, key=lambda m: m.key)
    for name in ("z", "f"):
        bad = {getattr(m, name) for m in batch} - {0, 1}
        if bad:
            raise ValueError(f"measurement {name} must be 0 or 1, got {sorted(bad, key=repr)}")
    try:
        q = np.array([m.position for m in batch], dtype=np.float64) if batch else np.zeros((0, 2))
    except (TypeError, ValueError) as exc:
        raise ValueError("measurement position must be a finite point (x, y)") from exc
    if q.ndim != 2 or q.shape[1] != 2 or not np.all(np.isfinite(q)):
        raise ValueError("measurement position must be a finite point (x, y)")
    z = np.array([m.z for m in batch], dtype=bool)  # 0/1, checked above
    f = np.array([m.f for m in batch], dtype=bool)
    return new, batch, q, z, f


def _far_from_all(p: np.ndarray, points: np.ndarray, sep: float) -> bool:
    """``all(np.linalg.norm(p - a) >= sep for a in points)``, decided at once for the clear
    cases and one point at a time (the same arithmetic) within rounding of ``sep``."""
    dx = points[:, 0] - p[0]
    dy = points[:, 1] - p[1]
    d2 = dx * dx + dy * dy
    if d2.min() < (sep * (1 - 1e-9)) ** 2:
        return False
    if d2.min() >= (sep * (1 + 1e-9)) ** 2:
        return True
    return all(np.linalg.norm(p - a) >= sep for a in points)


def start_positions(config: HazardSearchConfig, n: int | None = None) -> np.ndarray:
    """Robots spread on a quarter arc of ``start_arc_radius`` around the base station, or one
    per cell of a ``k x k`` lattice over the world (``start_layout="lattice"``,
    ``k = ceil(sqrt(n))``, filled row by row from the lower left).

    Identical starts would give identical gradients, so the team starts spread; the arc opens
    towards the world's interior and is clipped to the world.
    """
    n = config.n_robots if n is None else n
    if config.start_layout == "lattice":
        k = max(1, int(np.ceil(np.sqrt(n) - 1e-9)))
        i = np.arange(n)
        return np.column_stack([(i % k + 0.5) * config.width / k,
                                (i // k + 0.5) * config.height / k])
    bx, by = config.base_station
    cx, cy = config.width / 2, config.height / 2
    heading = np.arctan2(cy - by, cx - bx)
    angles = heading + np.linspace(-np.pi / 4, np.pi / 4, n) if n > 1 else np.array([heading])
    r = config.start_arc_radius
    pos = np.column_stack([bx + r * np.cos(angles), by + r * np.sin(angles)])
    return clip_to_world(pos, config)


def clip_to_world(pos: np.ndarray, config: HazardSearchConfig) -> np.ndarray:
    """Clip positions ``(n, 2)`` to ``[0, W] x [0, H]``."""
    return np.clip(pos, [0.0, 0.0], [config.width, config.height])


class World:
    """The true state: targets, hazards, robot positions, incarnations and trajectories.

    Parameters
    ----------
    config : HazardSearchConfig
        Scenario parameters.
    rng : numpy.random.Generator
        The one source of randomness.
    targets, hazards, robots : array_like, optional
        Fix the true targets ``(T, 2)``, hazards ``(K, 2)`` or robot starts ``(n, 2)``;
        otherwise drawn as the config says.
    """

    def __init__(self, config: HazardSearchConfig, rng: np.random.Generator, targets=None,
                 hazards=None, robots=None) -> None:
        self.config = config
        self.rng = rng
        self.sensor = config.sensor_model
        self.failure = config.failure_model
        self.detection_model = config.detection  # eq. 3 over the true targets
        self.failure_likelihood = config.failure  # eq. 2 over the true hazards
        # given points are checked and copied: changing the caller's arrays later changes nothing
        fixed_t = None if targets is None else self._check_points("targets", targets,
                                                                   config.max_targets)
        fixed_h = None if hazards is None else self._check_points("hazards", hazards,
                                                                   config.max_hazards)
        fixed_r = None if robots is None else self._check_points("robots", robots,
                                                                  config.n_robots)
        if fixed_r is not None and len(fixed_r) != config.n_robots:
            raise ValueError(
                f"robots must hold n_robots={config.n_robots} positions, got {len(fixed_r)}"
            )
        self.targets = self._draw_targets() if fixed_t is None else fixed_t
        self.hazards = self._draw_hazards() if fixed_h is None else fixed_h
        self.positions = start_positions(config) if fixed_r is None else fixed_r
        self._warn_spacing(fixed_t, fixed_h)
        self.incarnation = np.zeros(config.n_robots, dtype=np.int64)
        self.failures = np.zeros(config.n_robots, dtype=np.int64)
        self.trajectories: list[list[tuple[float, float]]] = [
            [tuple(p)] for p in self.positions
        ]

    # ---- ground truth -------------------------------------------------------------------------
    def _check_points(self, name, pts, max_n):
        """``pts`` as a fresh ``(N, 2)`` float array inside the world with ``N <= max_n``."""
        try:
            arr = real_array(name, pts)  # a copy, always
        except ValueError as exc:
            raise ValueError(f"{name} must be an array of (x, y) points: {exc}") from None
        arr = np.zeros((0, 2)) if arr.size == 0 else as_float_array(name, arr, ndim=2, last=2)
        c = self.config
        if max_n is not None and len(arr) > max_n:
            cap = "n_robots" if name == "robots" else f"max_{name}"
            raise ValueError(f"{name} may hold at most {cap}={max_n} points, got {len(arr)}")
        if np.any(arr < 0) or np.any(arr[:, 0] > c.width) or np.any(arr[:, 1] > c.height):
            raise ValueError(f"{name} must lie in [0, {c.width}] x [0, {c.height}]")
        return arr

    def _warn_spacing(self, targets, hazards) -> None:
        """Given targets closer than the drawn ones' separation, or given hazards nearer the
        base than ``hazard_base_clearance``, are kept as given, with a warning (the filters
        cannot tell two targets in one cell apart; a hazard at the base destroys every new
        robot)."""
        c = self.config
        if targets is not None and len(targets) > 1:
            sep = max(c.target_min_separation, c.min_leaf_size)
            d = np.linalg.norm(targets[:, None] - targets[None], axis=-1)
            d = d[np.triu_indices(len(targets), 1)]
            if d.min() < sep:
                warnings.warn(f"given targets are {d.min():.3g} m apart, closer than "
                              f"max(target_min_separation, min_leaf_size)={sep:.3g} m "
                              "(duplicates included); kept as given", stacklevel=3)
        if hazards is not None and len(hazards):
            d = np.linalg.norm(hazards - np.asarray(c.base_station), axis=1)
            if d.min() < c.hazard_base_clearance:
                warnings.warn(f"a given hazard is {d.min():.3g} m from the base station, "
                              f"closer than hazard_base_clearance={c.hazard_base_clearance:.3g}"
                              " m; kept as given", stacklevel=3)

    def _draw_targets(self) -> np.ndarray:
        c = self.config
        n = self.rng.integers(1, c.max_targets + 1) if c.n_targets is None else c.n_targets
        sep = max(c.target_min_separation, c.min_leaf_size)
        return self._rejection_sample("targets", n, sep, None, 0.0,
                                      "max(target_min_separation, min_leaf_size)")

    def _draw_hazards(self) -> np.ndarray:
        c = self.config
        n = self.rng.integers(0, c.max_hazards + 1) if c.n_hazards is None else c.n_hazards
        return self._rejection_sample("hazards", n, c.hazard_radius,
                                      np.asarray(c.base_station), c.hazard_base_clearance,
                                      "hazard_radius, hazard_base_clearance")

    #: Uniform draws the rejection sampling takes at most per reset (then a ``ValueError``);
    #: each is checked against the accepted points at once, so the cap costs well under 1 s.
    MAX_PLACEMENT_DRAWS = 10_000

    def _rejection_sample(self, what, n, sep, base, clearance, fields) -> np.ndarray:
        """``n`` uniform points, each ``>= sep`` from those before and ``>= clearance`` from
        ``base`` (if given), in at most :attr:`MAX_PLACEMENT_DRAWS` draws."""
        c = self.config
        acc = np.empty((n, 2))
        k = 0
        for _ in range(self.MAX_PLACEMENT_DRAWS):
            if k == n:
                break
            p = self.rng.uniform([0.0, 0.0], [c.width, c.height])
            if base is not None and not np.linalg.norm(p - base) >= clearance:
                continue
            if k and not _far_from_all(p, acc[:k], sep):
                continue
            acc[k] = p
            k += 1
        if k < n:
            raise ValueError(f"could not place {n} true {what} with the given spacing ({fields})"
                             f" in {self.MAX_PLACEMENT_DRAWS} draws; lower the count or the "
                             "spacing")
        return acc.reshape(-1, 2)

    # ---- dynamics and sensing -----------------------------------------------------------------
    def move(self, actions: np.ndarray) -> None:
        """Move every robot by ``k a / max(1, |a|)`` (:func:`.control.displacement`), clipped
        to the world (``actions (n, 2)``)."""
        self.positions = clip_to_world(
            self.positions + displacement(actions, self.config.step_size), self.config
        )
        for traj, p in zip(self.trajectories, self.positions, strict=True):
            traj.append(tuple(p))

    def failure_probability(self, q=None) -> np.ndarray:
        """``1 - (1 - p_f) prod_h (1 - g_h(q_i, h))`` over the true hazards, ``(n,)`` (eq. 2
        on the truth, through the same :class:`.likelihood.BinaryModel` the filters use)."""
        q = self.positions if q is None else q
        return self.failure_likelihood.event_probability(q, self.hazards)

    def detection_probability(self, q=None) -> np.ndarray:
        """``1 - (1 - p_fp) prod_x (1 - g_s(q_i, x))`` over the true targets, ``(n,)`` (eq. 3
        on the truth)."""
        q = self.positions if q is None else q
        return self.detection_model.event_probability(q, self.targets)

    def sense(self) -> tuple[np.ndarray, np.ndarray]:
        """Sample failures ``f`` then detections ``z`` (0 for failed robots), both ``(n,) int``.

        Two uniform draws per robot are taken every step whatever happens, so the random stream
        does not depend on the outcomes (helps reproducibility across code changes).
        """
        u = self.rng.random((2, self.config.n_robots))
        f = (u[0] < self.failure_probability()).astype(np.int64)
        z = ((u[1] < self.detection_probability()) & (f == 0)).astype(np.int64)
        self.failures += f
        return f, z

    def readings(self, t: int, f: np.ndarray, z: np.ndarray) -> list[Measurement]:
        """Step ``t``'s readings as :class:`Measurement` records, one per robot, keyed
        ``(robot, incarnation, t)`` at the robots' current positions (where a failed robot
        failed)."""
        q = self.positions
        return [Measurement((i, int(self.incarnation[i]), t), (float(q[i, 0]), float(q[i, 1])),
                            int(z[i]), int(f[i])) for i in range(self.config.n_robots)]

    def replace(self, i: int) -> None:
        """Replace failed robot ``i`` by a new one at the base station (new incarnation)."""
        self.incarnation[i] += 1
        self.positions = self.positions.copy()
        self.positions[i] = self.config.base_station
        self.trajectories[i].append((np.nan, np.nan))  # break in the drawn path
        self.trajectories[i].append(tuple(self.positions[i]))
