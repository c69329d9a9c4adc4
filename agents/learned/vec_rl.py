"""PPO on the batched simulator: a stable-baselines3 ``VecEnv`` whose slots see the learned
policy's inputs, and a deterministic evaluator of a net on whole batched episodes.

:class:`LearnedFeatureVecEnv` wraps a :class:`~hazard_search_env.vector.env.VecHazardSearchEnv`
(``belief="factored"``): slot ``b * N + i`` is robot ``i`` of environment ``b`` (parameter
sharing).  Its observation is the flat layout of :func:`agents.learned.rl.split_flat` with
``k = N`` neighbour rows (the robot's own row is always masked out): ``[x (D), nbr (N * 4),
mask (N)]``, computed for every robot at once from the batched state
(:mod:`agents.learned.batched`, equal to the views' features, ``tests/test_vector_bridge.py``).

Actions are scaled to unit length before they reach the simulator, as
:class:`~agents.learned.policy.LearnedPolicy` does at test time, so the deterministic policy
trained here is the policy that is shipped.  The reward is the env's (information gain minus
the failure penalty) plus, at the episode's last step, ``-ospa_weight`` times the robot's own
final OSPA (m): the score the evaluation reports.  Every episode has the config's fixed horizon
and ends there; nothing is bootstrapped past it (``TimeLimit.truncated`` is false: the horizon
is part of the task, and the observation carries the step).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from hazard_search_env.vector.env import VecHazardSearchEnv, make_vec

from .batched import learned_features, neighbour_features
from .features import NEIGHBOUR_DIM, self_size
from .net import DeepSetPolicyNet

__all__ = ["LearnedFeatureVecEnv", "flat_inputs", "unit", "evaluate_net", "evaluate_policy"]


def unit(a: torch.Tensor) -> torch.Tensor:
    """Rows scaled to unit length (zero rows stay zero), as ``LearnedPolicy`` acts."""
    return a / torch.clamp(torch.linalg.vector_norm(a, dim=-1, keepdim=True), min=1e-6)


def flat_inputs(env: VecHazardSearchEnv, obs: torch.Tensor) -> torch.Tensor:
    """Every robot's flat learned-policy input ``(E, N, D + N * 5)`` float32."""
    E, N = env.num_envs, env.n_robots
    x = learned_features(env, obs).to(torch.float32)
    rows, known = neighbour_features(env)
    return torch.cat([x, rows.to(torch.float32).reshape(E, N, N * NEIGHBOUR_DIM),
                      known.to(torch.float32)], dim=-1)


class LearnedFeatureVecEnv(VecEnv):
    """SB3 ``VecEnv`` of ``num_envs x N`` slots over :func:`~hazard_search_env.vector.make_vec`.

    Parameters
    ----------
    num_envs, scenario, seed, overrides
        As :func:`~hazard_search_env.vector.make_vec` (``metrics`` and ``autoreset`` are set
        here).
    ospa_weight : float
        Weight of the final-OSPA term of the last step's reward (>= 0).
    """

    def __init__(self, num_envs: int, scenario: str = "paper", *, seed: int = 10000,
                 ospa_weight: float = 1.0, device: str = "cpu", **overrides: Any) -> None:
        if not ospa_weight >= 0.0:
            raise ValueError(f"ospa_weight must be >= 0, got {ospa_weight!r}")
        self.ospa_weight = float(ospa_weight)
        self.vec = make_vec(num_envs, scenario, device=device, seed=seed, metrics="end",
                            autoreset=False, **overrides)
        self.n_robots = N = self.vec.n_robots
        self.self_dim = self_size(self.vec.config)
        self.k = N
        size = self.self_dim + N * (NEIGHBOUR_DIM + 1)
        obs_space = spaces.Box(-np.inf, np.inf, (size,), np.float32)
        act_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.render_mode = None
        super().__init__(num_envs * N, obs_space, act_space)
        self._seed = int(seed)
        self._actions: torch.Tensor | None = None
        self._obs: torch.Tensor | None = None
        #: per finished episode: (mean final OSPA over robots, failures); the caller clears it
        self.finished: list[tuple[float, int]] = []

    def _flat(self, obs: torch.Tensor) -> np.ndarray:
        return flat_inputs(self.vec, obs).reshape(self.num_envs, -1).cpu().numpy()

    def reset(self) -> np.ndarray:
        obs, _ = self.vec.reset(seed=self._seed)
        return self._flat(obs)

    def step_async(self, actions: np.ndarray) -> None:
        a = torch.as_tensor(np.asarray(actions, dtype=np.float64)).reshape(
            self.vec.num_envs, self.n_robots, 2)
        if bool(torch.isnan(a).any()):
            raise ValueError("actions must not be NaN")
        self._actions = unit(a)

    def step_wait(self):
        vec, N = self.vec, self.n_robots
        obs, r, term, trunc, info = vec.step(self._actions)
        done_env = term | trunc
        r = r.to(torch.float64).clone()
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        if bool(done_env.any()):
            ospa = info["ospa"].to(torch.float64)
            r[done_env] -= self.ospa_weight * ospa[done_env]
            final = self._flat(obs)
            idx = torch.nonzero(done_env).reshape(-1)
            for b in idx.tolist():
                self.finished.append((float(ospa[b].mean()), int(vec.failures[b].sum())))
            for b in idx.tolist():
                for i in range(N):
                    k = b * N + i
                    infos[k]["terminal_observation"] = final[k]
                    infos[k]["TimeLimit.truncated"] = False
            obs = vec.reset_at(done_env)
        dones = np.repeat(done_env.cpu().numpy(), N)
        return self._flat(obs), r.reshape(-1).cpu().numpy().astype(np.float32), dones, infos

    def close(self) -> None:
        return None

    def seed(self, seed: int | None = None):
        if seed is not None:
            self._seed = int(seed)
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


