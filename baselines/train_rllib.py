"""Train multi-agent PPO with Ray RLlib (new API stack, one shared policy) on ``hazard_search_v0``.

Example (a local Ray started and stopped by the script)::

    hazard-search train-rllib --iterations 50 --env-runners 2 --out out/rllib

On a cluster, unchanged but for the address (``ray start --head`` on the head node, ``ray start
--address HEAD:6379`` on the others, then on the head)::

    hazard-search train-rllib --address auto --env-runners 16 --out out/rllib

Every robot is an agent of RLlib's ``ParallelPettingZooEnv`` and all of them map to the one
module ``shared`` (parameter sharing).  With ``--address`` the project's packages are shipped to
the cluster (``runtime_env`` ``py_modules``); its nodes need the dependencies (``pip install -e
".[rllib]" -c constraints-rllib.txt``).  Ray's usage reporting is off (``RAY_USAGE_STATS_ENABLED
=0``) unless the environment says otherwise.

Writes into ``--out``: ``checkpoint/`` (``Algorithm.save_to_path``; evaluate it with
``hazard-search evaluate --policies rllib:OUT``), ``config.json`` (the env config),
``progress.csv`` (one row per iteration) and ``meta.json``.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
from pathlib import Path

from hazard_search_env.core.config import HazardSearchConfig

from .common import QUICK, HelpFormatter, add_env_options, parse_overrides
from .ray_cluster import init_ray

os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description="Train multi-agent PPO (Ray RLlib, new API stack, one shared policy).",
        epilog="Writes OUT/checkpoint/, OUT/config.json, OUT/progress.csv, OUT/meta.json; "
               "evaluate with: hazard-search evaluate --policies rllib:OUT",
        formatter_class=HelpFormatter)
    p.add_argument("--iterations", type=int, default=20, help="training iterations")
    p.add_argument("--seed", type=int, default=0, help="RLlib's seed (modules, env runners)")
    p.add_argument("--out", default="out/rllib", help="output directory")
    add_env_options(p)
    p.add_argument("--quick", action="store_true",
                   help="the evaluation harness's tiny --quick world, 25-step episodes, small "
                        "batches (for tests)")
    p.add_argument("--address", default=None,
                   help="Ray cluster address (e.g. 'auto' or HEAD:6379); default: start a local "
                        "Ray for this run")
    p.add_argument("--num-cpus", type=int, default=None,
                   help="CPUs of the local Ray (ignored with --address); default: all")
    p.add_argument("--env-runners", type=int, default=0,
                   help="remote env runners (0: sample in the driver's own runner)")
    p.add_argument("--envs-per-runner", type=int, default=1, help="env copies per runner")
    p.add_argument("--train-batch-size", type=int, default=2000,
                   help="env steps per training iteration (per learner)")
    p.add_argument("--minibatch-size", type=int, default=256, help="PPO minibatch size")
    p.add_argument("--epochs", type=int, default=5, help="epochs over each batch")
    p.add_argument("--lr", type=float, default=3e-4, help="learning rate")
    p.add_argument("--gamma", type=float, default=0.99, help="discount factor")
    p.add_argument("--hidden", type=int, nargs="*", default=[128, 128], metavar="N",
                   help="hidden layer sizes of the policy and value MLPs")
    p.add_argument("--checkpoint-every", type=int, default=0,
                   help="also save the checkpoint every N iterations (0: only at the end)")
    return p


def env_config(args) -> HazardSearchConfig:
    scenario = getattr(args, "scenario", "paper")
    overrides = parse_overrides(args.config, scenario=scenario)
    if args.quick:
        overrides = {**QUICK, "max_cycles": 25, **overrides}
    config = HazardSearchConfig.from_scenario(scenario, **overrides)
    return config.replace(metrics_every=config.max_cycles)  # OSPA at the last step only


def algorithm_config(args, config: HazardSearchConfig):
    """The RLlib ``PPOConfig``: the registered env, one shared module, the runners."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    from agents.rllib import MODULE_ID, register, shared_policy

    batch = 200 if args.quick else args.train_batch_size
    minibatch = min(args.minibatch_size, batch)
    return (
        PPOConfig()
        .api_stack(enable_rl_module_and_learner=True, enable_env_runner_and_connector_v2=True)
        .environment(register(), env_config=config.to_dict())
        .framework("torch")
        .env_runners(num_env_runners=args.env_runners,
                     num_envs_per_env_runner=args.envs_per_runner,
                     rollout_fragment_length="auto")
        .multi_agent(policies={MODULE_ID}, policy_mapping_fn=shared_policy)
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={
            MODULE_ID: RLModuleSpec(model_config=DefaultModelConfig(
                fcnet_hiddens=list(args.hidden), fcnet_activation="relu",
                vf_share_layers=False))}))
        .training(train_batch_size_per_learner=batch, minibatch_size=minibatch,
                  num_epochs=2 if args.quick else args.epochs, lr=args.lr, gamma=args.gamma)
        .debugging(seed=args.seed, log_level="ERROR")
    )


