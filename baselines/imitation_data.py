"""Imitation data: episodes driven by the reference (or a learner mixed with it), every visited
robot-step labelled with the reference's action, saved as ``.npz`` next to its config.

One episode (:func:`rollout`) runs the env from ``reset(seed)``; at every step each robot's
inputs are the features of :mod:`agents.learned.features` (computed from its own view) and its
label is the action :class:`~agents.mi_gradient.MIGradientPolicy` takes on the same views (the
reference keeps its own critical-point mode along the visited states).  The robot then moves by
the reference's action with probability ``beta`` and by the learner's otherwise (DAgger's
mixture; ``beta = 1`` or no learner: plain behaviour cloning data).

A dataset (:func:`save_dataset`, :func:`load_dataset`) is a dict of arrays:

==========  ============  =====================================================================
key         shape         content
==========  ============  =====================================================================
``x``       (N, D)        self features (float32)
``nbr``     (N, K, 4)     neighbour rows, zero-padded (float32); ``K`` = largest team size - 1
``count``   (N,)          number of valid neighbour rows
``y``       (N, 2)        the reference's action (float32)
``explore`` (N,)          1 where the reference was in its critical-point (planner) mode
``seed``    (N,)          the episode's seed
``t``       (N,)          the step
``robot``   (N,)          the robot's index
``round``   (N,)          0 for the reference's own episodes, r for DAgger round r
==========  ============  =====================================================================
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from agents.learned import LearnedPolicy, unit_actions
from agents.learned.features import FeatureExtractor
from agents.mi_gradient import MIGradientPolicy
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.env.parallel import HazardSearchParallelEnv

__all__ = ["rollout", "rollout_job", "as_arrays", "save_dataset", "load_dataset", "concat", "KEYS"]

KEYS = ("x", "nbr", "count", "y", "explore", "seed", "t", "robot", "round")


def rollout(config: HazardSearchConfig, seed: int, learner: LearnedPolicy | None = None,
            beta: float = 1.0, round_: int = 0) -> tuple[dict, dict]:
    """One labelled episode; returns ``(data, summary)`` (``summary``: final OSPA, failures,
    the share of steps the learner drove, the number of labels)."""
    env = HazardSearchParallelEnv(config)
    expert = MIGradientPolicy()
    expert.reset(seed)
    rng = np.random.default_rng([int(seed), 7919])
    obs, infos = env.reset(seed=seed)
    feats = learner.features if learner is not None else FeatureExtractor()
    k_max = max(config.n_robots - 1, 0)
    rows: dict[str, list] = {k: [] for k in KEYS}
    driven = 0
    n = 0
    while env.agents:
        agents = list(obs)
        views = {a: env.view(a) for a in agents}
        labels = expert.act(views, obs)
        selfs, nbrs = [], []
        for a in agents:
            s, nb = feats(views[a], obs[a])
            selfs.append(s)
            nbrs.append(nb)
        actions = dict(labels)
        if learner is not None and beta < 1.0:
            mine = unit_actions(learner.predict(selfs, nbrs))
            use = rng.random(len(agents)) >= beta
            for i, a in enumerate(agents):
                if use[i]:
                    actions[a] = mine[i]
            driven += int(use.sum())
        for i, a in enumerate(agents):
            pad = np.zeros((k_max, nbrs[i].shape[1]), dtype=np.float32)
            pad[:len(nbrs[i])] = nbrs[i]
            rows["x"].append(selfs[i])
            rows["nbr"].append(pad)
            rows["count"].append(len(nbrs[i]))
            rows["y"].append(np.asarray(labels[a], dtype=np.float32))
            rows["explore"].append(expert.last_mode.get(a) == "explore")
            rows["seed"].append(seed)
            rows["t"].append(views[a].t)
            rows["robot"].append(views[a].index)
            rows["round"].append(round_)
            n += 1
        obs, _, _, _, infos = env.step(actions)
    data = as_arrays(rows, k_max)
    ospa = float(np.mean([infos[a]["ospa"] for a in env.possible_agents]))
    summary = {"seed": int(seed), "round": round_, "final_ospa": ospa,
               "failures": int(env.world.failures.sum()), "labels": n,
               "learner_share": driven / max(n, 1)}
    return data, summary


def as_arrays(rows: dict[str, list], k_max: int) -> dict:
    """The dataset's arrays (``KEYS``, the table above) from per-row lists."""
    n = len(rows["y"])
    return {
        "x": np.asarray(rows["x"], dtype=np.float32),
        "nbr": np.asarray(rows["nbr"], dtype=np.float32).reshape(n, k_max, -1),
        "count": np.asarray(rows["count"], dtype=np.int16),
        "y": np.asarray(rows["y"], dtype=np.float32),
        "explore": np.asarray(rows["explore"], dtype=bool),
        "seed": np.asarray(rows["seed"], dtype=np.int32),
        "t": np.asarray(rows["t"], dtype=np.int16),
        "robot": np.asarray(rows["robot"], dtype=np.int16),
        "round": np.asarray(rows["round"], dtype=np.int16),
    }


def rollout_job(args: tuple) -> tuple[dict, dict]:
    """A picklable job for a process pool: ``(config_dict, seed, learner_dir | None, beta,
    round)``."""
    config_dict, seed, learner_dir, beta, round_ = args
    import torch

    torch.set_num_threads(1)
    learner = LearnedPolicy.load(learner_dir) if learner_dir else None
    return rollout(HazardSearchConfig.from_dict(config_dict), seed, learner, beta, round_)


def concat(parts: list[dict]) -> dict:
    """One dataset from several (neighbour rows padded to the largest ``K``)."""
    parts = [p for p in parts if len(p["y"])]
    if not parts:
        raise ValueError("no data")
    k = max(p["nbr"].shape[1] for p in parts)
    out = {}
    for key in KEYS:
        if key == "nbr":
            arrs = []
            for p in parts:
                a = p["nbr"]
                if a.shape[1] < k:
                    a = np.concatenate([a, np.zeros((a.shape[0], k - a.shape[1], a.shape[2]),
                                                    dtype=a.dtype)], axis=1)
                arrs.append(a)
            out[key] = np.concatenate(arrs)
        else:
            out[key] = np.concatenate([p[key] for p in parts])
    return out


def save_dataset(path: str | Path, data: dict, config: HazardSearchConfig) -> Path:
    """``path`` (``.npz``, compressed) and ``config.json`` beside it (the config it came
    from)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **data)
    (path.parent / "config.json").write_text(json.dumps(config.to_dict(), indent=2) + "\n")
    return path


def load_dataset(path: str | Path) -> dict:
    """The arrays of a dataset written by :func:`save_dataset`."""
    with np.load(path) as z:
        return {k: z[k] for k in KEYS}
