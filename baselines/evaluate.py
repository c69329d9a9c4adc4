"""Evaluate policies on the same seeds: CSV, markdown table and plots.

Example::

    python -m baselines.evaluate --policies mi_gradient,random,lawnmower --seeds 20 \\
        --seed-offset 0 --steps 200 --out out/eval

runs seeds ``S..S+N-1`` for ``T`` steps each (``--steps`` overrides the config's ``max_cycles``)
for every policy (``name[:param]``, e.g. ``mi_gradient:sn``, ``ppo:models/ppo_default``), in a
process pool (``--workers``), and writes into ``DIR``:

- ``results.csv``: one row per policy and seed with ``policy, seed, final_ospa, failures,
  final_entropy`` (``final_ospa`` and ``final_entropy`` are the means over the robots of each
  robot's own value at the last step), plus ``cardinality_error`` (mean over robots of
  ``|E|X| - |X_true||``), ``steps_to_ospa_1m`` (first step where the robots' mean OSPA is below
  1 m; empty if never), ``n_true_targets``, ``steps``, ``wall_time_s``, ``ff_cut_share``;
- ``results.md``: per policy the mean and 95% interval of each column;
- ``ospa.png`` (mean OSPA over time with a 95% interval) and ``final_ospa.png`` (box plot);
- ``curves.npz``: the mean-over-robots OSPA curve of every run.

``--config key=value ...`` changes the env config; ``--quick`` is a tiny run for tests.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from hazard_search_env.config import HazardSearchConfig

from .common import make_policy, parse_overrides, run_episode

COLUMNS = ["policy", "seed", "final_ospa", "failures", "final_entropy", "cardinality_error",
           "steps_to_ospa_1m", "n_true_targets", "steps", "wall_time_s", "ff_cut_share"]

QUICK = dict(n_robots=2, width=10.0, height=10.0, root_cells=(2, 2), max_leaves=16,
             max_targets=2, max_hazards=1, hazard_cells=(4, 4), hazard_base_clearance=2.0)


def _one(args: tuple) -> tuple[dict, np.ndarray]:
    config_dict, spec, seed, steps = args
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    config = HazardSearchConfig.from_dict(config_dict)
    res, env = run_episode(config, make_policy(spec), seed, steps=steps)
    card = float(np.mean(np.abs(res.expected_targets[-1] - res.n_true_targets)))
    ttm = res.time_to_ospa(1.0)
    row = {
        "policy": spec, "seed": seed,
        "final_ospa": float(res.ospa[-1].mean()),
        "failures": res.failures,
        "final_entropy": float(res.entropy[-1].mean()),
        "cardinality_error": card,
        "steps_to_ospa_1m": "" if ttm is None else ttm,
        "n_true_targets": res.n_true_targets,
        "steps": res.steps,
        "wall_time_s": round(res.wall_time, 3),
        "ff_cut_share": res.extra.get("ff_cut_share", ""),
    }
    return row, res.ospa.mean(axis=1)


def _ci95(x: np.ndarray) -> tuple[float, float]:
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return (math.nan, math.nan)
    m = float(x.mean())
    h = 1.96 * float(x.std(ddof=1)) / math.sqrt(x.size) if x.size > 1 else 0.0
    return m, h


def summarize(rows: list[dict], policies: list[str]) -> str:
    """The markdown table: mean ± 95% half-interval per policy."""
    head = ("| policy | runs | final OSPA (m) | final entropy (nats) | cardinality error | "
            "failures | steps to OSPA < 1 m (reached) |")
    lines = [head, "|" + "---|" * 7]
    for p in policies:
        rs = [r for r in rows if r["policy"] == p]
        cells = []
        for key in ("final_ospa", "final_entropy", "cardinality_error", "failures"):
            m, h = _ci95(np.array([float(r[key]) for r in rs]))
            cells.append(f"{m:.3f} ± {h:.3f}")
        hit = np.array([float(r["steps_to_ospa_1m"]) for r in rs if r["steps_to_ospa_1m"] != ""])
        m, h = _ci95(hit)
        n_runs = len(rs)
        cells.append(f"{m:.1f} ± {h:.1f} ({hit.size}/{n_runs})" if hit.size else f"- (0/{n_runs})")
        lines.append(f"| {p} | {len(rs)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot(curves: dict[str, list[np.ndarray]], rows: list[dict], policies: list[str],
         out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4), dpi=110)
    for p in policies:
        cs = curves[p]
        n = min(len(c) for c in cs)
        arr = np.array([c[:n] for c in cs])
        m = arr.mean(axis=0)
        h = 1.96 * arr.std(axis=0, ddof=1) / np.sqrt(len(arr)) if len(arr) > 1 else 0 * m
        ax.plot(np.arange(n), m, label=p)
        ax.fill_between(np.arange(n), m - h, m + h, alpha=0.2)
    ax.set_xlabel("step")
    ax.set_ylabel("OSPA (m), mean over robots")
    ax.set_title("OSPA over time (mean, 95% interval)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "ospa.png")
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4), dpi=110)
    ax.boxplot([[r["final_ospa"] for r in rows if r["policy"] == p] for p in policies])
    ax.set_xticks(range(1, len(policies) + 1), policies, rotation=15)
    ax.set_ylabel("final OSPA (m)")
    fig.tight_layout()
    fig.savefig(out / "final_ospa.png")
    plt.close(fig)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description="Evaluate policies on the same seeds.")
    p.add_argument("--policies", default="mi_gradient,random,lawnmower",
                   help="comma-separated name[:param] list")
    p.add_argument("--seeds", type=int, default=20, help="number of seeds N (default 20)")
    p.add_argument("--seed-offset", type=int, default=0, help="first seed S (default 0)")
    p.add_argument("--steps", type=int, default=None, help="steps per episode (max_cycles)")
    p.add_argument("--out", default="out/eval", help="output directory")
    p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1),
                   help="processes (default 2)")
    p.add_argument("--config", nargs="*", default=[], metavar="KEY=VALUE",
                   help="config overrides")
    p.add_argument("--quick", action="store_true", help="tiny world, 2 seeds, 15 steps")
    return p


def main(argv: list[str] | None = None) -> list[dict]:
    args = build_parser().parse_args(argv)
    console = Console()
    overrides = parse_overrides(args.config)
    if args.quick:
        overrides = {**QUICK, **overrides}
        args.seeds = min(args.seeds, 2)
        args.steps = args.steps or 15
    config = HazardSearchConfig().replace(**overrides)
    policies = [p.strip() for p in args.policies.split(",") if p.strip()]
    for p in policies:  # fail early on a bad spec (a PPO model is loaded by the workers only)
        if p.startswith("ppo:"):
            if not Path(p.partition(":")[2]).is_dir():
                raise ValueError(f"no PPO model directory {p.partition(':')[2]!r}")
        else:
            make_policy(p)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    seeds = list(range(args.seed_offset, args.seed_offset + args.seeds))
    jobs = [(config.to_dict(), p, s, args.steps) for p in policies for s in seeds]
    rows: list[dict] = []
    curves: dict[str, list[np.ndarray]] = {p: [] for p in policies}
    results: dict[tuple[str, int], tuple[dict, np.ndarray]] = {}
    with Progress(TextColumn("[bold]evaluate"), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), console=console) as prog:
        task = prog.add_task("episodes", total=len(jobs))
        if args.workers > 1:
            with ProcessPoolExecutor(args.workers) as pool:
                futs = {pool.submit(_one, j): (j[1], j[2]) for j in jobs}
                for f in as_completed(futs):
                    results[futs[f]] = f.result()
                    prog.advance(task)
        else:
            for j in jobs:
                results[(j[1], j[2])] = _one(j)
                prog.advance(task)
    for p in policies:
        for s in seeds:
            row, curve = results[(p, s)]
            rows.append(row)
            curves[p].append(curve)
    with open(out / "results.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    table = summarize(rows, policies)
    steps = args.steps or config.max_cycles
    header = (f"Seeds {seeds[0]}..{seeds[-1]}, {steps} steps, config overrides: "
              f"{overrides or 'none'}\n\n")
    (out / "results.md").write_text(header + table + "\n")
    np.savez(out / "curves.npz", **{f"{p}|{s}": results[(p, s)][1] for p in policies
                                   for s in seeds})
    plot(curves, rows, policies, out)
    console.print(header + table)
    return rows


if __name__ == "__main__":
    main()
