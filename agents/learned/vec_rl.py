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

import copy
from typing import Any

import numpy as np
import torch
from gymnasium import spaces

from hazard_search_env.vector.env import VecHazardSearchEnv, make_vec
from hazard_search_env.vector.metrics import episode_metrics
from hazard_search_env.vector.rows import local_rows
from hazard_search_env.vector.sb3_env import SharedSlotsVecEnv
from hazard_search_env.vector.update import event_update, quiet_update

from .batched import learned_features, neighbour_features
from .features import NEIGHBOUR_DIM, self_size
from .net import DeepSetPolicyNet
from .rl import split_flat

__all__ = ["LearnedFeatureVecEnv", "TeamBelief", "flat_inputs", "unit", "evaluate_net",
           "evaluate_policy"]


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


class TeamBelief:
    """The evaluation-only team target belief of every batched environment: a factored belief
    fed every working robot's reading at every step (the harness's ``team_ospa`` of
    :func:`baselines.common.run_episode`), with the batched simulator's own update functions.
    No policy sees it; in ``large``, where a robot's own map stays near its prior, its OSPA is
    the score.

    Call :meth:`update` after every ``vec.step`` (before any ``reset_at``) and :meth:`reset`
    for the environments that restart."""

    def __init__(self, vec: VecHazardSearchEnv) -> None:
        self.vec = vec
        spec = vec.spec
        self._pattern = spec.tensor(spec.target.pattern, torch.float64)
        self.P = vec.P[:, vec.n_robots].clone()  # the base's belief: the prior at reset
        self._scratch = torch.zeros(self.P.numel() + 1, dtype=self.P.dtype, device=vec.device)
        self._env_of = torch.arange(vec.num_envs, device=vec.device)[:, None].expand(
            vec.num_envs, vec.n_robots)

    def reset(self, idx: torch.Tensor) -> None:
        """Back to the prior in environments ``idx`` (bool mask or indices), after
        ``vec.reset_at(idx)``."""
        self.P[idx] = self.vec.P[idx, self.vec.n_robots]

    def update(self) -> None:
        """Incorporate the readings of the step just taken: no events, then the events in
        robot order (``z`` of working robots only, as the factored belief does)."""
        vec, spec = self.vec, self.vec.spec
        slot = (vec.t - 1).clamp(min=0, max=spec.max_cycles - 1)
        e = self._env_of[:, 0]
        q = vec.log_q[e, :, slot]  # (E, N, 2): where each robot sensed this step
        z = vec.log_z[e, :, slot]
        working = ~vec.last_failed
        rows = local_rows(spec.target, q, self._pattern)
        vals = rows.values.to(self.P.dtype)
        quiet = working & ~z
        quiet_update(self.P, self._scratch, self._env_of[quiet], rows.cells[quiet],
                     vals[quiet])
        ev = working & z
        if bool(ev.any()):
            event_update(self.P, spec.target, self._env_of[ev], rows.ix0[ev], rows.iy0[ev],
                         rows.cells[ev], vals[ev], 1.0 - vec.config.p_fp)

    def ospa(self, idx: torch.Tensor) -> np.ndarray:
        """The team estimate's OSPA (m) in environments ``idx`` (indices), ``(len(idx),)``."""
        vec = self.vec
        o, _, _ = episode_metrics(vec.config, self.P[idx][:, None], vec.targets[idx],
                                  vec.target_mask[idx])
        return o[:, 0]


class LearnedFeatureVecEnv(SharedSlotsVecEnv):
    """SB3 ``VecEnv`` of ``num_envs x N`` slots over :func:`~hazard_search_env.vector.make_vec`.

    Parameters
    ----------
    num_envs, scenario, seed, overrides
        As :func:`~hazard_search_env.vector.make_vec` (``metrics`` and ``autoreset`` are set
        here).
    ospa_weight : float
        Weight of the final-OSPA term of the last step's reward (>= 0).
    score : {"own", "team"}
        Whose final OSPA that term is: each robot's own map's (the paper world's score) or
        the :class:`TeamBelief`'s, the same for every robot of an environment (``large``).
    """

    def __init__(self, num_envs: int, scenario: str = "paper", *, seed: int = 10000,
                 ospa_weight: float = 1.0, score: str = "own", device: str = "cpu",
                 **overrides: Any) -> None:
        if not ospa_weight >= 0.0:
            raise ValueError(f"ospa_weight must be >= 0, got {ospa_weight!r}")
        if score not in ("own", "team"):
            raise ValueError(f"score must be 'own' or 'team', got {score!r}")
        self.ospa_weight = float(ospa_weight)
        self.score = score
        self.vec = make_vec(num_envs, scenario, device=device, seed=seed, metrics="end",
                            autoreset=False, **overrides)
        self.team = TeamBelief(self.vec) if score == "team" else None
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
        #: per finished episode: (final OSPA: the robots' mean or the team's, failures); the
        #: caller clears it
        self.finished: list[tuple[float, int]] = []

    def _flat(self, obs: torch.Tensor) -> np.ndarray:
        return flat_inputs(self.vec, obs).reshape(self.num_envs, -1).cpu().numpy()

    def reset(self) -> np.ndarray:
        obs, _ = self.vec.reset(seed=self._seed)
        if self.team is not None:
            self.team.reset(torch.ones(self.vec.num_envs, dtype=torch.bool))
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
        if self.team is not None:
            self.team.update()
        done_env = term | trunc
        r = r.to(torch.float64).clone()
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        if bool(done_env.any()):
            idx = torch.nonzero(done_env).reshape(-1)
            if self.team is None:
                ospa = info["ospa"].to(torch.float64)[idx]
            else:
                ospa = torch.as_tensor(self.team.ospa(idx))[:, None].expand(len(idx), N)
            r[idx] -= self.ospa_weight * ospa
            final = self._flat(obs)
            for k, b in enumerate(idx.tolist()):
                self.finished.append((float(ospa[k].mean()), int(vec.failures[b].sum())))
                for i in range(N):
                    k = b * N + i
                    infos[k]["terminal_observation"] = final[k]
                    infos[k]["TimeLimit.truncated"] = False
            obs = vec.reset_at(done_env)
            if self.team is not None:
                self.team.reset(done_env)
        dones = np.repeat(done_env.cpu().numpy(), N)
        return self._flat(obs), r.reshape(-1).cpu().numpy().astype(np.float32), dones, infos

    def seed(self, seed: int | None = None):
        if seed is not None:
            self._seed = int(seed)
        return [seed] * self.num_envs


