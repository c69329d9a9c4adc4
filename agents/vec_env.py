"""An SB3 ``VecEnv`` over PettingZoo parallel envs: one slot per agent (parameter sharing).

Every robot of every env copy is one slot of one vectorized env, so one shared actor-critic
(stable-baselines3 PPO) acts for all robots from their own observations::

    venv = ParallelEnvVecEnv([lambda: HazardSearchParallelEnv(config)])  # 4 robots -> 4 slots
    model = PPO("MlpPolicy", VecNormalize(venv), seed=0)

We ship this small adapter instead of SuperSuit's ``pettingzoo_env_to_vec_env_v1`` +
``concat_vec_envs_v1``: SuperSuit is semi-deprecated and its wrapper calls the removed
``env.seed()``, which breaks ``PPO(seed=...)``.  The adapter follows SB3's ``DummyVecEnv``
semantics exactly (auto-reset at episode end, ``terminal_observation`` and
``TimeLimit.truncated`` in the slot's info, seeds and options consumed by the next ``reset``).
It knows nothing of hazard search: any PettingZoo parallel env whose agents share their spaces
and end together works.  :mod:`agents.subproc` runs the same slots in worker processes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

__all__ = ["ParallelEnvVecEnv"]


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
