"""PPO from the imitation policy on the batched simulator, with an annealed cloning anchor.

Example::

    python -m baselines.train_rl --init models/learned_default --agent-steps 10000000 \\
        --out out/rl_paper

stable-baselines3's PPO over :class:`~agents.learned.vec_rl.LearnedFeatureVecEnv`: ``num_envs``
batched environments of ``--scenario`` (``belief=factored``), one parameter-shared slot per
robot.  The actor is the deep-set net of ``--init`` (:mod:`agents.learned.rl`), the critic a
second copy of it (its own features extractor, initialised from the clone too) with a 64-unit
value layer.  The first ``--critic-warmup`` rollouts train only the critic, so the first
policy updates use a value function fitted to the clone's returns.  A behaviour-cloning term
``coef * |mu_theta - mu_clone|^2`` (:class:`~agents.learned.rl.CloneTermOptimizer`) keeps the
actor near the clone; ``coef`` falls linearly from ``--bc-coef`` to 0 over the first
``--bc-anneal`` share of training.  The reward is the env's plus ``-ospa_weight`` times each
robot's own final OSPA at the last step (:mod:`agents.learned.vec_rl`), normalized by
``VecNormalize``.

Every ``--eval-every`` rollouts the deterministic policy (unit actions, as shipped) runs one
episode in each of ``--eval-envs`` batched validation environments of ``--eval-seed``, and the
curve (agent-steps, mean final OSPA with its 95% interval, failures, wall time) goes to
``curve.csv`` (``ospa`` is the score of ``--score``; ``own_ospa`` and ``team_ospa`` both); the
policy with the best validation score is kept.  Training uses seeds from
10000 up; validation seeds must not be the evaluation seeds (paper 5000-5039, ``large``
6000-6011) nor the reserved 9000-9999.

Writes into ``--out``: ``best/`` and ``final/`` model directories in the ``learned:`` format
(``meta.json`` holds the command, seeds, curve and wall time), ``curve.csv`` and SB3's
``progress.csv``.
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

import numpy as np
import torch

from agents.learned import LearnedPolicy

from .common import HelpFormatter, parse_overrides
from .progress import progress

__all__ = ["main", "build_parser", "check_seed"]

RESERVED = range(9000, 10000)
EVALUATION = {"paper": range(5000, 5040), "large": range(6000, 6012)}


def check_seed(name: str, seed: int, scenario: str) -> None:
    """Training and validation seeds are 10000 and up, so that they are never the evaluation
    seeds nor the reserved acceptance seeds."""
    if seed < 10000:
        raise ValueError(f"{name} must be >= 10000 (training and validation seeds; 9000-9999 "
                         f"are reserved, {EVALUATION.get(scenario, range(0))} evaluate "
                         f"{scenario!r}), got {seed}")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="hazard-search train-rl",
                                description=__doc__.split("\n")[0],
                                formatter_class=HelpFormatter)
    p.add_argument("--init", required=True, help="learned model directory to start from")
    p.add_argument("--out", default="out/rl",
                   help="output directory: writes best/ and final/ (learned: models), "
                        "curve.csv, progress.csv, summary.json")
    p.add_argument("--scenario", default="paper")
    p.add_argument("--config", nargs="*", default=[], metavar="KEY=VALUE",
                   help="config overrides on top of the scenario")
    p.add_argument("--agent-steps", type=int, default=10_000_000)
    p.add_argument("--num-envs", type=int, default=256, help="batched environments")
    p.add_argument("--n-steps", type=int, default=50, help="rollout steps per slot")
    p.add_argument("--batch-size", type=int, default=4096)
    p.add_argument("--epochs", type=int, default=4)
    p.add_argument("--lr", type=float, default=1e-4)
    p.add_argument("--gamma", type=float, default=0.995)
    p.add_argument("--gae-lambda", type=float, default=0.95)
    p.add_argument("--clip-range", type=float, default=0.1)
    p.add_argument("--log-std-init", type=float, default=-1.2)
    p.add_argument("--ospa-weight", type=float, default=2.0,
                   help="weight of each robot's final OSPA (m) in the last step's reward")
    p.add_argument("--score", choices=("own", "team"), default="own",
                   help="whose final OSPA scores an episode (reward term, validation, "
                        "selection): each robot's own map (paper) or the team belief (large)")
    p.add_argument("--anchor", default=None,
                   help="learned model the cloning term pulls towards (default: --init); a "
                        "run continued from an RL checkpoint can keep the clone as anchor")
    p.add_argument("--prior-agent-steps", type=int, default=0,
                   help="agent-steps already spent on --init by earlier RL stages: added to "
                        "the curve's agent_steps so a continued run's curve follows on")
    p.add_argument("--bc-coef", type=float, default=1.0, help="initial cloning-term weight")
    p.add_argument("--bc-anneal", type=float, default=0.5,
                   help="share of training over which the cloning weight falls to 0")
    p.add_argument("--critic-warmup", type=int, default=8,
                   help="rollouts that train only the critic")
    p.add_argument("--seed", type=int, default=10000, help="training seed (>= 10000)")
    p.add_argument("--eval-seed", type=int, default=15000, help="validation seed (>= 10000)")
    p.add_argument("--eval-envs", type=int, default=32)
    p.add_argument("--eval-every", type=int, default=10, help="rollouts between validations")
    return p


def _ci(x: np.ndarray) -> float:
    return float(1.96 * x.std(ddof=1) / np.sqrt(len(x))) if len(x) > 1 else 0.0


def main(argv: list[str] | None = None) -> dict:
    args = build_parser().parse_args(argv)  # --help needs no training extra
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.learned.rl import add_clone_term, init_from, policy_kwargs_for, to_net
    from agents.learned.vec_rl import LearnedFeatureVecEnv, evaluate_net

    check_seed("--seed", args.seed, args.scenario)
    check_seed("--eval-seed", args.eval_seed, args.scenario)
    if args.eval_seed == args.seed:
        raise ValueError("--eval-seed must differ from --seed")
    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    if args.prior_agent_steps < 0:
        raise ValueError(f"--prior-agent-steps must be >= 0, got {args.prior_agent_steps}")
    init = LearnedPolicy.load(args.init)
    anchor = LearnedPolicy.load(args.anchor) if args.anchor else init
    overrides = parse_overrides(args.config, scenario=args.scenario)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    base = LearnedFeatureVecEnv(args.num_envs, args.scenario, seed=args.seed,
                                ospa_weight=args.ospa_weight, score=args.score, **overrides)
    config = base.vec.config
    venv = VecNormalize(base, norm_obs=False, norm_reward=True, gamma=args.gamma)
    kwargs = policy_kwargs_for(init.net, base.k, args.log_std_init)
    kwargs["share_features_extractor"] = False
    model = PPO("MlpPolicy", venv, n_steps=args.n_steps, batch_size=args.batch_size,
                n_epochs=args.epochs, learning_rate=args.lr, gamma=args.gamma,
                gae_lambda=args.gae_lambda, clip_range=args.clip_range, seed=args.seed,
                policy_kwargs=kwargs, device="cpu", verbose=0)
    init_from(model, init.net)
    model.policy.vf_features_extractor.net.load_state_dict(init.net.state_dict())
    clone = add_clone_term(model, anchor.net, args.bc_coef)
    model.set_logger(configure(str(out), ["csv"]))
    pol = model.policy
    actor = [*pol.pi_features_extractor.parameters(), *pol.action_net.parameters(),
             pol.log_std]
    per_rollout = args.num_envs * base.n_robots * args.n_steps
    total_rollouts = max(1, -(-args.agent_steps // per_rollout))
    curve: list[dict] = []
    best = {"ospa": np.inf}
    t0 = time.perf_counter()
    eval_kw = dict(num_envs=args.eval_envs, seed=args.eval_seed, **overrides)

    def validate(rollout: int, steps: int, net) -> dict:
        res = evaluate_net(net, args.scenario, **eval_kw)
        key = "ospa" if args.score == "own" else "team_ospa"
        steps += args.prior_agent_steps
        row = {"rollout": rollout, "agent_steps": steps, "ospa": float(res[key].mean()),
               "ospa_ci95": _ci(res[key]), "own_ospa": res["mean_ospa"],
               "team_ospa": res["mean_team_ospa"], "failures": res["mean_failures"],
               "failures_ci95": _ci(res["failures"]), "bc_coef": clone.coef,
               "wall_seconds": time.perf_counter() - t0}
        curve.append(row)
        if row["ospa"] < best["ospa"]:
            best.update(ospa=row["ospa"], rollout=rollout, agent_steps=steps)
            LearnedPolicy(net, config=config, name=f"learned:{out / 'best'}").save(
                out / "best", meta={"stage": "rl", "agent_steps": steps,
                                    "validation_ospa": row["ospa"]})
        return row

    class Schedule(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.rollouts = 0

        def _on_rollout_start(self) -> None:
            frac = self.rollouts / total_rollouts
            anneal = max(args.bc_anneal, 1e-9)
            warm = self.rollouts < args.critic_warmup
            # the actor is frozen while the critic warms up: no cloning term then
            clone.coef = 0.0 if warm else args.bc_coef * max(0.0, 1.0 - frac / anneal)
            for prm in actor:
                prm.requires_grad_(not warm)

        def _on_rollout_end(self) -> None:
            self.rollouts += 1
            fin = base.finished
            base.finished = []
            if fin:
                last["ospa"] = float(np.mean([f[0] for f in fin]))
            tracker.advance(1, status=f"train OSPA {last['ospa']:.3f} m")
            if self.rollouts % args.eval_every == 0 or self.rollouts == total_rollouts:
                row = validate(self.rollouts, self.num_timesteps, to_net(self.model))
                print(f"rollout {self.rollouts}/{total_rollouts} agent-steps "
                      f"{self.num_timesteps:,}: validation OSPA {row['ospa']:.3f} "
                      f"+- {row['ospa_ci95']:.3f} m, failures {row['failures']:.2f}, "
                      f"bc {clone.coef:.3f}, {row['wall_seconds']:.0f} s", flush=True)

        def _on_step(self) -> bool:
            return True

    validate(0, 0, init.net)
    start = "continued stage's start" if args.prior_agent_steps else "clone"
    print(f"{start}: validation OSPA {curve[0]['ospa']:.3f} m", flush=True)
    last = {"ospa": float("nan")}
    with progress("PPO", total_rollouts, "rollouts") as tracker:
        model.learn(total_timesteps=total_rollouts * per_rollout, callback=Schedule(),
                    progress_bar=False)
    wall = time.perf_counter() - t0
    with open(out / "curve.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(curve[0]))
        w.writeheader()
        w.writerows(curve)
    meta = {"stage": "rl", "command": "python -m baselines.train_rl " + " ".join(argv or []),
            "args": vars(args), "init": str(args.init), "anchor": str(args.anchor or args.init),
            "agent_steps": model.num_timesteps + args.prior_agent_steps,
            "prior_agent_steps": args.prior_agent_steps,
            "wall_seconds": wall, "torch": torch.__version__, "train_seed": args.seed,
            "validation_seed": args.eval_seed, "validation_envs": args.eval_envs,
            "best_rollout": best.get("rollout"), "best_agent_steps": best.get("agent_steps"),
            "best_validation_ospa": best["ospa"], "curve": curve}
    final = LearnedPolicy(to_net(model), config=config, name=f"learned:{out / 'final'}")
    final.save(out / "final", meta=meta)
    best_policy = LearnedPolicy.load(out / "best")
    best_policy.save(out / "best", meta=meta | {"selected": "best validation OSPA"})
    (out / "summary.json").write_text(json.dumps(
        {k: v for k, v in meta.items() if k != "curve"}, indent=2, default=str))
    print(f"wrote {out} ({wall:.0f} s, {model.num_timesteps:,} agent-steps; best validation "
          f"OSPA {best['ospa']:.3f} m at {best.get('agent_steps')})")
    return meta


if __name__ == "__main__":
    from .cli import script_main

    raise SystemExit(script_main(main, "baselines.train_rl"))
