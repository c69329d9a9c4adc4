"""The leaderboard: the shipped policies over the scenario suite on fixed public seeds.

Example::

    hazard-search leaderboard --out out/leaderboard            # the full board
    hazard-search leaderboard --quick --out out/leaderboard    # minutes on 2 cores
    hazard-search leaderboard --backend ray --address auto     # as tasks on a Ray cluster
    hazard-search leaderboard --resume --out out/leaderboard   # run only what the CSV lacks
    hazard-search leaderboard --table-only --out out/leaderboard  # the table from the CSV

Every episode is run by :mod:`baselines.evaluate`'s runner (its ``_one``, the local process pool
or ``--backend ray``), so a leaderboard cell is the same number ``hazard-search evaluate
--scenario NAME --policies SPEC`` gives on those seeds and steps.  Writes into ``--out``:

- ``leaderboard.csv``: one row per policy x scenario x seed: ``scenario``, evaluate's columns
  (``results.csv``), ``metric`` (the column ranked) and ``score`` (its value);
- ``leaderboard.md``: policies x scenarios, mean ``score`` ± the half-width of its 95% interval,
  the seeds, steps and total CPU time, and the pairs that were skipped and why;
- ``leaderboard.png``: a heatmap of the means, policies x scenarios.

The metric is the final OSPA (m, lower is better) of the evaluation-only *team belief* fed every
robot's reading (evaluate's ``team_final_ospa``): with one-hop exchange a robot's own map of a
large world stays near its prior for every policy, so only the team's map separates policies.
A row without it (none today) falls back to the robots' mean own final OSPA, and the table says
so.  Seeds are public, ``0..N-1``; the held-out range 9000-9999 is never used here.

A policy that refuses a scenario (a learned policy on a config other than its training one, PPO
off its training horizon) is skipped with the reason printed and written under the table;
``ppo:`` specs run only on ``paper``, the scenario they are trained on.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import resource
import time
from collections import Counter
from pathlib import Path

import numpy as np
from rich.console import Console

from hazard_search_env import scenarios
from hazard_search_env.core.config import HazardSearchConfig

from . import evaluate
from .common import HelpFormatter, check_policy_spec, horizon_note, make_policy
from .progress import progress

#: The shipped policies ranked by default.
DEFAULT_POLICIES = ("mi_gradient", "lawnmower", "random", "learned:models/learned_default",
                    "learned:models/rl_paper", "learned:models/learned_large",
                    "ppo:models/ppo_default")

#: Policy kinds run on ``paper`` only (trained there, at its horizon).
PAPER_ONLY = ("ppo",)

#: The held-out seeds, never used by the public board.
HELD_OUT = range(9000, 10000)

#: ``--quick``: every scenario, few steps and seeds (minutes on 2 cores); ``paper`` keeps its
#: own horizon (200 steps, cheap there) so the PPO policy, trained at it, is on the board too.
QUICK_SCENARIOS = ("paper", "large", "dense-hazards", "many-targets", "sparse-comms", "huge")
QUICK_STEPS = 25
QUICK_FULL_HORIZON = ("paper",)
QUICK_SEEDS = 2

METRIC = "team_final_ospa"
FALLBACK = "final_ospa"
COLUMNS = ["scenario", "horizon", *evaluate.COLUMNS, "metric", "score"]


def public_seeds(n: int) -> list[int]:
    """The board's seeds, ``0..n-1`` (none of them held out)."""
    if n < 1:
        raise ValueError(f"--seeds must be >= 1, got {n}")
    seeds = list(range(n))
    if any(s in HELD_OUT for s in seeds):
        raise ValueError(f"--seeds {n} reaches the held-out seeds 9000-9999; use at most 9000")
    return seeds


def refusal(spec: str, scenario: str, config: HazardSearchConfig, steps: int,
            seed: int) -> str | None:
    """Why ``spec`` cannot run on ``scenario`` with ``steps``-step episodes, or ``None``.

    ``ppo:`` is kept to ``paper`` and to its training horizon (evaluate's check); a model spec
    is also built and asked for one action on the episode's first observation, which is where
    a learned policy refuses a config other than its training one."""
    name = spec.partition(":")[0]
    if name in PAPER_ONLY and scenario != "paper":
        return f"{spec}: trained on the paper scenario; run on paper only"
    note = horizon_note(spec, steps)
    if note and name == "ppo":
        return note
    if ":" not in spec:
        return None
    from hazard_search_env.env.parallel import HazardSearchParallelEnv

    try:
        policy = make_policy(spec)
        env = HazardSearchParallelEnv(config.replace(max_cycles=int(steps)))
        obs, _ = env.reset(seed=seed)
        policy.reset(seed)
        policy.act({a: env.view(a) for a in obs}, obs)
    except ValueError as err:
        return str(err).strip().splitlines()[0]
    return None


