"""PPO with parameter sharing: the trained policy, its CNN features and its model directory.

The vectorized adapter that trains it, :class:`~agents.vec_env.ParallelEnvVecEnv` (one slot
per robot), lives in :mod:`agents.vec_env`; it is re-exported here for old imports.

A trained model lives in a directory of data files (written by :meth:`PPOPolicy.save` and
:func:`save_policy_dir`, read by :meth:`PPOPolicy.load`, which unpickles nothing and checks every
file, raising a ``ValueError`` that names the file, the field and what was expected):

=====================  ==========================================================================
file                   content
=====================  ==========================================================================
``policy.json``        the network's description: features (``raster`` or ``flatten``) and their
                       sizes, ``net_arch``, activation, ``log_std_init``, ``obs_dim``
``policy.pt``          the SB3 ``ActorCriticPolicy``'s ``state_dict`` (``weights_only=True``)
``normalization.npz``  the frozen observation statistics: ``mean``, ``var`` (>= 0), ``clip_obs``
                       and ``epsilon`` (> 0); absent when the model was trained without them
``config.json``        the env config it was trained on (the observation layout comes from it)
``meta.json``          free-form training metadata (arguments, steps, wall time), optional
=====================  ==========================================================================

:func:`save_policy_dir` also writes SB3's ``model.zip`` and ``vecnormalize.pkl`` for resuming
training (``train_ppo --init``); both are pickles, so :meth:`PPOPolicy.load` reads them only
with ``trust_pickle=True`` (a directory of the old format, from a source you trust; convert it
with ``PPOPolicy.load(old, trust_pickle=True).save(new)``).
"""

from __future__ import annotations

import json
import pickle
from copy import deepcopy
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.env.observation import ObservationLayout

from . import model_files as mf
from .base import OBS_FIELDS, check_trained_config
from .vec_env import ParallelEnvVecEnv

__all__ = [
    "ParallelEnvVecEnv",
    "RasterFeaturesExtractor",
    "PPOPolicy",
    "layout_spec",
    "save_policy_dir",
    "read_policy_spec",
    "POLICY_FILE",
    "WEIGHTS_FILE",
    "NORM_FILE",
    "MODEL_FILE",
    "VECNORM_FILE",
    "CONFIG_FILE",
    "META_FILE",
    "OBS_FIELDS",
]

