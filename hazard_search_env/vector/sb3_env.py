"""A Stable-Baselines3 ``VecEnv`` over the batched simulator with ``num_envs x N``
parameter-shared slots: slot ``b * N + i`` is robot ``i`` of environment ``b``.

Every slot ends when its environment does (``dones``), with SB3's ``terminal_observation``
and ``TimeLimit.truncated`` in its info; the simulator resets it in place.  Requires
``stable_baselines3`` and ``gymnasium`` (imported only by this module).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from hazard_search_env.vector.env import make_vec

__all__ = ["HazardSearchSB3VecEnv", "SharedSlotsVecEnv"]


class SharedSlotsVecEnv(VecEnv):
    """The ``VecEnv`` methods of one batched simulator seen as many parameter-shared slots:
    attributes and methods are the whole batch's (every slot gets the same answer), nothing is
    wrapped.  Subclasses implement ``reset``, ``step_async`` and ``step_wait`` and keep the
    seed in ``_seed``."""

    def close(self) -> None:
        return None

    def seed(self, seed: int | None = None):
        self._seed = seed
        return [seed] * self.num_envs

    def get_attr(self, attr_name: str, indices=None) -> list:
        return [getattr(self, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list:
        return [getattr(self, method_name)(*args, **kwargs)] * len(self._indices(indices))

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)


class HazardSearchSB3VecEnv(SharedSlotsVecEnv):
    """SB3 view of :func:`.make_vec` (same arguments)."""

    def __init__(self, num_envs: int, scenario: str = "paper", *, device="cpu",
                 seed: int | None = None, **overrides: Any) -> None:
        overrides.setdefault("metrics", "never")
        self.vec = make_vec(num_envs, scenario, device=device, seed=seed, **overrides)
        self.n_robots = self.vec.n_robots
        obs_space = spaces.Box(0.0, self.vec.spec.obs_high, (self.vec.obs_dim,), np.float32)
        act_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        super().__init__(num_envs * self.n_robots, obs_space, act_space)
        self._actions: np.ndarray | None = None
        self._seed = seed

    def _flat(self, x: torch.Tensor) -> np.ndarray:
        return x.reshape(self.num_envs, *x.shape[2:]).cpu().numpy()

    def reset(self) -> np.ndarray:
        obs, _ = self.vec.reset(seed=self._seed)
        return self._flat(obs)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float64).reshape(
            self.vec.num_envs, self.n_robots, 2)

    def step_wait(self):
        obs, r, term, trunc, info = self.vec.step(self._actions)
        N = self.n_robots
        done_env = (term | trunc).cpu().numpy()
        dones = np.repeat(done_env, N)
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        if done_env.any():
            final = self._flat(info["final_observation"])
            tr = trunc.cpu().numpy() & ~term.cpu().numpy()
            for k in np.flatnonzero(dones):
                infos[k]["terminal_observation"] = final[k]
                infos[k]["TimeLimit.truncated"] = bool(tr[k // N])
        return self._flat(obs), self._flat(r).astype(np.float32), dones, infos