def score_of(row: dict) -> tuple[str, float]:
    """The ranked metric of one result row and its value (team OSPA; else the robots')."""
    val = row.get(METRIC, "")
    if val != "" and val is not None and not math.isnan(float(val)):
        return METRIC, float(val)
    return FALLBACK, float(row[FALLBACK])


def cell(values: list[float]) -> str:
    """``mean ± h`` (95% interval, clipped to OSPA's range in brackets; one seed: the mean)."""
    m, h = evaluate._ci95(np.array(values, dtype=float))
    return evaluate.format_interval(m, h, *evaluate.BOUNDS["final_ospa"])


def table(rows: list[dict], policies: list[str], names: list[str],
          skipped: dict[tuple[str, str], str], n_seeds: int | None = None) -> str:
    """The markdown table, policies x scenarios (``-``: skipped or not run, see below the table;
    a cell over fewer than ``n_seeds`` seeds says how many, ``(n=k)``)."""
    lines = ["| policy | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for p in policies:
        cells = []
        for sc in names:
            vals = [float(r["score"]) for r in rows if r["policy"] == p and r["scenario"] == sc]
            fell = any(r["metric"] != METRIC for r in rows
                       if r["policy"] == p and r["scenario"] == sc)
            few = f" (n={len(vals)})" if n_seeds and 0 < len(vals) < n_seeds else ""
            cells.append("-" if not vals else cell(vals) + few + (" *" if fell else ""))
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot(rows: list[dict], policies: list[str], names: list[str], path: Path,
         title: str, skipped: dict[tuple[str, str], str] | None = None,
         n_seeds: int | None = None) -> None:
    """``leaderboard.png``: mean score per policy x scenario (blank: skipped or not run; a
    cell over fewer than ``n_seeds`` seeds says how many)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = np.full((len(policies), len(names)), np.nan)
    count = np.zeros((len(policies), len(names)), dtype=int)
    for i, p in enumerate(policies):
        for j, sc in enumerate(names):
            vals = [float(r["score"]) for r in rows if r["policy"] == p and r["scenario"] == sc]
            count[i, j] = len(vals)
            if vals:
                grid[i, j] = np.mean(vals)
    fig, ax = plt.subplots(figsize=(1.6 * len(names) + 3, 0.6 * len(policies) + 2), dpi=110)
    im = ax.imshow(np.ma.masked_invalid(grid), cmap="viridis_r", vmin=0.0,
                   vmax=evaluate.OSPA_C, aspect="auto")
    for i in range(len(policies)):
        for j in range(len(names)):
            if np.isnan(grid[i, j]):
                text = "skipped" if (policies[i], names[j]) in (skipped or {}) else "not run"
            else:
                text = f"{grid[i, j]:.2f}"
                if n_seeds and count[i, j] < n_seeds:
                    text += f"\n(n={count[i, j]})"
            ax.text(j, i, text, ha="center", va="center", fontsize=8,
                    color="black" if np.isnan(grid[i, j]) or grid[i, j] < 5 else "white")
    ax.set_xticks(range(len(names)), names, rotation=20, ha="right")
    ax.set_yticks(range(len(policies)), policies)
    fig.colorbar(im, ax=ax, label="mean final team OSPA (m), lower is better")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description="Rank the shipped policies over the scenario suite on fixed public seeds "
                    "(final team OSPA, mean and 95% interval).",
        epilog="outputs (in --out): leaderboard.csv (one row per policy x scenario x seed), "
               "leaderboard.md (the table), leaderboard.png (heatmap)",
        formatter_class=HelpFormatter)
    p.add_argument("--policies", default=",".join(DEFAULT_POLICIES),
                   help="comma-separated policy specs (as for evaluate)")
    p.add_argument("--scenarios", default=None,
                   help="comma-separated scenarios (default: every registered one; --quick: "
                        + ", ".join(QUICK_SCENARIOS) + ")")
    p.add_argument("--seeds", type=int, default=None,
                   help=f"number of public seeds N, seeds 0..N-1 (default 10; --quick "
                        f"{QUICK_SEEDS})")
    p.add_argument("--steps", type=int, default=None,
                   help=f"steps per episode (default: each scenario's max_cycles; --quick "
                        f"{QUICK_STEPS}; paper keeps its own horizon)")
    p.add_argument("--out", default="out/leaderboard", help="output directory")
    p.add_argument("--backend", choices=("process", "ray"), default="process",
                   help="run episodes in a local process pool, or as tasks on Ray")
    p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1),
                   help="processes of the pool (process backend), CPUs of a local Ray")
    p.add_argument("--address", default=None,
                   help="Ray cluster address for --backend ray (default: a local Ray)")
    p.add_argument("--resume", action="store_true",
                   help="reuse the rows of --out's leaderboard.csv that match a planned episode "
                        "(scenario, horizon, policy, seed) and run only the missing ones (rows "
                        "of other episodes stay in the CSV, out of the table); the CSV is "
                        "rewritten after each policy x scenario, so a long board can be "
                        "stopped and resumed")
    p.add_argument("--table-only", action="store_true",
                   help="run no episode: rebuild leaderboard.md and .png from the planned rows "
                        "already in --out's leaderboard.csv (a cell with fewer seeds than "
                        "--seeds says how many; one with none is '-')")
    p.add_argument("--quick", action="store_true",
                   help=f"{QUICK_SEEDS} seeds, {QUICK_STEPS} steps (paper: its own horizon) (about "
                        "2 minutes on 2 cores)")
    return p


def main(argv: list[str] | None = None) -> list[dict]:
    os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core per episode
    args = build_parser().parse_args(argv)
    console = Console()
    if args.scenarios:
        names = [s.strip() for s in args.scenarios.split(",") if s.strip()]
        for s in names:
            scenarios.get(s)  # a ValueError naming the registered ones
    else:
        names = list(QUICK_SCENARIOS if args.quick else scenarios.names())
    n_seeds = args.seeds or (QUICK_SEEDS if args.quick else 10)
    steps_arg = args.steps or (QUICK_STEPS if args.quick else None)
    seeds = public_seeds(n_seeds)
    policies = [p.strip() for p in args.policies.split(",") if p.strip()]
    if not policies or not names:
        raise ValueError("--policies and --scenarios must not be empty")
    for p in policies:
        check_policy_spec(p)
    plans: list[tuple[str, HazardSearchConfig, int, list[str]]] = []
    skipped: dict[tuple[str, str], str] = {}
    for sc in names:
        config = HazardSearchConfig.from_scenario(sc)
        steps = steps_arg or config.max_cycles
        if args.quick and not args.steps and sc in QUICK_FULL_HORIZON:
            steps = config.max_cycles
        runnable = []
        for p in policies:
            why = refusal(p, sc, config, steps, seeds[0])
            if why:
                skipped[(p, sc)] = why
                console.print(f"skip {p} on {sc}: {why}", markup=False, highlight=False,
                              soft_wrap=True)
            else:
                runnable.append(p)
        plans.append((sc, config, steps, runnable))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    planned = {(sc, str(steps), p, str(s)) for sc, _, steps, r in plans for p in r
               for s in seeds}
    if args.table_only and not (out / "leaderboard.csv").exists():
        raise ValueError(f"--table-only: no {out / 'leaderboard.csv'} to build the table from")
    mode = "--table-only" if args.table_only else "--resume"
    earlier = _read(out / "leaderboard.csv", mode) if args.resume or args.table_only else []
    rows = [r for r in earlier if _key(r) in planned]
    # rows of other episodes (another scenario, horizon, policy or seed) stay in the CSV
    others = [r for r in earlier if _key(r) not in planned]
    done = {_key(r) for r in rows}
    if rows or args.table_only:
        console.print(f"{'table-only' if args.table_only else 'resume'}: {len(rows)} of "
                      f"{len(planned)} planned episodes in {out / 'leaderboard.csv'}",
                      markup=False, highlight=False)
    total = 0 if args.table_only else len(planned) - len(done)
    t0 = time.perf_counter()
    cpu0 = _cpu()
    started = False
    if args.backend == "ray" and not args.table_only:
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        try:
            import ray  # noqa: F401
        except ImportError as err:
            raise SystemExit("--backend ray needs Ray: pip install -e '.[rllib]' -c "
                             "constraints-rllib.txt (after torch==2.13.0)") from err
        from .ray_cluster import init_ray

        started = init_ray(args.address, args.workers)  # one Ray for every scenario
    try:
        with progress("leaderboard", total, "episodes", console) as prog:

            def advance():
                prog.advance(1)

            for sc, config, steps, runnable in plans:
                for p in runnable if not args.table_only else ():
                    todo = [s for s in seeds if (sc, str(steps), p, str(s)) not in done]
                    if not todo:
                        continue
                    # the scenario's name goes to the workers only where its hook must run
                    # there (a scenario registered at run time is unknown to Ray's workers)
                    hook = sc if scenarios.get(sc).has_reset_hook else None
                    jobs = [(config.to_dict(), p, s, steps, hook) for s in todo]
                    if args.backend == "ray":
                        results = evaluate._run_ray(jobs, args.address, args.workers, advance)
                    else:
                        results = evaluate._run_process(jobs, args.workers, advance)
                    for s in todo:
                        row = dict(results[(p, s)][0])
                        metric, score = score_of(row)
                        rows.append({"scenario": sc, "horizon": steps, **row, "metric": metric,
                                     "score": score})
                    _write(out / "leaderboard.csv", others + rows)
    finally:
        if started:
            import ray

            ray.shutdown()
    wall = time.perf_counter() - t0
    episode_cpu = sum(float(r["wall_time_s"]) for r in rows)
    measured = _cpu() - cpu0
    if not args.table_only:
        _write(out / "leaderboard.csv", others + rows)
    steps_text = ", ".join(f"{sc} {steps}" for sc, _, steps, _ in plans)
    cpu_text = (f"total CPU time {episode_cpu:.1f} s (the {len(rows)} episodes' single-core "
                f"times summed")
    if args.table_only:
        cpu_text += "; table rebuilt from the CSV, no episode run)"
    else:
        cpu_text += (f"; this run: {total} new episodes, {measured:.1f} s of CPU measured in "
                     f"this process and its pool workers, {wall:.1f} s of wall time, backend "
                     f"{args.backend}, {args.workers} workers"
                     + (f"; {len(rows) - total} episodes reused from the CSV)" if len(rows) > total
                        else ")"))
    per_cell = Counter((r["policy"], r["scenario"]) for r in rows)
    partial = any(n < len(seeds) for n in per_cell.values())
    head = (f"Metric: final OSPA (m, lower is better) of the team belief fed every robot's "
            f"reading (`{METRIC}`; a cell marked * fell back to the robots' mean own final "
            f"OSPA). Public seeds {seeds[0]}..{seeds[-1]} ({len(seeds)} per cell"
            f"{', fewer where (n=k) says' if partial else ''}); steps per episode: {steps_text}; "
            f"{cpu_text}.")
    missing = [(p, sc) for sc, _, _, r in plans for p in r if (p, sc) not in per_cell]
    md = ["# Leaderboard", "", head, "", table(rows, policies, names, skipped, len(seeds)), "",
          _wrap("Each cell: mean over the seeds ± the half-width of its 95% interval "
                "(1.96 s / sqrt(n)); where that interval leaves OSPA's range [0, 10] m the "
                "part inside follows in brackets; one seed: the value alone; (n=k): a cell "
                "over k of the seeds only. `-`: skipped or not run.")]
    if skipped:
        md += ["", "Skipped:", ""]
        md += [f"- {p} on {sc}: {why}" for (p, sc), why in skipped.items()]
    if missing:
        md += ["", "Not run (no rows in the CSV):", ""]
        md += [f"- {p} on {sc}" for p, sc in missing]
    (out / "leaderboard.md").write_text("\n".join(md) + "\n")
    plot(rows, policies, names, out / "leaderboard.png",
         f"final team OSPA, mean over {len(seeds)} public seeds"
         f"{' (fewer where n= says)' if partial else ''} (lower is better)",
         skipped, len(seeds))
    print(table(rows, policies, names, skipped, len(seeds)))
    print(cpu_text)
    written = ("leaderboard.md", "leaderboard.png") if args.table_only else (
        "leaderboard.csv", "leaderboard.md", "leaderboard.png")
    print("wrote " + ", ".join(str(out / f) for f in written))
    return rows


def _key(row: dict) -> tuple[str, str, str, str]:
    """An episode of the board: scenario, horizon, policy, seed (as the CSV spells them)."""
    return row["scenario"], str(row["horizon"]), row["policy"], str(row["seed"])


def _read(path: Path, mode: str = "--resume") -> list[dict]:
    """The rows of an earlier board's CSV (none if there is none); a CSV of another layout is
    refused rather than mixed in (``mode``: the option that reads it, for the message)."""
    if not path.exists():
        return []
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        if reader.fieldnames != COLUMNS:
            raise ValueError(f"{mode}: {path} has columns {reader.fieldnames}, expected "
                             f"{COLUMNS}; move it away or run without {mode}")
        return list(reader)


def _write(path: Path, rows: list[dict]) -> None:
    """Write the rows so far (a temporary file renamed over the CSV: never half a file)."""
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    tmp.replace(path)


def _cpu() -> float:
    """CPU seconds of this process and its reaped children (the pool's workers)."""
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _wrap(text: str) -> str:
    import textwrap

    return textwrap.fill(text, 100)


if __name__ == "__main__":
    from .cli import script_main

    raise SystemExit(script_main(main, "baselines.leaderboard"))