def _result_row(it: int, result: dict, t0: float) -> dict:
    runners = result.get("env_runners", {})
    return {
        "iteration": it,
        "env_steps": int(result.get("num_env_steps_sampled_lifetime",
                                    runners.get("num_env_steps_sampled_lifetime", 0))),
        "episode_return_mean": runners.get("episode_return_mean", ""),
        "episode_len_mean": runners.get("episode_len_mean", ""),
        "wall_s": round(time.perf_counter() - t0, 2),
    }


def train(args) -> Path:
    import ray

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    config = env_config(args)
    started = init_ray(args.address, args.num_cpus)
    t0 = time.perf_counter()
    rows: list[dict] = []
    try:
        algo = algorithm_config(args, config).build_algo()
        ckpt = out / "checkpoint"
        for it in range(1, args.iterations + 1):
            rows.append(_result_row(it, algo.train(), t0))
            r = rows[-1]
            ret = r["episode_return_mean"]
            print(f"iteration {it}/{args.iterations}: {r['env_steps']} env steps, "
                  f"episode return {ret:.3f}" if isinstance(ret, float) else
                  f"iteration {it}/{args.iterations}: {r['env_steps']} env steps", flush=True)
            if args.checkpoint_every and it % args.checkpoint_every == 0:
                algo.save_to_path(ckpt.resolve())
        algo.save_to_path(ckpt.resolve())
        algo.stop()
    finally:
        if started:
            ray.shutdown()
    wall = time.perf_counter() - t0
    (out / "config.json").write_text(json.dumps(config.to_dict(), indent=2) + "\n")
    if rows:
        with open(out / "progress.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    from importlib.metadata import version

    meta = {"args": vars(args), "iterations": args.iterations, "wall_time_s": round(wall, 1),
            "command": "hazard-search train-rllib " + " ".join(sys.argv[1:]),
            "versions": {k: version(k) for k in ("ray", "torch", "gymnasium", "pettingzoo")}}
    (out / "meta.json").write_text(json.dumps(meta, indent=2, default=str) + "\n")
    print(f"wrote {ckpt}/, {out / 'config.json'}, {out / 'progress.csv'}, {out / 'meta.json'} "
          f"({wall:.0f} s); evaluate with: hazard-search evaluate --policies rllib:{out}")
    return out


def main(argv: list[str] | None = None) -> Path:
    args = build_parser().parse_args(argv)
    if args.iterations < 1:
        raise SystemExit(f"--iterations must be >= 1, got {args.iterations}")
    try:
        import ray  # noqa: F401
    except ImportError as err:
        raise SystemExit("train-rllib needs Ray RLlib: pip install torch==2.13.0, then "
                         "pip install -e '.[rllib]' -c constraints-rllib.txt "
                         "(or: make test-rllib builds .venv-rllib)") from err
    return train(args)


if __name__ == "__main__":
    from .cli import script_main

    raise SystemExit(script_main(main, "baselines.train_rllib"))
