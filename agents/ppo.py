"""PPO with parameter sharing: an SB3 ``VecEnv`` over PettingZoo parallel envs, and the policy.

Every robot of every env copy is one slot of one vectorized env, so one shared actor-critic
(stable-baselines3 PPO) acts for all robots from their own observations::

    venv = ParallelEnvVecEnv([lambda: HazardSearchParallelEnv(config)])  # 4 robots -> 4 slots
    model = PPO("MlpPolicy", VecNormalize(venv), seed=0)

We ship this small adapter instead of SuperSuit's ``pettingzoo_env_to_vec_env_v1`` +
``concat_vec_envs_v1``: SuperSuit is semi-deprecated and its wrapper calls the removed
``env.seed()``, which breaks ``PPO(seed=...)``.  The adapter follows SB3's ``DummyVecEnv``
semantics exactly (auto-reset at episode end, ``terminal_observation`` and
``TimeLimit.truncated`` in the slot's info, seeds and options consumed by the next ``reset``).

A trained model lives in a directory (written by :func:`save_policy_dir`, read by
:meth:`PPOPolicy.load`):

=====================  ==========================================================================
file                   content
=====================  ==========================================================================
``model.zip``          the SB3 PPO model (policy weights, hyper-parameters)
``vecnormalize.pkl``   the ``VecNormalize`` statistics (observation mean/var, clip) it was trained
                       with; applied, frozen, at inference
``config.json``        the :class:`~hazard_search_env.core.config.HazardSearchConfig` it was trained on
``meta.json``          free-form training metadata (arguments, steps, wall time), optional
=====================  ==========================================================================
"""

from __future__ import annotations

import json
import pickle
from collections.abc import Callable, Sequence
from copy import deepcopy
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices
from torch import nn

from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.env.observation import ObservationLayout

from .base import OBS_FIELDS, check_trained_config

__all__ = [
    "ParallelEnvVecEnv",
    "RasterFeaturesExtractor",
    "PPOPolicy",
    "layout_spec",
    "save_policy_dir",
    "MODEL_FILE",
    "VECNORM_FILE",
    "CONFIG_FILE",
    "META_FILE",
    "OBS_FIELDS",
]

MODEL_FILE = "model.zip"
VECNORM_FILE = "vecnormalize.pkl"
CONFIG_FILE = "config.json"
META_FILE = "meta.json"



