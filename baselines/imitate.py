"""Learn a decentralized policy by imitating the reference: dataset, behaviour cloning, DAgger.

Example (what ``models/learned_default`` was trained with is in its ``meta.json``)::

    python -m baselines.imitate --expert-episodes 40 --dagger-rounds 3 --dagger-episodes 16 \\
        --out out/learned

1. **Dataset**: the reference (:class:`~agents.mi_gradient.MIGradientPolicy`) runs episodes on
   seeds ``S, S+1, ...`` (``--seed``, default 10000: apart from the README's evaluation seeds
   0..19) in ``--workers`` processes; every robot-step is recorded with its inputs and the
   reference's action (:mod:`baselines.imitation_data`), saved as ``DIR/data/round_0.npz`` with
   the config beside it.
2. **Behaviour cloning** (:mod:`baselines.behaviour_cloning`): torch on one CPU thread, seeded;
   whole episodes held out for validation.
   With ``--init DIR --expert-beta B`` (``B < 1``) the model ``DIR`` drives a share ``1 - B``
   of those robot-steps: the first dataset is then a DAgger round from the model you start
   from (its states, the reference's labels).
3. **DAgger**: round ``r`` rolls out the learner mixed with the reference (the reference drives a
   robot-step with probability ``beta0 * decay^(r-1)``), labels every visited state with the
   reference's action on the same views, adds them to the data, and continues training on the
   aggregate.  After each fit the learner is evaluated on ``--eval-seeds`` training-range seeds
   (``S + 5000 ...``), never the README's.

``--sim vector`` runs the episodes of every phase in batches of ``--batch-envs`` environments
of the batched simulator (``belief=factored``), labelled by the reference through the bridge
(:mod:`baselines.imitation_vec`); ``--init DIR`` fine-tunes a shipped model instead of fitting
a new net (for example a DAgger stage in ``large`` from the paper world's clone)::

    python -m baselines.imitate --scenario large --sim vector --init models/learned_default \
        --expert-episodes 8 --dagger-rounds 2 --dagger-episodes 8 --out out/learned_large

Writes into ``DIR``: the model (``config.json``, ``net.json``, ``weights.pt``,
``normalization.npz``, ``meta.json`` with the commands, seeds, label counts, wall times and
curves), ``curves.csv`` (per epoch), ``rounds.csv`` (per round), ``learning_curve.png``,
``data/round_R.npz``, and each round's model in ``rounds/round_R/``.  ``--quick`` is a tiny run
for tests.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import torch
from rich.console import Console

from agents.learned import LearnedPolicy
from agents.mi_gradient import MIGradientPolicy
from hazard_search_env.core.config import HazardSearchConfig

from .behaviour_cloning import TrainSettings, split_by_seed, train
from .common import QUICK, HelpFormatter, add_env_options, parse_overrides, run_episode
from .imitation_data import concat, load_dataset, rollout_job, save_dataset
from .progress import progress

__all__ = ["main", "build_parser", "collect", "evaluate_learner"]

#: Offsets of the seed ranges used by each phase, relative to ``--seed``.
DAGGER_SEED_OFFSET = 1000
EVAL_SEED_OFFSET = 5000


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="hazard-search imitate", description=__doc__.split("\n")[0],
        formatter_class=HelpFormatter,
        epilog="writes into --out: config.json, net.json, weights.pt, normalization.npz, "
               "meta.json (the training report), curves.csv, rounds.csv, learning_curve.png, "
               "data/round_R.npz (+ data/config.json), rounds/round_R/ (each round's model); "
               "evaluate the model with `hazard-search evaluate --policies learned:DIR`")
    p.add_argument("--out", default="out/learned", help="output (model) directory")
    p.add_argument("--seed", type=int, default=10000,
                   help="first training seed and the torch seed (keep off 0..19 and 9000..9999)")
    p.add_argument("--expert-episodes", type=int, default=40,
                   help="episodes driven by the reference")
    p.add_argument("--expert-beta", type=float, default=1.0,
                   help="share of robot-steps the reference drives in those first episodes; "
                        "below 1 the --init model drives the rest (a DAgger round from the "
                        "model you start from, labelled by the reference all the same)")
    p.add_argument("--dagger-rounds", type=int, default=3, help="DAgger rounds after BC")
    p.add_argument("--dagger-episodes", type=int, default=16, help="episodes per DAgger round")
    p.add_argument("--beta0", type=float, default=0.5,
                   help="share of robot-steps the reference drives in round 1")
    p.add_argument("--beta-decay", type=float, default=0.5, help="beta's factor per round")
    p.add_argument("--epochs", type=int, default=12, help="epochs of the first fit")
    p.add_argument("--round-epochs", type=int, default=6, help="epochs after each round")
    p.add_argument("--hidden", type=int, nargs="+", default=[256, 256],
                   help="widths of the self MLP")
    p.add_argument("--weight-decay", type=float, default=1e-5)
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--val-share", type=float, default=0.1, help="share of episodes held out")
    p.add_argument("--no-augment", action="store_true",
                   help="no x <-> y reflection of samples (on by default in square worlds)")
    p.add_argument("--eval-seeds", type=int, default=4,
                   help="training-range seeds to evaluate the learner on after each fit")
    p.add_argument("--steps", type=int, default=None, help="episode length (max_cycles)")
    p.add_argument("--workers", type=int, default=1, help="processes for the rollouts")
    p.add_argument("--sim", choices=("parallel", "vector"), default="parallel",
                   help="where the labelled episodes run: one ParallelEnv per episode, or "
                        "batches of --batch-envs environments of the batched simulator "
                        "(belief=factored), labelled through the bridge "
                        "(baselines.imitation_vec)")
    p.add_argument("--batch-envs", type=int, default=8,
                   help="environments per batch with --sim vector (episode counts are "
                        "rounded up to whole batches)")
    p.add_argument("--init", default=None,
                   help="a learned model to continue from (its net, normalization included) "
                        "instead of a new net: the first fit fine-tunes it")
    p.add_argument("--data", nargs="*", default=[],
                   help="existing .npz datasets to start from instead of new expert episodes")
    add_env_options(p)
    p.add_argument("--quick", action="store_true",
                   help="tiny world, 2 + 1 episodes of 15 steps, 2 epochs (tests)")
    return p


def _log_episode(console: Console, summary: dict) -> None:
    """One line per episode where no progress bar is drawn (a log file)."""
    if not console.is_terminal:
        console.print(f"  seed {summary['seed']}: {summary['labels']} labels, final OSPA "
                      f"{summary['final_ospa']:.2f} m, {summary['failures']} failures, learner "
                      f"share {summary['learner_share']:.2f}", markup=False, highlight=False)


def collect_vec(config: HazardSearchConfig, seeds: list[int], learner_dir: str | None,
                beta: float, round_: int, batch_envs: int, console: Console
                ) -> tuple[dict, list[dict]]:
    """Labelled episodes in the batched simulator: one batch of ``batch_envs`` environments
    per seed of ``seeds``; the data and the summaries (episode ids ``1000 * seed + b``)."""
    from .imitation_vec import rollout_vec

    learner = LearnedPolicy.load(learner_dir) if learner_dir else None
    parts, summaries = [], []
    with progress(f"round {round_}", len(seeds), "batches", console) as prog:
        for s in seeds:
            data, summ = rollout_vec(config, int(s), batch_envs, learner, beta, round_)
            parts.append(data)
            summaries.extend(summ)
            prog.advance(1)
            for one in summ:
                _log_episode(console, one)
    return concat(parts), summaries


def collect(config: HazardSearchConfig, seeds: list[int], learner_dir: str | None, beta: float,
            round_: int, workers: int, console: Console) -> tuple[dict, list[dict]]:
    """Labelled episodes on ``seeds`` (in ``workers`` processes); the data and the summaries,
    in seed order."""
    jobs = [(config.to_dict(), int(s), learner_dir, float(beta), round_) for s in seeds]
    results: list = [None] * len(jobs)
    with progress(f"round {round_}", len(jobs), "episodes", console) as prog:
        if workers <= 1:
            for i, job in enumerate(jobs):
                results[i] = rollout_job(job)
                prog.advance(1)
                _log_episode(console, results[i][1])
        else:
            with ProcessPoolExecutor(max_workers=workers) as pool:
                futures = {pool.submit(rollout_job, job): i for i, job in enumerate(jobs)}
                for fut in futures:
                    results[futures[fut]] = fut.result()
                    prog.advance(1)
                    _log_episode(console, results[futures[fut]][1])
    return concat([r[0] for r in results]), [r[1] for r in results]


def evaluate_learner(policy, config: HazardSearchConfig, seeds: list[int]) -> dict:
    """Mean final OSPA and failures of ``policy`` on ``seeds`` (training-range seeds)."""
    ospa, team, fail, act = [], [], [], []
    for s in seeds:
        res, _ = run_episode(config, policy, s)
        ospa.append(float(res.ospa[-1].mean()))
        team.append(float(res.team_ospa[-1]))
        fail.append(res.failures)
        act.append(res.act_seconds)
    return {"final_ospa": float(np.mean(ospa)), "team_final_ospa": float(np.mean(team)),
            "failures": float(np.mean(fail)), "act_seconds": float(np.mean(act)),
            "per_seed_ospa": ospa, "per_seed_team_ospa": team}


def _write_csv(path: Path, rows: list[dict]) -> None:
    if not rows:
        return
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)


def plot_curves(path: Path, epochs: list[dict], rounds: list[dict], reference: dict | None
                ) -> None:
    """``learning_curve.png``: validation cosine per epoch, eval OSPA per round."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.6))
    x = np.arange(len(epochs))
    for key, label in (("val_cos", "all"), ("val_cos_gradient", "gradient labels"),
                       ("val_cos_explore", "planner labels")):
        a.plot(x, [e[key] for e in epochs], label=label)
    for r in rounds[1:]:
        a.axvline(r["first_epoch"], color="grey", lw=0.5)
    a.set_xlabel("epoch (grey: DAgger rounds)")
    a.set_ylabel("held-out cosine to the reference")
    a.legend(fontsize=8)
    rr = [r["round"] for r in rounds]
    b.plot(rr, [r["eval_final_ospa"] for r in rounds], "o-", label="learner")
    if reference is not None:
        b.axhline(reference["final_ospa"], color="k", ls="--", label="reference")
    b.set_xlabel("round (0: behaviour cloning)")
    b.set_ylabel("final OSPA on eval seeds (m)")
    b.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv: list[str] | None = None) -> LearnedPolicy:
    args = build_parser().parse_args(argv)
    torch.set_num_threads(1)
    console = Console(stderr=True)
    overrides = parse_overrides(args.config, args.scenario)
    if args.quick:
        overrides = {**QUICK, **overrides}
        args.expert_episodes, args.dagger_episodes = 2, 1
        args.dagger_rounds = min(args.dagger_rounds, 1)
        args.epochs, args.round_epochs, args.eval_seeds = 2, 1, 1
        args.steps = args.steps or 15
    if args.steps is not None:
        overrides["max_cycles"] = int(args.steps)
    config = HazardSearchConfig.from_scenario(args.scenario, **overrides)
    out = Path(args.out)
    (out / "data").mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    symmetric = config.width == config.height and config.base_station[0] == config.base_station[1]
    settings = TrainSettings(epochs=args.epochs, batch_size=args.batch_size, lr=args.lr,
                             weight_decay=args.weight_decay, seed=args.seed,
                             augment=symmetric and not args.no_augment,
                             hidden=tuple(args.hidden))
    eval_seeds = [args.seed + EVAL_SEED_OFFSET + i for i in range(args.eval_seeds)]
    if args.sim == "vector":
        if config.belief != "factored":
            raise ValueError(f"--sim vector runs the batched simulator, whose belief is "
                             f"factored; this config's belief is {config.belief!r}: add "
                             f"--config belief=factored")
        if not 1 <= args.batch_envs <= 999:
            raise ValueError(f"--batch-envs must be in [1, 999], got {args.batch_envs}")
    if not 0.0 <= args.expert_beta <= 1.0:
        raise ValueError(f"--expert-beta must be in [0, 1], got {args.expert_beta}")
    if args.expert_beta < 1.0 and not args.init:
        raise ValueError("--expert-beta below 1 needs --init: the model that drives the "
                         "robot-steps the reference does not")
    init_net = LearnedPolicy.load(args.init).net if args.init else None

    def gather(first_seed: int, episodes: int, learner_dir, beta: float, round_: int):
        """``episodes`` labelled episodes from ``first_seed`` on: one ParallelEnv each, or
        batches of ``--batch-envs`` (batch seeds ``first_seed, first_seed + 1, ...``)."""
        if args.sim == "vector":
            batches = [first_seed + i for i in range(-(-episodes // args.batch_envs))]
            return collect_vec(config, batches, learner_dir, beta, round_, args.batch_envs,
                               console)
        return collect(config, [first_seed + i for i in range(episodes)], learner_dir, beta,
                       round_, args.workers, console)

    # 1. the reference's own episodes
    t0 = time.perf_counter()
    if args.data:
        data = concat([load_dataset(p) for p in args.data])
        summaries: list[dict] = []
        expert_seeds = sorted(set(np.unique(data["seed"]).tolist()))
    else:
        first_learner = args.init if args.expert_beta < 1.0 else None
        data, summaries = gather(args.seed, args.expert_episodes, first_learner,
                                 args.expert_beta, 0)
        expert_seeds = [sm["seed"] for sm in summaries]
        save_dataset(out / "data" / "round_0.npz", data, config)
    gen_seconds = [time.perf_counter() - t0]
    labels = [int(len(data["y"]))]
    t0 = time.perf_counter()
    reference = evaluate_learner(MIGradientPolicy(), config, eval_seeds)
    reference_seconds = time.perf_counter() - t0

    # 2. behaviour cloning
    train_idx, val_idx = split_by_seed(data, args.val_share, args.seed)
    epochs: list[dict] = []

    def report(rec: dict) -> None:
        console.print(f"  epoch {len(epochs) + 1}: train {rec['train_loss']:.4f}  val "
                      f"{rec['val_loss']:.4f}  cos {rec['val_cos']:.3f} (gradient "
                      f"{rec['val_cos_gradient']:.3f}, planner {rec['val_cos_explore']:.3f})")
        epochs.append(dict(rec, round=len(rounds)))

    rounds: list[dict] = []
    t0 = time.perf_counter()
    net, _ = train(data, config, settings, train_idx, val_idx, net=init_net, progress=report)
    train_seconds = [time.perf_counter() - t0]
    policy = LearnedPolicy(net, config=config, name=f"learned:{out}")
    policy.save(out / "rounds" / "round_0")
    ev = evaluate_learner(policy, config, eval_seeds)
    first_round = {"round": 0, "beta": 1.0 if args.data else args.expert_beta,
                   "labels": labels[0], "first_epoch": 0,
                   "eval_final_ospa": ev["final_ospa"], "eval_failures": ev["failures"],
                   "eval_team_final_ospa": ev["team_final_ospa"],
                   "val_cos": epochs[-1]["val_cos"]}
    if summaries:
        first_round["rollout_ospa"] = float(np.mean([s["final_ospa"] for s in summaries]))
        first_round["rollout_learner_share"] = float(np.mean([s["learner_share"]
                                                              for s in summaries]))
    rounds.append(first_round)
    console.print(f"round 0 (BC): {labels[0]} labels, eval final OSPA {ev['final_ospa']:.3f} m "
                  f"(team {ev['team_final_ospa']:.3f}), failures {ev['failures']:.2f}")

    # 3. DAgger
    dagger_seeds: dict[int, list[int]] = {}
    for r in range(1, args.dagger_rounds + 1):
        beta = args.beta0 * args.beta_decay ** (r - 1)
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            policy.save(tmp)
            new, summ = gather(args.seed + DAGGER_SEED_OFFSET + 100 * r, args.dagger_episodes,
                               tmp, beta, r)
        dagger_seeds[r] = [sm["seed"] for sm in summ]
        gen_seconds.append(time.perf_counter() - t0)
        save_dataset(out / "data" / f"round_{r}.npz", new, config)
        labels.append(int(len(new["y"])))
        data = concat([data, new])
        new_train, _ = split_by_seed(new, 0.0, args.seed + r)
        train_idx = np.concatenate([train_idx, len(data["y"]) - len(new["y"]) + new_train])
        first = len(epochs)
        t0 = time.perf_counter()
        settings_r = TrainSettings(**{**settings.__dict__, "epochs": args.round_epochs,
                                      "seed": args.seed + r})
        net, _ = train(data, config, settings_r, train_idx, val_idx, net=net, progress=report)
        train_seconds.append(time.perf_counter() - t0)
        policy = LearnedPolicy(net, config=config, name=f"learned:{out}")
        policy.save(out / "rounds" / f"round_{r}")
        ev = evaluate_learner(policy, config, eval_seeds)
        rounds.append({"round": r, "beta": beta, "labels": labels[-1], "first_epoch": first,
                       "eval_final_ospa": ev["final_ospa"], "eval_failures": ev["failures"],
                       "eval_team_final_ospa": ev["team_final_ospa"],
                       "val_cos": epochs[-1]["val_cos"],
                       "rollout_ospa": float(np.mean([s["final_ospa"] for s in summ])),
                       "rollout_learner_share": float(np.mean([s["learner_share"]
                                                                for s in summ]))})
        console.print(f"round {r} (beta {beta:.3f}): +{labels[-1]} labels, eval final OSPA "
                      f"{ev['final_ospa']:.3f} m (team {ev['team_final_ospa']:.3f}), failures "
                      f"{ev['failures']:.2f}")

    meta = {
        "command": "python -m baselines.imitate " + " ".join(sys.argv[1:] if argv is None
                                                             else argv),
        "args": vars(args), "expert_seeds": expert_seeds,
        "dagger_seeds": dagger_seeds, "init": args.init, "sim": args.sim,
        "eval_seeds": eval_seeds, "validation_seeds": sorted(set(data["seed"][val_idx].tolist())),
        "labels_per_round": labels, "reference_labels": int(sum(labels)),
        "rollout_seconds": gen_seconds, "train_seconds": train_seconds,
        "wall_seconds": time.perf_counter() - t_start, "augment": settings.augment,
        "reference_on_eval_seeds": reference,
        "reference_eval_seconds": reference_seconds, "rounds": rounds,
        "final_eval": ev, "torch": torch.__version__, "threads": torch.get_num_threads(),
        "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
    }
    policy.save(out, meta=meta)
    _write_csv(out / "curves.csv", epochs)
    _write_csv(out / "rounds.csv", rounds)
    plot_curves(out / "learning_curve.png", epochs, rounds, reference)
    console.print(f"wrote {out} ({meta['wall_seconds']:.0f} s, {sum(labels)} reference labels)")
    return policy


if __name__ == "__main__":
    from .cli import script_main

    raise SystemExit(script_main(main, "baselines.imitate"))
