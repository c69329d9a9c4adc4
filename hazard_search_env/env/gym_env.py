"""Single-agent Gymnasium views of the hazard world.

``HazardSearch-v0``: one robot (``n_robots=1`` unless given), its observation and action as in
the PettingZoo env.  ``HazardSearchTeam-v0``: a centralized controller of the whole team,
observation the concatenation of every robot's observation ``(n * size,)``, action ``(n * 2,)``
(robot ``i``'s displacement at ``[2 i, 2 i + 2)``), reward the sum of the robots' rewards.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.env.parallel import HazardSearchParallelEnv

__all__ = ["HazardSearchGymEnv", "HazardSearchTeamGymEnv"]


class HazardSearchGymEnv(gym.Env):
    """One robot searching alone (see :class:`.HazardSearchParallelEnv` for the details)."""

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 10}

    def __init__(self, config: HazardSearchConfig | dict | None = None,
                 render_mode: str | None = None, **kwargs: Any) -> None:
        if config is None and "n_robots" not in kwargs:
            kwargs["n_robots"] = 1
        self.par = HazardSearchParallelEnv(config, render_mode=render_mode, **kwargs)
        if self.par.config.n_robots != 1:
            raise ValueError(f"n_robots must be 1 for HazardSearch-v0, got "
                             f"{self.par.config.n_robots} (use HazardSearchTeam-v0)")
        self.agent = self.par.possible_agents[0]
        self.observation_space = self.par.observation_space(self.agent)
        self.action_space = self.par.action_space(self.agent)
        self.render_mode = render_mode

    @property
    def config(self) -> HazardSearchConfig:
        return self.par.config

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs, infos = self.par.reset(seed=seed, options=options)
        return obs[self.agent], infos[self.agent]

    def step(self, action):
        obs, rew, term, trunc, info = self.par.step({self.agent: action})
        a = self.agent
        return obs[a], rew[a], term[a], trunc[a], info[a]

    def render(self):
        return self.par.render()

    def close(self) -> None:
        self.par.close()


class HazardSearchTeamGymEnv(gym.Env):
    """The whole team under one centralized policy (concatenated observations and actions)."""

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 10}

    def __init__(self, config: HazardSearchConfig | dict | None = None,
                 render_mode: str | None = None, **kwargs: Any) -> None:
        self.par = HazardSearchParallelEnv(config, render_mode=render_mode, **kwargs)
        n = self.par.config.n_robots
        size = self.par.observation_layout.size
        box = self.par.observation_space(self.par.possible_agents[0])
        self.observation_space = spaces.Box(float(box.low.min()), float(box.high.max()),
                                            (n * size,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2 * n,), np.float32)
        self.render_mode = render_mode

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs, infos = self.par.reset(seed=seed, options=options)
        return self._flat(obs), {"agents": infos}

    def _flat(self, obs) -> np.ndarray:
        return np.concatenate([obs[a] for a in self.par.possible_agents]).astype(np.float32)

    def step(self, action):
        n = self.par.config.n_robots
        try:
            act = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"action must be {2 * n} numbers (2 per robot), got "
                             f"{type(action).__name__}") from exc
        if act.size != 2 * n or act.ndim > 2 or (act.ndim == 2 and act.shape != (n, 2)):
            raise ValueError(f"action must have shape ({2 * n},) (2 per robot, {n} robots) "
                             f"or ({n}, 2), got shape {act.shape}")
        act = act.reshape(n, 2)
        actions = {a: act[i] for i, a in enumerate(self.par.possible_agents)}
        obs, rew, term, trunc, info = self.par.step(actions)
        agents = self.par.possible_agents
        return (self._flat(obs), float(sum(rew.values())), bool(any(term[a] for a in agents)),
                bool(any(trunc[a] for a in agents)), {"agents": info})

    def render(self):
        return self.par.render()

    def close(self) -> None:
        self.par.close()