def _scores(vec, info: dict, team: TeamBelief) -> dict:
    ospa = info["ospa"].to(torch.float64).mean(dim=1).cpu().numpy()
    team_ospa = team.ospa(torch.arange(vec.num_envs, device=vec.device))
    fails = vec.failures.sum(dim=1).cpu().numpy()
    return {"ospa": ospa, "team_ospa": team_ospa, "failures": fails,
            "mean_ospa": float(ospa.mean()), "mean_team_ospa": float(team_ospa.mean()),
            "mean_failures": float(fails.mean())}


def _episodes(act, scenario: str, num_envs: int, seed: int, overrides: dict) -> dict:
    """One fixed-horizon episode in each of ``num_envs`` batched environments of ``seed``,
    actions ``act(vec, obs) -> (E, N, 2)``; the scores of :func:`_scores`."""
    vec = make_vec(num_envs, scenario, seed=seed, metrics="end", autoreset=False, **overrides)
    if vec.config.terminate_on_confidence:
        raise ValueError("the batched evaluation needs a fixed horizon: "
                         "terminate_on_confidence must be off")
    obs, _ = vec.reset(seed=seed)
    team = TeamBelief(vec)
    while True:
        obs, _, term, trunc, info = vec.step(act(vec, obs))
        team.update()
        if bool((term | trunc).all()):
            return _scores(vec, info, team)


@torch.no_grad()
def evaluate_net(net: DeepSetPolicyNet, scenario: str = "paper", *, num_envs: int = 16,
                 seed: int = 15000, **overrides: Any) -> dict:
    """Run ``net`` deterministically (unit actions) for one episode in each of ``num_envs``
    batched environments of ``seed``; returns per env (numpy arrays) the robots' mean final
    OSPA (m, ``ospa``), the :class:`TeamBelief`'s (``team_ospa``) and the failures, and their
    means (``mean_*``)."""
    net = net.eval()

    def act(vec, obs):
        E, N = vec.num_envs, vec.n_robots
        x, nbr, mask = split_flat(flat_inputs(vec, obs).reshape(E * N, -1),
                                  self_size(vec.config), N)
        return unit(net(x, nbr, mask).to(torch.float64)).reshape(E, N, 2)

    return _episodes(act, scenario, num_envs, seed, overrides)


def evaluate_policy(policy, scenario: str = "paper", *, num_envs: int = 16,
                    seed: int = 15000, **overrides: Any) -> dict:
    """Run a policy of :mod:`agents` (``act(views, observations)``) in the same batched
    environments as :func:`evaluate_net`, through the bridge's per-robot views
    (:func:`hazard_search_env.vector.bridge.views`): the reference and the heuristics on the
    validation episodes of a learning curve.  Same return value as :func:`evaluate_net`.

    Each environment gets its own copy of ``policy`` (a policy keeps per-robot state keyed by
    the agent's name, such as the reference's planner mode, and the environments share those
    names), reset with ``seed``, so environment ``b``'s episode does not depend on the others."""
    from hazard_search_env.vector.bridge import views

    copies: list = []

    def act(vec, obs):
        if not copies:
            copies.extend(copy.deepcopy(policy) for _ in range(vec.num_envs))
            for c in copies:
                c.reset(seed)
        o = obs.cpu().numpy()
        a = np.zeros((vec.num_envs, vec.n_robots, 2))
        for b in range(vec.num_envs):
            vw = views(vec, b)
            acts = copies[b].act(vw, {ag: o[b, i] for i, ag in enumerate(vw)})
            a[b] = np.stack([acts[ag] for ag in vw])
        return torch.as_tensor(a)

    return _episodes(act, scenario, num_envs, seed, overrides)
