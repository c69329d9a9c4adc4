"""Imitation data from the batched simulator: the learner's (or the reference's) rollouts in
``num_envs`` batched environments, every robot-step labelled by the reference through the
bridge.

:func:`rollout_vec` is :func:`baselines.imitation_data.rollout` for a batch: environment ``b``
of :class:`~hazard_search_env.vector.env.VecHazardSearchEnv` (``belief="factored"``, the same
model as the ``ParallelEnv``'s, ``tests/test_vector_replay.py``) hands its per-robot views to its
own :class:`~agents.mi_gradient.MIGradientPolicy` (:func:`hazard_search_env.vector.bridge.views`,
with each belief's log of readings), whose actions are the labels; the learner's inputs are
computed for every robot at once from the batched state (:mod:`agents.learned.batched`, equal to
those from the views, ``tests/test_vector_bridge.py``).  A robot moves by the reference's action
with probability ``beta`` and by the learner's (unit length, as shipped) otherwise: DAgger's
mixture.  The rows have the layout of :mod:`baselines.imitation_data` (``KEYS``); an episode's
``seed`` is ``1000 * seed + b``, unique per environment, so validation splits hold whole
episodes.

The reference's decisions and the bridge dominate the cost, and both grow with the readings
the beliefs hold: in ``large`` (32 robots) one environment's views took 0.03 s of CPU at step 1
and 0.08-0.13 s at steps 280-289 (0.53 s before ``node_log`` became incremental), the
reference's decisions 0.24 s and 0.9 s, against a few milliseconds per environment for the
batched step.
This buys the learner's state distribution at scale, not speed.
"""

from __future__ import annotations

import numpy as np
import torch

from agents.learned import LearnedPolicy
from agents.learned.features import self_size
from agents.learned.rl import split_flat
from agents.learned.vec_rl import TeamBelief, flat_inputs, unit
from agents.mi_gradient import MIGradientPolicy
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.vector.bridge import views
from hazard_search_env.vector.env import VecHazardSearchEnv

from .imitation_data import KEYS, as_arrays

__all__ = ["rollout_vec", "episode_id"]


def episode_id(seed: int, b: int) -> int:
    """The dataset's ``seed`` of environment ``b`` of a batch of ``seed``."""
    return 1000 * int(seed) + int(b)


def rollout_vec(config: HazardSearchConfig, seed: int, num_envs: int,
                learner: LearnedPolicy | None = None, beta: float = 1.0,
                round_: int = 0) -> tuple[dict, list[dict]]:
    """One labelled episode in each of ``num_envs`` batched environments of ``seed``; returns
    ``(data, summaries)`` (one summary per environment: final OSPA of the robots' own maps and
    of the team belief, failures, the share of robot-steps the learner drove, labels).

    ``config`` must use the factored belief (the batched simulator's) and a fixed horizon."""
    if config.belief != "factored":
        raise ValueError(f"belief must be 'factored' for batched imitation data, got "
                         f"{config.belief!r}")
    if config.terminate_on_confidence:
        raise ValueError("batched imitation data needs a fixed horizon: "
                         "terminate_on_confidence must be off")
    if not 1000 > num_envs >= 1:
        raise ValueError(f"num_envs must be in [1, 999], got {num_envs}")
    if not 0.0 <= beta <= 1.0:
        raise ValueError(f"beta must be in [0, 1], got {beta}")
    vec = VecHazardSearchEnv(config, num_envs, metrics="end", autoreset=False)
    obs, _ = vec.reset(seed=seed)
    team = TeamBelief(vec)
    E, N = vec.num_envs, vec.n_robots
    experts = [MIGradientPolicy() for _ in range(E)]
    for b, ex in enumerate(experts):
        ex.reset(episode_id(seed, b))
    rng = np.random.default_rng([int(seed), 7919, int(round_)])
    net = learner.net.eval() if learner is not None else None
    k_max = max(N - 1, 0)
    D = self_size(vec.config)
    rows: dict[str, list] = {k: [] for k in KEYS}
    driven = np.zeros(E)
    t = 0
    while True:
        o = obs.cpu().numpy()
        flat = flat_inputs(vec, obs)  # (E, N, D + N * 4 + N): x, rows, mask (float32)
        xs, nb, mask = split_flat(flat.reshape(E * N, -1), D, N)
        x = xs.reshape(E, N, D).cpu().numpy()
        nbr_rows = nb.reshape(E, N, N, -1).cpu().numpy()
        known = mask.reshape(E, N, N).cpu().numpy()
        labels = np.zeros((E, N, 2))
        explore = np.zeros((E, N), dtype=bool)
        for b in range(E):
            vw = views(vec, b)
            acts = experts[b].act(vw, {ag: o[b, i] for i, ag in enumerate(vw)})
            for i, ag in enumerate(vw):
                labels[b, i] = acts[ag]
                explore[b, i] = experts[b].last_mode.get(ag) == "explore"
        actions = labels.copy()
        if net is not None and beta < 1.0:
            with torch.no_grad():
                mine = unit(net(xs, nb, mask).to(torch.float64)).reshape(E, N, 2).numpy()
            use = rng.random((E, N)) >= beta
            actions[use] = mine[use]
            driven += use.sum(axis=1)
        for b in range(E):
            for i in range(N):
                pad = np.zeros((k_max, nbr_rows.shape[-1]), dtype=np.float32)
                mine_rows = nbr_rows[b, i][known[b, i]]  # index order, as the views give them
                pad[:len(mine_rows)] = mine_rows
                rows["x"].append(x[b, i])
                rows["nbr"].append(pad)
                rows["count"].append(len(mine_rows))
                rows["y"].append(labels[b, i].astype(np.float32))
                rows["explore"].append(explore[b, i])
                rows["seed"].append(episode_id(seed, b))
                rows["t"].append(t)
                rows["robot"].append(i)
                rows["round"].append(round_)
        obs, _, term, trunc, info = vec.step(torch.as_tensor(actions))
        team.update()
        t += 1
        if bool((term | trunc).all()):
            break
    data = as_arrays(rows, k_max)
    ospa = info["ospa"].to(torch.float64).mean(dim=1).cpu().numpy()
    team_ospa = team.ospa(torch.arange(E, device=vec.device))
    fails = vec.failures.sum(dim=1).cpu().numpy()
    summaries = [{"seed": episode_id(seed, b), "round": round_, "final_ospa": float(ospa[b]),
                  "team_final_ospa": float(team_ospa[b]), "failures": int(fails[b]),
                  "labels": t * N, "learner_share": float(driven[b] / max(t * N, 1))}
                 for b in range(E)]
    return data, summaries