POLICY_FILE = "policy.json"
WEIGHTS_FILE = "policy.pt"
NORM_FILE = "normalization.npz"
CONFIG_FILE = "config.json"
META_FILE = "meta.json"
#: SB3's own files (pickles): for resuming training, read for acting only with trust_pickle
MODEL_FILE = "model.zip"
VECNORM_FILE = "vecnormalize.pkl"
ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU}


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
    """Write the data files of :meth:`PPOPolicy.save` and, for resuming training, SB3's
    ``model.zip`` and ``vecnormalize.pkl``."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    model.save(path / MODEL_FILE)
    if vecnormalize is not None:
        vecnormalize.save(str(path / VECNORM_FILE))
    PPOPolicy.from_vecnormalize(model, vecnormalize, config=config).save(path, meta=meta)
    return path


def policy_spec(policy) -> dict:
    """The ``policy.json`` description of an SB3 ``ActorCriticPolicy`` (or a PPO model)."""
    from stable_baselines3.common.torch_layers import FlattenExtractor

    policy = getattr(policy, "policy", policy)
    if getattr(policy, "use_sde", False) or getattr(policy, "squash_output", False):
        raise ValueError("only Gaussian policies without gSDE or squashing can be saved as data")
    act = {v: k for k, v in ACTIVATIONS.items()}.get(policy.activation_fn)
    if act is None:
        raise ValueError(f"activation {policy.activation_fn} has no name in {sorted(ACTIVATIONS)}")
    arch = policy.net_arch
    if isinstance(arch, list):
        arch = {"pi": list(arch), "vf": list(arch)}
    spec = {"format": 1, "obs_dim": int(policy.observation_space.shape[0]),
            "action_dim": int(policy.action_space.shape[0]),
            "net_arch": {"pi": [int(x) for x in arch["pi"]], "vf": [int(x) for x in arch["vf"]]},
            "activation": act, "log_std_init": float(policy.log_std_init),
            "share_features_extractor": bool(policy.share_features_extractor)}
    fe = policy.features_extractor
    if isinstance(fe, RasterFeaturesExtractor):
        spec.update(features="raster", features_dim=int(fe.features_dim),
                    ego_channels=int(fe.ego[0].out_channels),
                    global_channels=int(fe.glob[0].out_channels))
    elif isinstance(fe, FlattenExtractor):
        spec.update(features="flatten")
    else:
        raise ValueError(f"features extractor {type(fe).__name__} cannot be saved as data")
    return spec


def read_policy_spec(path: Path, config: HazardSearchConfig) -> dict:
    """``policy.json``, checked: its fields, their types and ranges, ``obs_dim`` against the
    observation layout of the training ``config``."""
    spec = mf.read_json(path)
    required = {"format", "obs_dim", "action_dim", "net_arch", "activation", "log_std_init",
                "share_features_extractor", "features"}
    raster = spec.get("features") == "raster"
    sizes = {"features_dim", "ego_channels", "global_channels"}
    mf.check_keys(spec, path, required | (sizes if raster else set()))
    if spec["format"] != 1:
        raise ValueError(f"{path}: field 'format' must be 1, got {spec['format']!r}")
    out = {"obs_dim": mf.int_field(spec, "obs_dim", path, hi=2 ** 24),
           "action_dim": mf.int_field(spec, "action_dim", path, lo=2, hi=2),
           "activation": mf.choice_field(spec, "activation", path, ACTIVATIONS),
           "log_std_init": mf.float_field(spec, "log_std_init", path, lo=-20.0, hi=20.0),
           "share_features_extractor": mf.bool_field(spec, "share_features_extractor", path),
           "features": mf.choice_field(spec, "features", path, ("raster", "flatten"))}
    arch = spec["net_arch"]
    if not isinstance(arch, dict) or set(arch) != {"pi", "vf"}:
        raise ValueError(f"{path}: field 'net_arch' must be {{'pi': [...], 'vf': [...]}}, got "
                         f"{arch!r}")
    out["net_arch"] = {k: mf.int_list_field(arch, k, path) for k in ("pi", "vf")}
    if raster:
        out["features_dim"] = mf.int_field(spec, "features_dim", path)
        out["ego_channels"] = mf.int_field(spec, "ego_channels", path, hi=1024)
        out["global_channels"] = mf.int_field(spec, "global_channels", path, hi=1024)
    size = ObservationLayout(config).size
    if out["obs_dim"] != size:
        raise ValueError(f"{path}: field 'obs_dim' must be {size} (the observation layout of "
                         f"its config.json), got {out['obs_dim']}")
    return out


def parameter_count(spec: dict, config: HazardSearchConfig) -> int:
    """The number of parameters :func:`build_policy` would allocate, counted without allocating
    (the features extractor is built on torch's ``meta`` device)."""
    if spec["features"] == "raster":
        with torch.device("meta"):
            fe = RasterFeaturesExtractor(None, layout_spec(config), spec["features_dim"],
                                         spec["ego_channels"], spec["global_channels"])
        n_fe = sum(p.numel() for p in fe.parameters())
        dim = spec["features_dim"]
    else:
        n_fe, dim = 0, spec["obs_dim"]
    n = n_fe * (1 if spec["share_features_extractor"] else 2)
    for key, out in (("pi", spec["action_dim"]), ("vf", 1)):
        sizes = [dim, *spec["net_arch"][key], out]
        n += sum(a * b + b for a, b in zip(sizes[:-1], sizes[1:], strict=True))
    return n + spec["action_dim"]  # log_std


def build_policy(spec: dict, config: HazardSearchConfig):
    """A fresh SB3 ``ActorCriticPolicy`` of the architecture ``spec`` describes."""
    from gymnasium import spaces
    from stable_baselines3.common.policies import ActorCriticPolicy

    kwargs: dict = {"net_arch": spec["net_arch"], "activation_fn": ACTIVATIONS[spec["activation"]],
                    "log_std_init": spec["log_std_init"], "ortho_init": False,
                    "share_features_extractor": spec["share_features_extractor"]}
    if spec["features"] == "raster":
        kwargs["features_extractor_class"] = RasterFeaturesExtractor
        kwargs["features_extractor_kwargs"] = {
            "layout": layout_spec(config), "features_dim": spec["features_dim"],
            "ego_channels": spec["ego_channels"], "global_channels": spec["global_channels"]}
    obs_space = spaces.Box(-np.inf, np.inf, (spec["obs_dim"],), np.float32)
    act_space = spaces.Box(-1.0, 1.0, (spec["action_dim"],), np.float32)
    return ActorCriticPolicy(obs_space, act_space, lambda _: 0.0, **kwargs)


class PPOPolicy:
    """A trained PPO model as a policy of the common interface (:mod:`agents.base`).

    Every robot acts from its own observation with the shared network, deterministically (the
    Gaussian's mean, clipped to ``[-1, 1]``).  Observations are normalized with the frozen
    statistics saved next to the model.  ``reset`` does nothing: the policy is memoryless and
    deterministic.  An env config that differs from the training config in one of
    :data:`~agents.base.OBS_FIELDS` is refused (``ValueError``).

    Build it with :meth:`load` (a directory from :meth:`save` or :func:`save_policy_dir`, e.g.
    the output of ``python -m baselines.train_ppo``) or directly from a model (an SB3 PPO model
    or its ``ActorCriticPolicy``) and its statistics.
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

    def save(self, path: str | Path, meta: dict | None = None) -> Path:
        """Write the data files (``policy.json``, ``policy.pt``, ``normalization.npz``,
        ``config.json``, ``meta.json``; see the module docstring)."""
        if self.config is None:
            raise ValueError("a PPO policy needs its training config to be saved")
        path = Path(path)
        path.mkdir(parents=True, exist_ok=True)
        policy = getattr(self.model, "policy", self.model)
        (path / POLICY_FILE).write_text(json.dumps(policy_spec(policy), indent=2) + "\n")
        torch.save({k: v.detach().cpu() for k, v in policy.state_dict().items()},
                   path / WEIGHTS_FILE)
        if self.obs_rms is not None:
            np.savez(path / NORM_FILE, mean=np.asarray(self.obs_rms.mean, np.float64),
                     var=np.asarray(self.obs_rms.var, np.float64),
                     clip_obs=np.float64(self.clip_obs), epsilon=np.float64(self.epsilon))
        elif (path / NORM_FILE).exists():
            (path / NORM_FILE).unlink()
        (path / CONFIG_FILE).write_text(json.dumps(self.config.to_dict(), indent=2) + "\n")
        if meta is not None:
            (path / META_FILE).write_text(json.dumps(meta, indent=2, default=str) + "\n")
        return path

    @classmethod
    def load(cls, path: str | Path, device: str = "cpu", threads: int | None = 1,
             trust_pickle: bool = False) -> PPOPolicy:
        """Load a policy directory, checking every file (see the module docstring).

        A directory with only SB3's ``model.zip`` and ``vecnormalize.pkl`` (the old format)
        is refused unless ``trust_pickle=True``: loading those runs pickled code.  ``threads``
        sets ``torch.set_num_threads`` (default 1: the network is small and the evaluation
        harness runs one process per core); ``None`` leaves it alone.
        """
        path = Path(path)
        if not (path / POLICY_FILE).exists():
            if (path / MODEL_FILE).exists():
                if trust_pickle:
                    return cls._load_pickled(path, device, threads)
                raise ValueError(
                    f"{path / MODEL_FILE}: an SB3 model.zip (and vecnormalize.pkl) is unpickled "
                    f"when loaded, which can run code; expected {POLICY_FILE} and {WEIGHTS_FILE} "
                    "(data). For a directory you trust: PPOPolicy.load(DIR, trust_pickle=True), "
                    "and .save(NEW) converts it")
            raise FileNotFoundError(f"no {POLICY_FILE} in {path}; train one with "
                                    "`python -m baselines.train_ppo --out DIR`")
        config = mf.read_config(path / CONFIG_FILE)
        spec = read_policy_spec(path / POLICY_FILE, config)
        mf.check_budget(parameter_count(spec, config), path / POLICY_FILE)
        policy = build_policy(spec, config)  # within the budget: allocate
        shapes = {k: tuple(v.shape) for k, v in policy.state_dict().items()}
        state = mf.read_state_dict(path / WEIGHTS_FILE, shapes, path / POLICY_FILE)
        stats, clip_obs, eps = None, 10.0, 1e-8
        if (path / NORM_FILE).exists():
            d = spec["obs_dim"]
            z = mf.read_arrays(path / NORM_FILE, {"mean": (d,), "var": (d,), "clip_obs": (),
                                                  "epsilon": ()},
                               positive=("clip_obs", "epsilon"), nonnegative=("var",))
            stats = SimpleNamespace(mean=z["mean"], var=z["var"])
            clip_obs, eps = float(z["clip_obs"]), float(z["epsilon"])
        if threads is not None:
            torch.set_num_threads(int(threads))
        policy.load_state_dict(state)
        policy.set_training_mode(False)
        return cls(policy.to(device), stats, clip_obs, eps, config=config, name=f"ppo:{path}")

    @classmethod
    def _load_pickled(cls, path: Path, device: str, threads: int | None) -> PPOPolicy:
        """The old format through SB3's ``PPO.load`` and ``pickle`` (trusted input only)."""
        from stable_baselines3 import PPO

        if threads is not None:
            torch.set_num_threads(int(threads))
        model = PPO.load(path / MODEL_FILE, device=device)
        config = mf.read_config(path / CONFIG_FILE) if (path / CONFIG_FILE).exists() else None
        vecnorm = None
        if (path / VECNORM_FILE).exists():
            with open(path / VECNORM_FILE, "rb") as fh:
                vecnorm = pickle.load(fh)  # noqa: S301 - trust_pickle=True was asked for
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