# ---- the vectorized adapter --------------------------------------------------------------------
class ParallelEnvVecEnv(VecEnv):
    """An SB3 ``VecEnv`` whose slots are the agents of one or more PettingZoo ``ParallelEnv``\\ s.

    Slot ``k * n_agents + j`` is agent ``possible_agents[j]`` of env copy ``k``.  Every env must
    have a fixed agent set whose agents all end together (as ``hazard_search_v0`` does) and the
    same observation and action space for every agent.

    Parameters
    ----------
    env_fns : callables that build the parallel envs (one per env copy).
    seed_offset : added to every seed passed to ``seed()`` (e.g. to keep training worlds apart
        from the evaluation harness's seeds ``0..N-1`` while ``PPO(seed=s)`` stays ``s``).

    Notes
    -----
    * ``step_wait``: when an env's episode ends (every agent terminated or truncated) each of its
      slots gets ``done = True``, ``infos[slot]["terminal_observation"]`` (the last observation)
      and ``infos[slot]["TimeLimit.truncated"]`` (truncated and not terminated); the env is then
      reset and the returned observation is the first one of the next episode.
    * ``seed(s)``: env copy ``k`` is reset with seed ``s + seed_offset + k`` at the next
      ``reset()``; later
      episodes continue the env's own generator, so a seeded run is reproducible.  Returns the
      per-slot seeds.
    * ``get_attr``/``set_attr``/``env_method`` act on the env of each requested slot; a method
      is called once per distinct env and its result repeated for that env's slots.
    """

    def __init__(self, env_fns: Sequence[Callable[[], Any]], seed_offset: int = 0) -> None:
        if not env_fns:
            raise ValueError("ParallelEnvVecEnv needs at least one env factory")
        self.envs = [fn() for fn in env_fns]
        first = self.envs[0]
        self.possible_agents = list(first.possible_agents)
        self.n_agents = len(self.possible_agents)
        for e in self.envs:
            if list(e.possible_agents) != self.possible_agents:
                raise ValueError("all envs must have the same possible_agents")
        obs_space = first.observation_space(self.possible_agents[0])
        act_space = first.action_space(self.possible_agents[0])
        for e in self.envs:
            for a in self.possible_agents:
                if e.observation_space(a) != obs_space or e.action_space(a) != act_space:
                    raise ValueError(f"agent {a} has different spaces; parameter sharing needs "
                                     "one observation and one action space")
        self.seed_offset = int(seed_offset)
        self._env_seeds: list[int | None] = [None] * len(self.envs)
        self._actions: np.ndarray | None = None
        super().__init__(len(self.envs) * self.n_agents, obs_space, act_space)
        self.metadata = getattr(first, "metadata", {})
        self._buf_obs = np.zeros((self.num_envs, *obs_space.shape), dtype=obs_space.dtype)

    # -- slots <-> envs
    def _env_of(self, slot: int) -> int:
        return slot // self.n_agents

    def _store(self, k: int, obs: dict) -> None:
        for j, a in enumerate(self.possible_agents):
            self._buf_obs[k * self.n_agents + j] = obs[a]

    # -- VecEnv API
    def seed(self, seed: int | None = None) -> list[int | None]:
        if seed is None:
            seed = int(np.random.default_rng().integers(np.iinfo(np.uint32).max))
        self._env_seeds = [int(seed) + self.seed_offset + k for k in range(len(self.envs))]
        return [self._env_seeds[self._env_of(s)] for s in range(self.num_envs)]

    def reset(self) -> np.ndarray:
        for k, env in enumerate(self.envs):
            options = self._options[k * self.n_agents] or None
            obs, infos = env.reset(seed=self._env_seeds[k], options=options)
            self._store(k, obs)
            for j, a in enumerate(self.possible_agents):
                self.reset_infos[k * self.n_agents + j] = dict(infos.get(a, {}))
        self._env_seeds = [None] * len(self.envs)
        self._reset_seeds()
        self._reset_options()
        return self._buf_obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        if actions.shape[0] != self.num_envs:
            raise ValueError(f"expected {self.num_envs} actions, got {actions.shape[0]}")
        self._actions = actions

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        rewards = np.zeros(self.num_envs, dtype=np.float32)
        dones = np.zeros(self.num_envs, dtype=bool)
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        for k, env in enumerate(self.envs):
            base = k * self.n_agents
            act = {a: self._actions[base + j] for j, a in enumerate(self.possible_agents)}
            obs, rew, term, trunc, info = env.step(act)
            ended = [bool(term[a] or trunc[a]) for a in self.possible_agents]
            if any(ended) and not all(ended):
                raise RuntimeError("ParallelEnvVecEnv needs all agents to end together")
            for j, a in enumerate(self.possible_agents):
                s = base + j
                rewards[s] = rew[a]
                infos[s] = dict(info[a])
                if ended[j]:
                    dones[s] = True
                    infos[s]["terminal_observation"] = np.array(obs[a], copy=True)
                    infos[s]["TimeLimit.truncated"] = bool(trunc[a] and not term[a])
            if all(ended):
                obs, reset_infos = env.reset()
                for j, a in enumerate(self.possible_agents):
                    self.reset_infos[base + j] = dict(reset_infos.get(a, {}))
            self._store(k, obs)
        self._actions = None
        return self._buf_obs.copy(), rewards, dones, infos

    def close(self) -> None:
        for e in self.envs:
            e.close()

    def _envs_for(self, indices: VecEnvIndices) -> list[int]:
        return [self._env_of(i) for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self.envs[k], attr_name) for k in self._envs_for(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for k in sorted(set(self._envs_for(indices))):
            setattr(self.envs[k], attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None,
                   **method_kwargs) -> list[Any]:
        ks = self._envs_for(indices)
        results = {k: getattr(self.envs[k], method_name)(*method_args, **method_kwargs)
                   for k in sorted(set(ks))}
        return [results[k] for k in ks]

    def env_is_wrapped(self, wrapper_class, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> list[np.ndarray | None]:
        frames = [e.render() for e in self.envs]
        return [frames[self._env_of(s)] for s in range(self.num_envs)]


# ---- a features extractor over the named observation layout --------------------------------------
def layout_spec(config: HazardSearchConfig) -> dict[str, tuple[int, tuple[int, ...]]]:
    """``{channel: (offset, shape)}`` of the observation layout, a plain (picklable) dict that
    SB3 stores in the model's ``policy_kwargs``."""
    lay = ObservationLayout(config)
    return {name: (ch.offset, tuple(ch.shape)) for name, ch in lay.channels.items()}


class RasterFeaturesExtractor(BaseFeaturesExtractor):
    """A small CNN over the egocentric rasters, a CNN over the coarse global maps, and the own
    state, concatenated and projected to ``features_dim``.

    The channels are found by name in ``layout`` (see :func:`layout_spec`), never by magic
    slices: ``ego_targets``, ``ego_hazards``, ``ego_outside``, ``ego_robots`` (stacked as
    ``4 x P x P``), ``global_targets``, ``global_hazards`` (``2 x Gx x Gy``) and ``state``.
    """

    EGO = ("ego_targets", "ego_hazards", "ego_outside", "ego_robots")
    GLOBAL = ("global_targets", "global_hazards")

    def __init__(self, observation_space, layout: dict, features_dim: int = 128,
                 ego_channels: int = 16, global_channels: int = 8) -> None:
        super().__init__(observation_space, features_dim)
        self.layout = {k: (int(o), tuple(int(x) for x in s)) for k, (o, s) in layout.items()}
        ego_shape = self.layout[self.EGO[0]][1]
        glob_shape = self.layout[self.GLOBAL[0]][1]
        for names, shape in ((self.EGO, ego_shape), (self.GLOBAL, glob_shape)):
            for n in names:
                if self.layout[n][1] != shape:
                    raise ValueError(f"channel {n} has shape {self.layout[n][1]}, "
                                     f"expected {shape}")
        c = ego_channels
        self.ego = nn.Sequential(
            nn.Conv2d(len(self.EGO), c, 3, padding=1), nn.ReLU(),
            nn.Conv2d(c, 2 * c, 3, stride=2, padding=1), nn.ReLU(),
            nn.Conv2d(2 * c, 2 * c, 3, stride=2, padding=1), nn.ReLU(),
            nn.Flatten(),
        )
        g = global_channels
        self.glob = nn.Sequential(
            nn.Conv2d(len(self.GLOBAL), g, 3, padding=1), nn.ReLU(),
            nn.Conv2d(g, g, 3, stride=2, padding=1), nn.ReLU(),
            nn.Flatten(),
        )
        n_state = int(np.prod(self.layout["state"][1]))
        with torch.no_grad():
            n_ego = self.ego(torch.zeros(1, len(self.EGO), *ego_shape)).shape[1]
            n_glob = self.glob(torch.zeros(1, len(self.GLOBAL), *glob_shape)).shape[1]
        self.head = nn.Sequential(nn.Linear(n_ego + n_glob + n_state, features_dim), nn.ReLU())

    def _stack(self, obs, names):
        parts = []
        for n in names:
            off, shape = self.layout[n]
            parts.append(obs[:, off:off + int(np.prod(shape))].reshape(-1, *shape))
        return torch.stack(parts, dim=1)

    def forward(self, obs):
        off, shape = self.layout["state"]
        state = obs[:, off:off + int(np.prod(shape))]
        ego = self.ego(self._stack(obs, self.EGO))
        glob = self.glob(self._stack(obs, self.GLOBAL))
        return self.head(torch.cat([ego, glob, state], dim=1))


# ---- saving and loading ------------------------------------------------------------------------
def save_policy_dir(path: str | Path, model, vecnormalize, config: HazardSearchConfig,
                    meta: dict | None = None) -> Path:
    """Write ``model.zip``, ``vecnormalize.pkl``, ``config.json`` (and ``meta.json``)."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    model.save(path / MODEL_FILE)
    if vecnormalize is not None:
        vecnormalize.save(str(path / VECNORM_FILE))
    (path / CONFIG_FILE).write_text(json.dumps(config.to_dict(), indent=2) + "\n")
    if meta is not None:
        (path / META_FILE).write_text(json.dumps(meta, indent=2, default=str) + "\n")
    return path


class PPOPolicy:
    """A trained PPO model as a policy of the common interface (:mod:`agents.base`).

    Every robot acts from its own observation with the shared network, deterministically (the
    Gaussian's mean, clipped to ``[-1, 1]``).  Observations are normalized with the frozen
    ``VecNormalize`` statistics saved next to the model.  ``reset`` does nothing: the policy is
    memoryless and deterministic.

    Build it with :meth:`load` (a directory from :func:`save_policy_dir`, e.g. the output of
    ``python -m baselines.train_ppo``) or directly from a model and its statistics.
    """

    def __init__(self, model, obs_rms=None, clip_obs: float = 10.0, epsilon: float = 1e-8,
                 config: HazardSearchConfig | None = None, name: str = "ppo") -> None:
        self.model = model
        self.obs_rms = obs_rms
        self.clip_obs = float(clip_obs)
        self.epsilon = float(epsilon)
        self.config = config
        self.name = name
        self._checked: set[HazardSearchConfig] = set()

    @classmethod
    def from_vecnormalize(cls, model, vecnormalize, config=None, name: str = "ppo") -> PPOPolicy:
        """A policy using a copy of ``vecnormalize``'s current statistics (or none)."""
        if vecnormalize is None or not vecnormalize.norm_obs:
            return cls(model, None, config=config, name=name)
        return cls(model, deepcopy(vecnormalize.obs_rms), vecnormalize.clip_obs,
                   vecnormalize.epsilon, config=config, name=name)

    @classmethod
    def load(cls, path: str | Path, device: str = "cpu", threads: int | None = 1) -> PPOPolicy:
        """Load a policy directory (``model.zip``, ``vecnormalize.pkl``, ``config.json``).

        ``threads`` sets ``torch.set_num_threads`` (default 1: the network is small and the
        evaluation harness runs one process per core); ``None`` leaves it alone.
        """
        from stable_baselines3 import PPO

        path = Path(path)
        if not (path / MODEL_FILE).exists():
            raise FileNotFoundError(f"no {MODEL_FILE} in {path}; train one with "
                                    "`python -m baselines.train_ppo --out DIR`")
        if threads is not None:
            torch.set_num_threads(int(threads))
        model = PPO.load(path / MODEL_FILE, device=device)
        config = None
        if (path / CONFIG_FILE).exists():
            config = HazardSearchConfig.from_dict(json.loads((path / CONFIG_FILE).read_text()))
        vecnorm = None
        if (path / VECNORM_FILE).exists():
            with open(path / VECNORM_FILE, "rb") as fh:
                vecnorm = pickle.load(fh)
        return cls.from_vecnormalize(model, vecnorm, config=config, name=f"ppo:{path}")

    def reset(self, seed: int | None = None) -> None:
        pass

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """``clip((obs - mean) / sqrt(var + eps), -clip, clip)`` with the frozen statistics."""
        if self.obs_rms is None:
            return np.asarray(obs, dtype=np.float32)
        z = (obs - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + self.epsilon)
        return np.clip(z, -self.clip_obs, self.clip_obs).astype(np.float32)

    def _check(self, views, size: int) -> None:
        check_trained_config(self.name, views, size, self.model.observation_space.shape[0],
                             self.config, self._checked)

    def act(self, views, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Actions from the observations alone (``views``, or an env, only name the config for
        the check against the training config)."""
        agents = sorted(observations)
        if not agents:
            return {}
        obs = np.stack([np.asarray(observations[a], dtype=np.float32) for a in agents])
        self._check(views, obs.shape[1])
        actions, _ = self.model.predict(self.normalize(obs), deterministic=True)
        actions = np.clip(np.asarray(actions, dtype=np.float32), -1.0, 1.0)
        return {a: actions[i] for i, a in enumerate(agents)}
