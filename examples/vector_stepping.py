"""The batched simulator: ``num_envs`` episodes stepped together in torch.

``hazard_search_env.vector.make_vec`` builds ``num_envs`` copies of a scenario with the
factored belief (the same model as the ``ParallelEnv`` under ``belief="factored"``); every
tensor has the environment index first.  From the repository root::

    python -m examples.vector_stepping --num-envs 8 --steps 50

needs torch (the ``train`` extra; the Makefile's venv has it).  Full notes: ``docs/vector.md``.
"""

from __future__ import annotations

import argparse

import torch

from hazard_search_env.vector import make_vec


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--steps", type=int, default=50)
    p.add_argument("--scenario", default="paper")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)

    env = make_vec(args.num_envs, args.scenario, seed=args.seed, metrics="every")
    obs, infos = env.reset(seed=args.seed)  # obs: (E, N, obs_dim), the single env's layout
    E, N = args.num_envs, env.n_robots
    gen = torch.Generator().manual_seed(args.seed)
    total = torch.zeros(E, dtype=torch.float64)
    for _ in range(args.steps):
        actions = torch.rand((E, N, 2), generator=gen, dtype=torch.float64) * 2 - 1
        obs, rewards, terminated, truncated, infos = env.step(actions)  # rewards: (E, N)
        total += rewards.sum(dim=1).double()
    summary = {"obs_shape": tuple(obs.shape), "obs_dtype": str(obs.dtype),
               "channels": list(env.observation_layout),
               "reward_per_env": [round(float(x), 4) for x in total],
               "mean_ospa": float(infos["ospa"].double().nanmean()),
               "failures": int(infos["failures"].sum())}
    print(summary)
    return summary


if __name__ == "__main__":
    main()
