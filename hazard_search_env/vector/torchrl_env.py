"""A TorchRL ``EnvBase`` over the batched simulator: batch size ``[num_envs]`` and one agent
group ``"agents"`` of ``N`` robots, as TorchRL's ``VmasEnv`` lays it out: nested keys
``("agents", "observation")``, ``("agents", "action")``, ``("agents", "reward")`` of shape
``(num_envs, N, ...)``, and ``done``/``terminated``/``truncated`` of shape ``(num_envs, 1)``.

Episodes that end are reset by TorchRL (``_reset`` with a ``"_reset"`` mask), so the simulator
runs with ``autoreset=False`` here.  Requires ``torchrl`` (imported only by this module).
"""

from __future__ import annotations

from typing import Any

import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from hazard_search_env.vector.env import make_vec

__all__ = ["HazardSearchTorchRLEnv"]


class HazardSearchTorchRLEnv(EnvBase):
    """TorchRL view of :func:`.make_vec` (same arguments)."""

    def __init__(self, num_envs: int, scenario: str = "paper", *, device="cpu",
                 seed: int | None = None, dtype: torch.dtype = torch.float64,
                 **overrides: Any) -> None:
        overrides.setdefault("metrics", "never")
        self.vec = make_vec(num_envs, scenario, device=device, seed=seed, dtype=dtype,
                            autoreset=False, **overrides)
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        E, N, D = num_envs, self.vec.n_robots, self.vec.obs_dim
        high = self.vec.spec.obs_high
        self.observation_spec = Composite(
            agents=Composite(observation=Bounded(0.0, high, (E, N, D), dtype=torch.float32,
                                                 device=device), shape=(E, N)),
            shape=(E,))
        self.action_spec = Composite(
            agents=Composite(action=Bounded(-1.0, 1.0, (E, N, 2), dtype=torch.float32,
                                            device=device), shape=(E, N)),
            shape=(E,))
        self.reward_spec = Composite(
            agents=Composite(reward=Unbounded((E, N, 1), dtype=torch.float32, device=device),
                             shape=(E, N)),
            shape=(E,))
        done = Categorical(2, (E, 1), dtype=torch.bool, device=device)
        self.done_spec = Composite(done=done, terminated=done.clone(), truncated=done.clone(),
                                   shape=(E,))
        self._seed = seed

    def _obs_td(self, obs: torch.Tensor, done: torch.Tensor, term: torch.Tensor,
                trunc: torch.Tensor, reward: torch.Tensor | None = None) -> TensorDict:
        E, N = self.vec.num_envs, self.vec.n_robots
        agents = {"observation": obs.to(torch.float32)}
        if reward is not None:
            agents["reward"] = reward.to(torch.float32)[..., None]
        return TensorDict({"agents": TensorDict(agents, batch_size=(E, N)),
                           "done": done[:, None], "terminated": term[:, None],
                           "truncated": trunc[:, None]}, batch_size=(E,), device=self.device)

    def _reset(self, tensordict: TensorDict | None = None, **kwargs) -> TensorDict:
        E = self.vec.num_envs
        mask = None if tensordict is None else tensordict.get("_reset", None)
        if mask is None:
            obs, _ = self.vec.reset(seed=self._seed)
            if self._seed is not None:
                self._seed += 1
        else:
            obs = self.vec.reset_at(mask.reshape(E))
        false = torch.zeros(E, dtype=torch.bool, device=self.device)
        return self._obs_td(obs, false, false, false)

    def _step(self, tensordict: TensorDict) -> TensorDict:
        action = tensordict.get(("agents", "action"))
        obs, r, term, trunc, _ = self.vec.step(action)
        return self._obs_td(obs, term | trunc, term, trunc, r)

    def _set_seed(self, seed: int | None) -> None:
        self._seed = seed
