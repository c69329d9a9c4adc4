"""RLlib on a local Ray: train the parameter-shared PPO policy for a few iterations on the paper
scenario (``baselines.train_rllib``), restore the checkpoint as a policy of ``agents/`` and run
one evaluation episode through the same harness as every other policy.

Needs the ``rllib`` extra in its own venv (it pins gymnasium 1.2.2): ``make venv-rllib``, then,
from the repository root::

    .venv-rllib/bin/python -m examples.rllib_local --iterations 2 --out out/rllib_example

``--checkpoint DIR`` skips the training and evaluates a directory written before.  A checkpoint
is trusted input: Ray unpickles it (``docs/security.md``).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--iterations", type=int, default=2)
    p.add_argument("--out", default="out/rllib_example")
    p.add_argument("--checkpoint", default=None, help="evaluate this directory, no training")
    p.add_argument("--steps", type=int, default=25, help="steps of the evaluation episode")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)

    from agents.rllib import RLlibPolicy
    from baselines import train_rllib
    from baselines.common import run_episode
    from hazard_search_env.core.config import HazardSearchConfig

    out = Path(args.checkpoint) if args.checkpoint else train_rllib.main(
        ["--quick", "--iterations", str(args.iterations), "--num-cpus", "2",
         "--env-runners", "1", "--seed", str(args.seed), "--out", args.out])
    policy = RLlibPolicy.load(out)
    config = policy.config if policy.config is not None else HazardSearchConfig()
    result, _ = run_episode(config, policy, seed=args.seed, steps=args.steps)
    summary = {"policy": result.policy, "steps": result.steps,
               "final_ospa": round(float(result.ospa[-1].mean()), 3),
               "failures": result.failures}
    print(summary)
    return summary


if __name__ == "__main__":
    main()
