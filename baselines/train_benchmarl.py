"""``hazard-search train-benchmarl``: MAPPO or IPPO from BenchMARL on a hazard-search task
(:mod:`baselines.benchmarl_task`), on the batched simulator or the ParallelEnv.

BenchMARL 1.5 needs torchrl < 0.12, so it lives in its own venv (``make venv-benchmarl``
builds ``.venv-benchmarl``); run ``.venv-benchmarl/bin/hazard-search train-benchmarl ...``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from baselines.benchmarl_task import ALGORITHMS, BACKENDS, HAVE_BENCHMARL


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="hazard-search train-benchmarl",
        description="Train MAPPO or IPPO (BenchMARL, an MLP, shared parameters) on a "
                    "hazard-search scenario.",
        epilog="Writes BenchMARL's experiment folder (config.pkl, csv logs, checkpoints) under "
               "OUT/. Needs BenchMARL: make venv-benchmarl.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--algorithm", choices=ALGORITHMS, default="mappo")
    p.add_argument("--scenario", default="paper", help="a shipped scenario (docs/scenarios.md)")
    p.add_argument("--backend", choices=BACKENDS, default="vector",
                   help="the batched simulator or the ParallelEnv (PettingZooWrapper)")
    p.add_argument("--iterations", type=int, default=10)
    p.add_argument("--frames-per-batch", type=int, default=6000)
    p.add_argument("--n-envs", type=int, default=10, help="environments per batch")
    p.add_argument("--max-cycles", type=int, help="episode length (the scenario's if unset)")
    p.add_argument("--multihop", action="store_true", help="comm_multihop=True")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="out/benchmarl")
    return p


def main(argv: list[str] | None = None):
    a = build_parser().parse_args(argv)
    if a.iterations < 1:
        raise SystemExit(f"--iterations must be >= 1, got {a.iterations}")
    if not HAVE_BENCHMARL:
        raise SystemExit("train-benchmarl needs BenchMARL 1.5 (torchrl < 0.12): make "
                         "venv-benchmarl, then .venv-benchmarl/bin/hazard-search "
                         "train-benchmarl ...")
    from baselines.benchmarl_task import HazardSearchTask, experiment
    fields: dict = {"backend": a.backend}
    if a.max_cycles is not None:
        fields["max_cycles"] = a.max_cycles
    if a.multihop:
        fields["comm_multihop"] = True
    name = a.scenario.upper().replace("-", "_")
    if name not in HazardSearchTask.__members__:
        raise ValueError(f"unknown scenario {a.scenario!r}")
    task = HazardSearchTask[name].get_task(fields)
    Path(a.out).mkdir(parents=True, exist_ok=True)
    exp = experiment(a.algorithm, task, seed=a.seed, iterations=a.iterations,
                     frames_per_batch=a.frames_per_batch, n_envs=a.n_envs,
                     minibatch_size=min(400, a.frames_per_batch), save_folder=a.out)
    exp.run()
    return Path(exp.folder_name)


if __name__ == "__main__":
    main()