@torch.no_grad()
def evaluate_net(net: DeepSetPolicyNet, scenario: str = "paper", *, num_envs: int = 16,
                 seed: int = 15000, **overrides: Any) -> dict:
    """Run ``net`` deterministically (unit actions) for one episode in each of ``num_envs``
    batched environments of ``seed``; returns per-env mean final OSPA (m) over robots and
    failures (numpy arrays) and their means."""
    vec = make_vec(num_envs, scenario, seed=seed, metrics="end", autoreset=False, **overrides)
    obs, _ = vec.reset(seed=seed)
    E, N = vec.num_envs, vec.n_robots
    sd = self_size(vec.config)
    net = net.eval()
    while True:
        flat = flat_inputs(vec, obs).reshape(E * N, -1)
        x = flat[:, :sd]
        nbr = flat[:, sd:sd + N * NEIGHBOUR_DIM].reshape(E * N, N, NEIGHBOUR_DIM)
        mask = flat[:, sd + N * NEIGHBOUR_DIM:] > 0.5
        a = unit(net(x, nbr, mask).to(torch.float64)).reshape(E, N, 2)
        obs, _, term, trunc, info = vec.step(a)
        done = term | trunc
        if bool(done.all()):
            ospa = info["ospa"].to(torch.float64).mean(dim=1).cpu().numpy()
            fails = vec.failures.sum(dim=1).cpu().numpy()
            return {"ospa": ospa, "failures": fails, "mean_ospa": float(ospa.mean()),
                    "mean_failures": float(fails.mean())}
        if bool(done.any()):  # a confidence stop: keep the ended envs' scores, run the rest
            raise ValueError("evaluate_net needs a fixed horizon (terminate_on_confidence "
                             "off)")


def evaluate_policy(policy, scenario: str = "paper", *, num_envs: int = 16,
                    seed: int = 15000, **overrides: Any) -> dict:
    """Run a policy of :mod:`agents` (``act(views, observations)``) in the same batched
    environments as :func:`evaluate_net`, through the bridge's per-robot views
    (:func:`hazard_search_env.vector.bridge.views`): the reference and the heuristics on the
    validation episodes of a learning curve.  Same return value as :func:`evaluate_net`."""
    from hazard_search_env.vector.bridge import views

    vec = make_vec(num_envs, scenario, seed=seed, metrics="end", autoreset=False, **overrides)
    obs, _ = vec.reset(seed=seed)
    E, N = vec.num_envs, vec.n_robots
    policy.reset(seed)
    while True:
        a = np.zeros((E, N, 2))
        o = obs.cpu().numpy()
        for b in range(E):
            vw = views(vec, b)
            acts = policy.act(vw, {ag: o[b, i] for i, ag in enumerate(vw)})
            a[b] = np.stack([acts[ag] for ag in vw])
        obs, _, term, trunc, info = vec.step(torch.as_tensor(a))
        done = term | trunc
        if bool(done.all()):
            ospa = info["ospa"].to(torch.float64).mean(dim=1).cpu().numpy()
            fails = vec.failures.sum(dim=1).cpu().numpy()
            return {"ospa": ospa, "failures": fails, "mean_ospa": float(ospa.mean()),
                    "mean_failures": float(fails.mean())}
        if bool(done.any()):
            raise ValueError("evaluate_policy needs a fixed horizon (terminate_on_confidence "
                             "off)")
