"""RL fine-tuning of a learned (imitation) policy with PPO (stable-baselines3), from its weights.

Example::

    python -m baselines.finetune_learned --init models/learned_default --total-timesteps 50000 \\
        --out out/learned_ft

Every robot of every env copy is one slot of :class:`~agents.ppo.ParallelEnvVecEnv` over
:class:`~agents.learned.rl.FeatureObsEnv` (observations: the learned policy's inputs), so one
shared PPO actor (the deep-set net of ``--init``, :mod:`agents.learned.rl`) acts for all robots;
the critic is a 64-unit layer on the same features.  The reward is the env's (each robot's
expected information gain minus the failure penalty), normalized by ``VecNormalize``
(rewards only: the net standardizes its inputs with its own frozen statistics).  Training worlds
use seeds from ``--seed`` (default 10000) plus ``seed_offset`` 2,000,000.

Writes into ``--out`` a model directory of the learned policy (``config.json``, ``net.json``,
``weights.pt``, ``normalization.npz``, ``meta.json``), evaluable as ``learned:DIR``, and
``progress.csv`` (SB3's log).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from agents.learned import LearnedPolicy
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.env.parallel import HazardSearchParallelEnv

from .common import HelpFormatter, add_env_options, parse_overrides

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="hazard-search finetune-learned", description=__doc__.split("\n")[0],
        formatter_class=HelpFormatter,
        epilog="writes into --out: config.json, net.json, weights.pt, normalization.npz, "
               "meta.json, progress.csv (a learned:DIR model)")
    p.add_argument("--init", required=True, help="learned model directory to start from")
    p.add_argument("--out", default="out/learned_ft", help="output directory")
    p.add_argument("--total-timesteps", type=int, default=50_000, help="agent-steps")
    p.add_argument("--seed", type=int, default=10000)
    p.add_argument("--n-envs", type=int, default=1, help="env copies (robots per copy: slots)")
    p.add_argument("--workers", type=int, default=1,
                   help="processes stepping the env copies (SubprocParallelVecEnv; 1: in "
                        "process); at most --n-envs")
    p.add_argument("--n-steps", type=int, default=200, help="rollout steps per slot")
    p.add_argument("--bc-coef", type=float, default=0.0,
                   help="weight of the behaviour-cloning term |mu - mu_clone|^2 that keeps PPO "
                        "near the clone it starts from (0: plain PPO)")
    p.add_argument("--lr", type=float, default=3e-5)
    p.add_argument("--epochs", type=int, default=4)
    p.add_argument("--batch-size", type=int, default=200)
    p.add_argument("--log-std-init", type=float, default=-1.2,
                   help="initial log std of the Gaussian (small: stay near the clone)")
    add_env_options(p, scenario_default=None,
                    scenario_help="the preset the env config starts from (default: the "
                                  "model's training config); --config overrides apply on top")
    return p


def main(argv: list[str] | None = None) -> LearnedPolicy:
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from agents.learned.rl import (
        FeatureObsEnv,
        add_clone_term,
        init_from,
        policy_kwargs_for,
        to_net,
    )
    from agents.vec_env import ParallelEnvVecEnv

    args = build_parser().parse_args(argv)
    torch.set_num_threads(1)
    init = LearnedPolicy.load(args.init)
    config = init.config
    if args.scenario is not None:
        config = HazardSearchConfig.from_scenario(
            args.scenario, **parse_overrides(args.config, scenario=args.scenario))
    elif args.config:
        config = config.replace(**parse_overrides(args.config))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fns = [lambda: FeatureObsEnv(HazardSearchParallelEnv(config)) for _ in range(args.n_envs)]
    if args.workers > 1:  # the same slots and seeds, stepped in worker processes
        from agents.subproc import SubprocParallelVecEnv

        venv = SubprocParallelVecEnv(fns, seed_offset=2_000_000, workers=args.workers)
    else:
        venv = ParallelEnvVecEnv(fns, seed_offset=2_000_000)
    venv = VecNormalize(VecMonitor(venv), norm_obs=False, norm_reward=True, gamma=0.99)
    k = max(config.n_robots - 1, 0)
    model = PPO("MlpPolicy", venv, n_steps=args.n_steps, batch_size=args.batch_size,
                n_epochs=args.epochs, learning_rate=args.lr, gamma=0.99, seed=args.seed,
                policy_kwargs=policy_kwargs_for(init.net, k, args.log_std_init), device="cpu",
                verbose=0)
    init_from(model, init.net)
    add_clone_term(model, init.net, args.bc_coef)
    model.set_logger(configure(str(out), ["csv"]))
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.total_timesteps, progress_bar=False)
    venv.close()
    policy = LearnedPolicy(to_net(model), config=config, name=f"learned:{out}")
    meta = {"command": "python -m baselines.finetune_learned " + " ".join(argv or []),
            "args": vars(args), "init": str(args.init), "agent_steps": model.num_timesteps,
            "wall_seconds": time.perf_counter() - t0, "torch": torch.__version__}
    policy.save(out, meta=meta)
    print(f"wrote {out} ({meta['wall_seconds']:.0f} s, {model.num_timesteps} agent-steps)")
    return policy


if __name__ == "__main__":
    from .cli import script_main

    raise SystemExit(script_main(main, "baselines.finetune_learned"))
