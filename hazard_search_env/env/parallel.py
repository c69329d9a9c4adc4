"""The PettingZoo ``ParallelEnv`` adapter over the hazard world, the filters and Alg. 1."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from hazard_search_env import scenarios
from hazard_search_env.beliefs.protocol import Belief, IncorporateResult
from hazard_search_env.core import kinds
from hazard_search_env.core._validation import real_array
from hazard_search_env.core.comms import Communication, disk_adjacency, disk_neighbors
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.core.metrics import ospa_and_gospa
from hazard_search_env.core.world import Measurement, World
from hazard_search_env.env.observation import (
    GLOBAL_SHAPE,
    ObservationLayout,
    global_grid,
    observation_high,
    write_belief_channels,
)
from hazard_search_env.env.views import ReadOnlyBelief, RobotView
from hazard_search_env.scenarios import Scenario

__all__ = ["HazardSearchParallelEnv"]


class HazardSearchParallelEnv(ParallelEnv):
    """Decentralized multi-robot target search with hazards (Dames et al., CDC 2012).

    A team of robots with binary target detectors searches a ``W x H`` world for an unknown
    number of targets while unseen hazards destroy robots that come near them.  Each robot keeps
    its own FISST belief (a target RFS on an adaptive quadtree and a hazard RFS on a fixed grid),
    fed by its own readings and by the disk-model exchange of Alg. 1; the base station at
    ``base_station`` is a static node with its own belief, and a failed robot is replaced there at
    the end of the step, under the same agent id, starting from a copy of the base's belief.

    ## Action Space
    ``Box(-1, 1, (2,), float32)`` per agent: a displacement direction.  The robot moves by
    ``k a / max(1, |a|)`` metres (``k = step_size``, 0.5 m), clipped to the world.  Actions outside
    the box are clipped; NaN actions raise ``ValueError``; a missing agent's action is zero.

    ## Observation Space
    A flat ``Box(float32)`` of size ``observation_layout.size``, the same for every agent and step,
    with named channels (``env.observation_layout``, see :class:`.ObservationLayout`):
    egocentric 1 m rasters over ``+-R`` of the robot's own target and hazard beliefs (expected
    number per pixel), of the out-of-world mask and of the other robots it knows of (within
    ``R_c``); a coarse global map of its own target and hazard beliefs; its own state (position,
    time, steps since replaced, normalized).  Observations are fresh arrays.

    ## Rewards
    ``reward_mode="mi"`` (default): robot ``i`` receives the expected information gain of its own
    measurement at its new position under its belief before this step's measurements,
    ``I[X; z_i] = H[z_i] - H[z_i | X]`` with failure marginalized through its hazard belief
    (eq. 6), so risk lowers it; ``reward_mode="entropy"``: the realized drop of its target entropy
    from the measurements it incorporated this step (own and received), measured on the grid
    before adaptation, so entropy created or removed by refinement or merging never counts.  A
    robot that fails loses ``failure_penalty``.  ``team_reward=True`` gives every robot the mean.

    ## Starting State
    Targets: ``1..max_targets`` (or ``n_targets``) uniform in the world at least
    ``max(target_min_separation, min_leaf_size)`` apart; hazards: ``0..max_hazards`` (or
    ``n_hazards``) at least ``hazard_base_clearance`` from the base.  Robots on a small arc around
    the base.  ``reset(options={"targets": ..., "hazards": ..., "robots": ...})`` fixes them.
    Beliefs start at the prior (uniform cardinality, then uniform within).  A scenario given
    as ``scenario=`` (a registered name or a :class:`~hazard_search_env.scenarios.Scenario`)
    sets the config's fields and may draw each episode's start and truth (its
    ``reset_options`` hook; options given to ``reset`` win).

    ## Episode End
    Truncation after ``max_cycles`` steps.  With ``terminate_on_confidence=True``, termination
    once every robot's target entropy is below ``confidence_entropy`` nats.

    ## Info
    Per agent, the same keys, shapes and dtypes at reset and at every step (so Gymnasium's
    vector envs, TorchRL, SuperSuit and RLlib can stack them): ``entropy`` (float, nats),
    ``expected_targets`` (float), ``map_targets`` (``(max_targets, 2)`` float64: the positions
    of the target-set estimate, the marginal MAP, in its first ``n_map_targets`` rows, ``-1``
    (outside the world) below; ``info["map_targets"][:info["n_map_targets"]]`` is the
    estimate; not NaN, which would fail the checkers' determinism tests), ``n_map_targets``
    (int), ``ospa`` and ``gospa`` (float, m; c = 10 m, p = 1, of the unpadded estimate; every
    ``metrics_every`` steps and at the last step, else the last value), ``n_true_targets``
    (int), ``failed`` (bool, this step), ``failures`` (int, so far), ``n_cells`` (int),
    ``splits``/``merges`` (int, this step), ``position`` (``(2,)`` float64, m), and
    ``comm_graph`` (the step's adjacency over robots, ``(n, n)`` bool).  The truth appears only
    here.

    ## Beliefs and views
    ``env.beliefs[i]`` (also ``env.estimators[i]``) is robot ``i``'s belief, a
    :class:`~hazard_search_env.beliefs.protocol.Belief` of the config's kind
    (``config.belief``: the exact ``ExactBelief``, which also exposes ``tree``, ``targets``,
    ``hazard_grid``, ``hazards``, or the ``FactoredBelief``); ``env.base_belief`` (also
    ``env.base_estimator``) the base station's; with ``shared_belief=True`` all of them are one
    team belief.  Treat them as read-only.  Policies get ``env.view(agent)``, a read-only
    :class:`~.views.RobotView` of what that robot knows, never the env.

    ## One step
    ``step`` runs, in order: move (the actions), reward (the information of each robot's coming
    reading under its belief before this step's measurements), sense (failures, then
    detections), communicate (Alg. 1, :meth:`.Communication.route`), incorporate (one batch per
    belief, then grid adaptation), replace failed robots, observe.

    ## Arguments
    ``config`` (a :class:`.HazardSearchConfig`) and/or any of its fields as keyword arguments;
    ``render_mode`` in ``{"rgb_array", "human"}``.

    ## Version History
    * v0: initial release.
    """

    metadata = {
        "name": "hazard_search_v0",
        "render_modes": ["rgb_array", "human"],
        "render_fps": 10,
        "is_parallelizable": True,
    }

    def __init__(self, config: HazardSearchConfig | dict | None = None,
                 render_mode: str | None = None, scenario: str | Scenario | None = None,
                 **kwargs: Any) -> None:
        #: the scenario object when one was given (its hooks run at reset), else None
        self.scenario = None if scenario is None else scenarios.get(scenario)
        if scenario is not None:
            if config is not None:
                raise ValueError("give a config or a scenario (with overrides), not both")
            config = self.scenario.config()
        if config is None:
            config = HazardSearchConfig()
        elif isinstance(config, dict):
            config = HazardSearchConfig.from_dict(config)
        elif not isinstance(config, HazardSearchConfig):
            raise ValueError(f"config must be a HazardSearchConfig or dict, got {type(config)}")
        if kwargs:
            config = config.replace(**kwargs)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        self.config = config
        self._kind = kinds.get(config.belief)
        self.render_mode = render_mode
        self.possible_agents = list(config.agents)
        self.agents: list[str] = []
        self.agent_name_mapping = {a: i for i, a in enumerate(self.possible_agents)}
        self.observation_layout = ObservationLayout(config)
        n = config.n_robots
        self._observation_space = spaces.Box(
            low=0.0, high=observation_high(config),
            shape=(self.observation_layout.size,), dtype=np.float32,
        )
        self._action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.state_space = spaces.Box(
            low=0.0, high=observation_high(config),
            shape=(3 * n + 1 + n * 2 * int(np.prod(GLOBAL_SHAPE)),), dtype=np.float32,
        )
        self._global_grid = global_grid(config)
        self._np_random, _ = seeding.np_random(None)
        self._fig = None
        self._viewer = None
        self.world: World | None = None
        self.estimators: list[Belief] = []
        self.base_estimator: Belief | None = None

    # ---- beliefs -----------------------------------------------------------------------------
    @property
    def beliefs(self) -> list[Belief]:
        """Every robot's belief, by index (the same objects as :attr:`estimators`)."""
        return self.estimators

    @property
    def base_belief(self) -> Belief | None:
        """The base station's belief (the same object as :attr:`base_estimator`)."""
        return self.base_estimator

    def _new_belief(self, memo) -> Belief:
        return self._kind.new_belief(self.config, memo)

    def new_belief(self) -> Belief:
        """A fresh prior belief of this config's kind with its own memo (for evaluation-only
        beliefs such as the harness's team belief; the env's own beliefs share one memo)."""
        return self._new_belief(self._new_memo())

    def _new_memo(self):
        return self._kind.new_memo()

    # ---- spaces ----------------------------------------------------------------------------------
    def observation_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        return self._observation_space

    def action_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        return self._action_space

    def _check_agent(self, agent: str) -> int:
        if agent not in self.agent_name_mapping:
            raise ValueError(f"unknown agent {agent!r}; agents are {self.possible_agents}")
        return self.agent_name_mapping[agent]

    # ---- reset -----------------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) \
                    or seed < 0:
                raise ValueError(f"seed must be a non-negative integer or None, got {seed!r}")
            self._np_random, _ = seeding.np_random(int(seed))
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"options must be a dict or None, got {type(options).__name__}")
        options = dict(options or {})
        allowed = {"targets", "hazards", "robots"}
        unknown = set(options) - allowed
        if unknown:  # PettingZoo's own checker passes arbitrary options: warn, do not fail
            warnings.warn(f"ignoring unknown reset options {sorted(unknown)}; known: "
                          f"{sorted(allowed)}", stacklevel=2)
        cfg = self.config
        if self.scenario is not None and self.scenario.has_reset_hook:
            # the scenario's start and truth for this episode; options given to reset win
            options = {**self.scenario.reset_options(cfg, self._np_random.spawn(1)[0]),
                       **options}
        self.world = World(cfg, self._np_random, targets=options.get("targets"),
                           hazards=options.get("hazards"), robots=options.get("robots"))
        self.comms = Communication(cfg.n_robots, cfg.comm_radius, drop_prob=cfg.comm_drop_prob,
                                   delay=cfg.comm_delay, rng=self._comm_rng(),
                                   radio_failure_prob=cfg.comm_radio_failure_prob,
                                   multihop=cfg.comm_multihop)
        memo = self._new_memo()  # one for every belief: rows and likelihoods are computed once
        if cfg.shared_belief:
            team = self._new_belief(memo)
            self.base_estimator = team
            self.estimators = [team] * cfg.n_robots
        else:
            self.base_estimator = self._new_belief(memo)
            self.estimators = [self._new_belief(memo) for _ in range(cfg.n_robots)]
        self.agents = list(self.possible_agents)
        self.t = 0
        self.last_readings: tuple[Measurement, ...] = ()
        self.birth = np.zeros(cfg.n_robots, dtype=np.int64)
        self.entropy_history: list[list[float]] = [[e.entropy()] for e in self.estimators]
        self.cells_history: list[list[int]] = [[e.n_target_cells] for e in self.estimators]
        self._last_adjacency = np.zeros((cfg.n_robots, cfg.n_robots), dtype=bool)
        self._last_metrics = [(np.nan, np.nan)] * cfg.n_robots
        self._step_stats = [IncorporateResult(0, 0.0, 0.0, 0.0, 0, 0)] * cfg.n_robots
        self._failed = np.zeros(cfg.n_robots, dtype=bool)
        self._update_metrics(force=True)
        obs = {a: self._observe(i) for i, a in enumerate(self.agents)}
        infos = {a: self._info(i) for i, a in enumerate(self.agents)}
        return obs, infos

    # ---- step ------------------------------------------------------------------------------------
    def _comm_rng(self) -> np.random.Generator | None:
        """The generator of the communication faults: a child of the env's (``spawn``, which
        takes no draw from it), only when a fault is configured, so fault-free episodes make
        exactly the draws they always made."""
        if self.config.comm_drop_prob == 0.0 and self.config.comm_radio_failure_prob == 0.0:
            return None
        return self._np_random.spawn(1)[0]

    def _actions_array(self, actions: dict) -> np.ndarray:
        if self.world is None:
            raise RuntimeError("step() called before reset()")
        if not self.agents:
            raise RuntimeError("step() called after the episode ended; call reset()")
        if not isinstance(actions, dict):
            raise ValueError(f"actions must be a dict agent -> action, got {type(actions)}")
        a = np.zeros((self.config.n_robots, 2), dtype=np.float64)
        for agent, act in actions.items():
            a[self._check_agent(agent)] = self.check_action(agent, act)
        return a

    def check_action(self, agent: str, action) -> np.ndarray:
        """``action`` of ``agent`` as the action space declares it, clipped to the box, as a
        float64 ``(2,)``: 2 real numbers of shape ``(2,)``, finite, else a ``ValueError``
        naming the agent (strings, bools, complex, object or masked arrays and other shapes,
        ``(2, 1)`` and ``(1, 2)`` included, are refused)."""
        self._check_agent(agent)
        try:
            arr = real_array("it", action)
        except ValueError as exc:
            raise ValueError(f"action of {agent} must be 2 numbers (the action space is "
                             f"Box(-1, 1, (2,), float32)): {exc}") from None
        if arr.shape != (2,):
            raise ValueError(f"action of {agent} must have shape (2,), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"action of {agent} must be finite, got {arr}")
        return np.clip(arr, -1.0, 1.0)

    def step(self, actions: dict):
        a = self._actions_array(actions)
        cfg = self.config
        world = self.world
        self.t += 1
        t = self.t
        # move
        world.move(a)
        q = world.positions.copy()
        # reward: the information of each coming reading under the beliefs before this step
        self._prefetch_models(q)
        gain = self._information_gains(q)
        # sense: failures, then detections
        f, z = world.sense()
        failed = f.astype(bool)
        meas = world.readings(t, f, z)
        self.last_readings = tuple(meas)
        # communicate (Alg. 1), incorporate, replace the failed robots
        batches = self._communicate(q, meas, failed)
        stats = self._incorporate(batches, failed)
        r = self._rewards(gain, stats, failed)
        self._replace(failed)
        # observe
        self._failed = failed
        self._step_stats = stats
        for i, e in enumerate(self.estimators):
            self.entropy_history[i].append(e.entropy())
            self.cells_history[i].append(e.n_target_cells)
        truncated = t >= cfg.max_cycles
        terminated = bool(cfg.terminate_on_confidence
                          and all(e.entropy() < cfg.confidence_entropy for e in self.estimators))
        self._update_metrics(force=truncated or terminated)
        agents = list(self.agents)
        obs = {a_: self._observe(i) for i, a_ in enumerate(agents)}
        rewards = {a_: float(r[i]) for i, a_ in enumerate(agents)}
        terms = {a_: terminated for a_ in agents}
        truncs = {a_: truncated for a_ in agents}
        infos = {a_: self._info(i) for i, a_ in enumerate(agents)}
        if terminated or truncated:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terms, truncs, infos

    # ---- the phases of a step ----------------------------------------------------------------
    def _information_gains(self, q: np.ndarray) -> np.ndarray:
        """``I[X; z_i]`` at the new positions under the pre-step beliefs (eqs. 6, 15), or zeros
        when the reward does not use them."""
        if self.config.reward_mode != "mi":
            return np.zeros(self.config.n_robots)
        return self._kind.team_informations(self.estimators, q)

    def _communicate(self, q: np.ndarray, meas: list[Measurement], failed: np.ndarray
                     ) -> list[list[Measurement]]:
        """Who hears what this step: Alg. 1 (:meth:`.Communication.route`), or everything for
        the one team belief under ``shared_belief``.  One batch per node (robots, then the
        base station); also records the step's communication graph for the infos."""
        cfg = self.config
        if cfg.shared_belief:
            self._last_adjacency = disk_adjacency(q, cfg.comm_radius)
            return [[] for _ in range(cfg.n_robots)] + [list(meas)]
        adj, batches = self.comms.route(self.t, q, cfg.base_station, meas, failed)
        self._last_adjacency = adj
        return batches

    def _incorporate(self, batches: list[list[Measurement]], failed: np.ndarray
                     ) -> list[IncorporateResult]:
        """One batch per belief (the base station's last); a failed robot's belief is about to
        be replaced and takes nothing."""
        n = self.config.n_robots
        if self.config.shared_belief:
            return [self.base_estimator.incorporate(batches[n])] * n
        stats = []
        for i in range(n):
            if failed[i]:
                h = self.estimators[i].entropy()
                stats.append(IncorporateResult(0, h, h, h, 0, 0))
            else:
                stats.append(self.estimators[i].incorporate(batches[i]))
        self.base_estimator.incorporate(batches[n])
        return stats

    def _rewards(self, gain: np.ndarray, stats: list[IncorporateResult], failed: np.ndarray
                 ) -> np.ndarray:
        """The documented rewards: information gain or realized entropy drop, the failure
        penalty, and the team mean if asked."""
        cfg = self.config
        if cfg.reward_mode == "mi":
            r = gain.copy()
        else:
            r = np.array([s.entropy_before - s.entropy_measured for s in stats])
            r[failed] = 0.0
        r -= cfg.failure_penalty * failed
        if cfg.team_reward:
            r[:] = r.mean()
        return r

    def _replace(self, failed: np.ndarray) -> None:
        """A failed robot is replaced at the base station, starting from the base's belief."""
        for i in np.flatnonzero(failed):
            self.world.replace(int(i))
            self.birth[i] = self.t
            if not self.config.shared_belief:
                self.estimators[i] = self.base_estimator.copy()

    def _prefetch_models(self, q: np.ndarray) -> None:
        """Ask one belief per distinct set of cells (``cells_key``) for this step's ``mu`` and
        ``alpha`` rows at once.

        The env's beliefs share one memo (the exact ``ModelMemo``), so the rows are computed in one
        call
        per distinct grid; the rewards and updates that follow look them up instead of
        computing them one robot at a time.
        """
        if not self._kind.prefetch_rows:  # e.g. the factored beliefs' rows are local, memoized
            return
        self.base_estimator.alpha(q)  # the hazard grid is the same for every belief
        seen = set()
        for e in (*self.estimators, self.base_estimator):
            key = e.cells_key
            if key not in seen:
                seen.add(key)
                e.mu(q)

    # ---- information and views ----------------------------------------------------------------
    def information_gain(self, i: int, q=None) -> float:
        """``I[X; z_i]`` at ``q`` (default: robot ``i``'s position) under robot ``i``'s belief."""
        if self.world is None:
            raise RuntimeError("information_gain() called before reset()")
        i = self._check_index(i)
        if q is None:
            q = self.world.positions[i]
        else:
            try:
                q = np.asarray(q, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"q must be a point (x, y), got {q!r}") from exc
            if q.shape != (2,) or not np.all(np.isfinite(q)):
                raise ValueError(f"q must be a finite point of shape (2,), got {q!r}")
        return self.estimators[i].information(q)

    def _check_index(self, i) -> int:
        n = self.config.n_robots
        if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)) \
                or not 0 <= i < n:
            raise ValueError(f"i must be a robot index in [0, {n - 1}], got {i!r}")
        return int(i)

    def known_robots(self, i: int) -> np.ndarray:
        """Indices of the other robots robot ``i`` knows of now (within ``R_c``)."""
        if self.world is None:
            raise RuntimeError("known_robots() called before reset()")
        return disk_neighbors(self.world.positions, self._check_index(i), self.config.comm_radius)

    def view(self, agent: str) -> RobotView:
        """What robot ``agent`` knows now, read-only: the input of a belief-based policy."""
        if self.world is None:
            raise RuntimeError("view() called before reset()")
        i = self._check_agent(agent)
        q = self.world.positions
        known = self.known_robots(i)
        position = q[i].copy()
        others = q[known]
        for arr in (position, others, known):
            arr.flags.writeable = False
        return RobotView(agent=agent, index=i, position=position,
                         belief=ReadOnlyBelief(self.estimators[i]),
                         neighbors=tuple(self.possible_agents[j] for j in known),
                         neighbor_indices=known, neighbor_positions=others, t=self.t,
                         config=self.config)

    # ---- observations, state, infos -------------------------------------------------------------
    def _observe(self, i: int) -> np.ndarray:
        cfg = self.config
        lay = self.observation_layout
        q = self.world.positions[i]
        e = self.estimators[i]
        out = np.zeros(lay.size, dtype=np.float32)
        ego = lay.ego_grid(q)
        write_belief_channels(lay, out, e, ego, self._global_grid)
        out[lay["ego_outside"].slice] = ego.centres_outside(cfg.width, cfg.height)
        known = self.known_robots(i)
        if known.size:
            rel = (self.world.positions[known] - q + lay.ego_extent) / lay.resolution
            ij = np.floor(rel).astype(np.int64)
            ok = np.all((ij >= 0) & (ij < lay.ego_pixels), axis=1)
            grid = np.zeros((lay.ego_pixels, lay.ego_pixels), dtype=np.float32)
            np.add.at(grid, (ij[ok, 0], ij[ok, 1]), 1.0)
            out[lay["ego_robots"].slice] = grid.ravel()
        out[lay["state"].slice] = [q[0] / cfg.width, q[1] / cfg.height, self.t / cfg.max_cycles,
                                   (self.t - self.birth[i]) / cfg.max_cycles]
        return np.clip(out, self._observation_space.low, self._observation_space.high)

    def state(self) -> np.ndarray:
        """Global view for centralized critics (no ground truth): every robot's normalized
        position and age, the time, and every robot's coarse target and hazard maps."""
        if self.world is None:
            raise RuntimeError("state() called before reset()")
        cfg = self.config
        q = self.world.positions
        parts = [q[:, 0] / cfg.width, q[:, 1] / cfg.height,
                 (self.t - self.birth) / cfg.max_cycles, [self.t / cfg.max_cycles]]
        for e in self.estimators:
            parts.extend(e.coarse_maps(self._global_grid))
        s = np.concatenate([np.asarray(p, dtype=np.float64).ravel() for p in parts])
        return np.clip(s.astype(np.float32), self.state_space.low, self.state_space.high)

    def _update_metrics(self, force: bool = False) -> None:
        if not (force or self.t % self.config.metrics_every == 0):
            return
        truth = self.world.targets
        self._last_metrics = []
        done: dict[bytes, tuple[float, float]] = {}  # beliefs often agree on the estimate
        for e in self.estimators:
            est = e.map_positions()
            key = est.tobytes()
            if key not in done:
                done[key] = ospa_and_gospa(est, truth)
            self._last_metrics.append(done[key])

    def _info(self, i: int) -> dict:
        """Robot ``i``'s info: the same keys, shapes and dtypes at reset and at every step
        (see ``## Info``), so vector envs and tensor wrappers can stack it."""
        e = self.estimators[i]
        s = self._step_stats[i]
        o, g = self._last_metrics[i]
        est = e.map_positions()
        n_est = int(est.shape[0])
        # padded to max_targets rows with -1 (outside the world); not NaN, which compares unequal
        # to itself and so fails the determinism checks of PettingZoo's and Gymnasium's checkers
        map_targets = np.full((self.config.max_targets, 2), -1.0, dtype=np.float64)
        map_targets[:n_est] = est
        return {
            "entropy": float(e.entropy()),
            "expected_targets": float(e.expected_targets()),
            "map_targets": map_targets,
            "n_map_targets": n_est,
            "ospa": float(o),
            "gospa": float(g),
            "n_true_targets": int(len(self.world.targets)),
            "failed": bool(self._failed[i]),
            "failures": int(self.world.failures[i]),
            "n_cells": int(e.n_target_cells),
            "splits": int(s.splits),
            "merges": int(s.merges),
            "position": np.array(self.world.positions[i], dtype=np.float64),
            "comm_graph": np.array(self._last_adjacency, dtype=bool),
        }

    # ---- rendering -------------------------------------------------------------------------------
    def render(self, mode: str | None = None):
        """Draw robot 0's belief and the truth: an ``(H, W, 3) uint8`` frame for
        ``"rgb_array"``, a window for ``"human"`` (a warning, and no window, when matplotlib
        has no interactive backend, e.g. with no display); ``None`` without a render mode.

        ``mode`` (optional) overrides ``render_mode`` for this call; ``None`` keeps it, which
        is what wrappers that pass their own ``render_mode`` along (RLlib's
        ``ParallelPettingZooEnv.render``) send by default.
        """
        if mode is not None and mode not in self.metadata["render_modes"]:
            raise ValueError(f"render mode must be one of {self.metadata['render_modes']} or "
                             f"None, got {mode!r}")
        mode = self.render_mode if mode is None else mode
        if mode is None:
            return None
        if self.world is None:
            raise RuntimeError("render() called before reset()")
        from hazard_search_env.env.rendering import figure_to_rgb, render_frame

        self._fig = render_frame(self.world, self.estimators[0], self.entropy_history[0],
                                 self.cells_history[0], fig=self._fig, step=self.t)
        frame = figure_to_rgb(self._fig)
        if mode == "rgb_array":
            return frame
        if self._viewer is None:
            from hazard_search_env.env.rendering import HumanViewer

            self._viewer = HumanViewer(self.metadata["render_fps"])
        self._viewer.show(frame)
        return None

    def close(self) -> None:
        if self._fig is not None:
            self._fig.clear()
            self._fig = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    def __getstate__(self):
        d = self.__dict__.copy()
        d["_fig"] = None
        d["_viewer"] = None
        return d
