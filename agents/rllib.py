"""Ray RLlib (2.60, new API stack): the env for RLlib, one shared policy, and trained checkpoints
behind the common policy interface.

Install with the ``rllib`` extra (``pip install torch==2.13.0`` first, then ``pip install -e
".[rllib]" -c constraints-rllib.txt``: RLlib pins gymnasium 1.2.2).  Nothing here is imported by
the rest of the project unless an ``rllib:DIR`` policy is asked for.

- :func:`env_creator` builds ``hazard_search_v0`` inside RLlib's ``ParallelPettingZooEnv`` from
  an env config dict (the fields of :class:`~hazard_search_env.core.config.HazardSearchConfig`);
  :func:`register` registers it under :data:`ENV_NAME`.
- :func:`shared_policy` maps every robot to the one module :data:`MODULE_ID` (parameter
  sharing, as the PPO baseline does).
- :class:`RLlibPolicy` loads the shared module of a checkpoint written by
  ``baselines.train_rllib`` (``Algorithm.save_to_path``) and acts deterministically (the mean of
  the Gaussian, clipped to ``[-1, 1]``) from each robot's own observation.

A training directory (``baselines.train_rllib --out DIR``) holds:

=====================  ==========================================================================
file                   content
=====================  ==========================================================================
``checkpoint/``        the RLlib algorithm checkpoint (``Algorithm.from_checkpoint`` restores it;
                       the shared module is ``checkpoint/learner_group/learner/rl_module/shared``)
``config.json``        the env config it was trained on
``progress.csv``       one row per training iteration
``meta.json``          arguments, versions, wall time
=====================  ==========================================================================
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from hazard_search_env.core.config import HazardSearchConfig

from .base import check_trained_config

__all__ = ["ENV_NAME", "MODULE_ID", "CHECKPOINT_DIR", "CONFIG_FILE", "RLlibPolicy",
           "env_creator", "register", "shared_policy", "module_path"]

ENV_NAME = "hazard_search_v0"
MODULE_ID = "shared"
CHECKPOINT_DIR = "checkpoint"
CONFIG_FILE = "config.json"


# Ray reports usage statistics over the network by default; this project never does.
os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")


def env_creator(env_config: dict | None = None):
    """``hazard_search_v0`` as an RLlib ``MultiAgentEnv`` (``ParallelPettingZooEnv``)."""
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    from hazard_search_env.env.parallel import HazardSearchParallelEnv

    cfg = dict(env_config or {})  # RLlib passes an EnvContext (a dict with worker fields)
    render_mode = cfg.pop("render_mode", None)
    return ParallelPettingZooEnv(HazardSearchParallelEnv(HazardSearchConfig.from_dict(cfg),
                                                         render_mode=render_mode))


def register(name: str = ENV_NAME) -> str:
    """Register :func:`env_creator` with Ray Tune's registry under ``name``; returns it."""
    from ray.tune.registry import register_env

    register_env(name, env_creator)
    return name


def shared_policy(agent_id, episode=None, **kwargs) -> str:
    """Every robot acts with the one shared module (parameter sharing)."""
    return MODULE_ID


def module_path(path: str | Path) -> Path:
    """The shared module's directory inside a training directory or an algorithm checkpoint
    (or that directory itself)."""
    p = Path(path)
    for cand in (p / CHECKPOINT_DIR / "learner_group" / "learner" / "rl_module" / MODULE_ID,
                 p / "learner_group" / "learner" / "rl_module" / MODULE_ID, p):
        if (cand / "module_state").exists() or (cand / "module_state.pkl").exists() or \
                any(cand.glob("module_state*")):
            return cand
    raise FileNotFoundError(
        f"no RLlib module {MODULE_ID!r} under {p}; train one with "
        "`hazard-search train-rllib --out DIR` and pass rllib:DIR")


def _config_near(path: Path) -> HazardSearchConfig | None:
    for d in (path, *path.parents[:6]):
        f = d / CONFIG_FILE
        if f.exists():
            try:
                return HazardSearchConfig.from_dict(json.loads(f.read_text()))
            except (ValueError, TypeError, json.JSONDecodeError):
                return None
    return None


class RLlibPolicy:
    """A trained RLlib module as a policy of the common interface (:mod:`agents.base`).

    Memoryless and deterministic: ``reset`` does nothing; every robot's action is the mean of
    the module's Gaussian for its own observation, clipped to ``[-1, 1]`` (RLlib's action
    normalization is the identity on this ``Box(-1, 1)``).
    """

    def __init__(self, module, config: HazardSearchConfig | None = None,
                 name: str = "rllib") -> None:
        self.module = module
        self.config = config
        self.name = name
        self._checked: set[HazardSearchConfig] = set()

    @classmethod
    def load(cls, path: str | Path, threads: int | None = 1) -> RLlibPolicy:
        """Load the shared module from a ``baselines.train_rllib`` directory or checkpoint."""
        import torch
        from ray.rllib.core.rl_module.rl_module import RLModule

        if threads is not None:
            torch.set_num_threads(int(threads))
        mdir = module_path(path)
        module = RLModule.from_checkpoint(mdir)
        module.eval()
        return cls(module, config=_config_near(mdir), name=f"rllib:{path}")

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, views, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Actions from the observations alone (``views`` only name the config for the check
        against the training config)."""
        import torch

        agents = sorted(observations)
        if not agents:
            return {}
        obs = np.stack([np.asarray(observations[a], dtype=np.float32) for a in agents])
        self._check(views, obs.shape[1])
        with torch.no_grad():
            out = self.module.forward_inference({"obs": torch.from_numpy(obs)})
            dist = self.module.get_inference_action_dist_cls().from_logits(
                out["action_dist_inputs"])
            act = dist.to_deterministic().sample().cpu().numpy()
        act = np.clip(act.astype(np.float32), -1.0, 1.0)
        return {a: act[i] for i, a in enumerate(agents)}

    def _check(self, views, size: int) -> None:
        space = getattr(self.module, "observation_space", None)
        expected = getattr(space, "shape", (size,))[0] if space is not None else size
        check_trained_config(self.name, views, size, expected, self.config, self._checked,
                             strict=False)  # a trusted checkpoint; kept a warning
