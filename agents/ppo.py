"""PPO with parameter sharing: the trained policy, its CNN features and its model directory.

The vectorized adapter that trains it, :class:`~agents.vec_env.ParallelEnvVecEnv` (one slot
per robot), lives in :mod:`agents.vec_env`; it is re-exported here for old imports.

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
from copy import deepcopy
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.env.observation import ObservationLayout

from .base import OBS_FIELDS, check_trained_config
from .vec_env import ParallelEnvVecEnv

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
