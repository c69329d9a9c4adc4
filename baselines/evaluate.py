"""Evaluate policies on the same seeds: CSV, markdown table and plots.

Example::

    python -m baselines.evaluate --policies mi_gradient,random,lawnmower --seeds 20 \\
        --seed-offset 0 --steps 200 --out out/eval

runs seeds ``S..S+N-1`` for ``T`` steps each (``--steps`` overrides the config's ``max_cycles``)
for every policy (``name[:param]``, e.g. ``mi_gradient:sn``, ``ppo:models/ppo_default``,
``rllib:out/rllib``, or ``package.module:ClassName`` for a class of yours), in a local process
pool (``--workers``, the default ``--backend process``) or as tasks on a Ray cluster
(``--backend ray``, ``--address``: a local Ray without it), and writes into ``DIR``:

- ``results.csv``: one row per policy and seed with ``policy, seed, final_ospa, failures,
  final_entropy`` (``final_ospa`` and ``final_entropy`` are the means over the robots of each
  robot's own value at the last step), plus ``cardinality_error`` (mean over robots of
  ``|E|X| - |X_true||``), ``steps_to_ospa_1m`` (first step where the robots' mean OSPA is below
  1 m; empty if never), ``n_true_targets``, ``steps``, ``wall_time_s``, ``ff_cut_share``,
  ``act_seconds`` (wall time inside the policy's ``act`` over the episode, nothing else);
- ``results.md``: per policy the mean and 95% interval of each column, and a legend saying
  what ``±`` and ``[a, b]`` mean (one run: the value alone);
- ``ospa.png`` (mean OSPA over time with a 95% interval, for the robots' own estimates and for
  the team belief: in the ``large`` world a robot's own map stays mostly prior, the team's
  separates the policies) and ``final_ospa.png`` (box plot);
- ``curves.npz``: the mean-over-robots OSPA curve of every run (``POLICY|SEED``) and the team
  belief's (``team|POLICY|SEED``).

``--config key=value ...`` changes the env config; ``--quick`` is a tiny run for tests.
``hazard-search evaluate --help`` lists the policy specs, the defaults and the outputs.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import textwrap
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np
from rich.console import Console

from hazard_search_env import scenarios
from hazard_search_env.core.config import HazardSearchConfig

from .common import (
    QUICK,
    HelpFormatter,
    add_env_options,
    check_policy_spec,
    horizon_note,
    make_policy,
    parse_overrides,
    policy_specs_help,
    run_episode,
)
from .progress import progress

COLUMNS = ["policy", "seed", "final_ospa", "failures", "final_entropy", "cardinality_error",
           "steps_to_ospa_1m", "n_true_targets", "steps", "wall_time_s", "ff_cut_share",
           "act_seconds", "team_final_ospa"]

#: The OSPA cut-off c (m) of the env's metrics: OSPA lies in [0, c].
OSPA_C = 10.0


def _one(args: tuple) -> tuple[dict, np.ndarray]:
    config_dict, spec, seed, steps, *rest = args  # rest: the scenario's name, if any
    config = HazardSearchConfig.from_dict(config_dict)
    res, env = run_episode(config, make_policy(spec), seed, steps=steps,
                           scenario=rest[0] if rest else None)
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
        "act_seconds": round(res.act_seconds, 4),
        "team_final_ospa": float(res.team_ospa[-1]),
    }
    return row, res.ospa.mean(axis=1), np.asarray(res.team_ospa, dtype=np.float64)


def _ci95(x: np.ndarray) -> tuple[float, float]:
    """Mean and half-width of its 95% interval (``nan`` for one run: no interval)."""
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return (math.nan, math.nan)
    m = float(x.mean())
    h = 1.96 * float(x.std(ddof=1)) / math.sqrt(x.size) if x.size > 1 else math.nan
    return m, h


#: What the numbers of ``results.md`` mean (written under its table).
LEGEND = ("Each cell is the mean over seeds; `± h` is the half-width of the 95% interval of "
          "the mean (normal approximation: h = 1.96 s / sqrt(n), s the standard deviation over "
          "the n runs), so the interval is [mean - h, mean + h]. Where that interval leaves "
          "the quantity's possible range (OSPA in [0, 10] m, counts and entropies >= 0), the "
          "part inside the range follows in brackets, `[a, b]`. With one run there is no "
          "interval and only the value is shown. Steps to OSPA < 1 m: over the runs that "
          "reached it (how many in parentheses). Decisions: mean seconds per episode inside "
          "the policy's act. Final OSPA is each robot's own estimate, averaged over robots; "
          "team final OSPA is an evaluation-only belief fed every robot's reading.")


#: The possible range of each summarized column (``None``: unbounded above).
BOUNDS = {"final_ospa": (0.0, OSPA_C), "final_entropy": (0.0, None),
          "cardinality_error": (0.0, None), "failures": (0.0, None)}


def format_interval(m: float, h: float, lo: float = 0.0, hi: float | None = None,
                    digits: int = 3) -> str:
    """``m ± h``; where the interval leaves the possible range ``[lo, hi]``, the clipped
    interval follows in brackets (e.g. ``6.027 ± 7.786 [0.000, 10.000]``).  ``h`` ``nan``
    (one run): ``m`` alone."""
    if math.isnan(h):
        return f"{m:.{digits}f}"
    text = f"{m:.{digits}f} ± {h:.{digits}f}"
    a, b = m - h, m + h
    if a < lo or (hi is not None and b > hi):
        a, b = max(a, lo), (b if hi is None else min(b, hi))
        text += f" [{a:.{digits}f}, {b:.{digits}f}]"
    return text


def summarize(rows: list[dict], policies: list[str]) -> str:
    """The markdown table: mean ± 95% half-interval per policy (the interval clipped to the
    possible range in brackets where it leaves it)."""
    head = ("| policy | runs | final OSPA (m) | final entropy (nats) | cardinality error | "
            "failures | steps to OSPA < 1 m (reached) | decisions (s per episode) | "
            "team final OSPA (m) |")
    lines = [head, "|" + "---|" * 9]
    for p in policies:
        rs = [r for r in rows if r["policy"] == p]
        cells = []
        for key in ("final_ospa", "final_entropy", "cardinality_error", "failures"):
            m, h = _ci95(np.array([float(r[key]) for r in rs]))
            cells.append(format_interval(m, h, *BOUNDS[key]))
        hit = np.array([float(r["steps_to_ospa_1m"]) for r in rs if r["steps_to_ospa_1m"] != ""])
        m, h = _ci95(hit)
        n_runs = len(rs)
        if hit.size:
            cells.append(f"{format_interval(m, h, digits=1)} ({hit.size}/{n_runs})")
        else:
            cells.append(f"- (0/{n_runs})")
        act = [float(r["act_seconds"]) for r in rs if r.get("act_seconds", "") != ""]
        cells.append(f"{np.mean(act):.3g}" if act else "-")  # rows of older results lack it
        team = [float(r["team_final_ospa"]) for r in rs if r.get("team_final_ospa", "") != ""]
        cells.append(format_interval(*_ci95(np.array(team)), *BOUNDS["final_ospa"]) if team
                     else "-")
        lines.append(f"| {p} | {len(rs)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def ospa_band(curves: list[np.ndarray], cutoff: float = OSPA_C
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean over runs of OSPA curves (cut to the shortest) and its 95% band, clipped to the
    possible range ``[0, cutoff]`` (a normal interval would reach below 0 near a mean of 0)."""
    n = min(len(c) for c in curves)
    arr = np.array([c[:n] for c in curves])
    m = arr.mean(axis=0)
    h = 1.96 * arr.std(axis=0, ddof=1) / np.sqrt(len(arr)) if len(arr) > 1 else 0 * m
    return m, np.clip(m - h, 0.0, cutoff), np.clip(m + h, 0.0, cutoff)


def plot(curves: dict[str, list[np.ndarray]], rows: list[dict], policies: list[str],
         out: Path, cutoff: float = OSPA_C,
         team_curves: dict[str, list[np.ndarray]] | None = None) -> None:
    """``ospa.png`` (mean OSPA over time with its 95% band, clipped to the possible range
    ``[0, c]``: each robot's own estimate averaged over robots, and beside it the team
    belief's when ``team_curves`` are given) and ``final_ospa.png`` (box plot per policy)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("each robot's own estimate, mean over robots", curves)]
    if team_curves:
        panels.append(("the team belief (every robot's reading)", team_curves))
    fig, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels), 4), dpi=110,
                             sharey=True, squeeze=False)
    for ax, (what, cs) in zip(axes[0], panels, strict=True):
        for p in policies:
            m, lo, hi = ospa_band(cs[p], cutoff)
            n = m.size
            ax.plot(np.arange(n), m, label=p)
            ax.fill_between(np.arange(n), lo, hi, alpha=0.2)
        ax.set_xlabel("step")
        ax.set_ylabel("OSPA (m)")
        ax.set_ylim(0.0, cutoff * 1.02)
        ax.set_title(f"OSPA of {what}", fontsize=9)
        ax.legend(title="policy", fontsize=8)
    fig.suptitle(f"OSPA over time: mean over seeds, 95% band (OSPA lies in [0, {cutoff:g}] m)",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "ospa.png")
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4), dpi=110)
    ax.boxplot([[r["final_ospa"] for r in rows if r["policy"] == p] for p in policies])
    ax.set_xticks(range(1, len(policies) + 1), policies, rotation=15)
    ax.set_ylabel("final OSPA (m), mean over robots")
    ax.set_ylim(0.0, cutoff * 1.02)
    ax.set_title(f"final OSPA per seed ({len(rows) // max(len(policies), 1)} seeds per policy; "
                 "box: quartiles, line: median)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "final_ospa.png")
    plt.close(fig)


OUTPUTS = """outputs (in --out):
  results.csv     one row per policy and seed, plain numbers; columns:
                  {columns}
  results.md      mean and 95% interval per policy, and what they mean
  ospa.png        mean OSPA over time per policy with its 95% band: the robots' own
                  estimates (mean over robots) and the team belief's
  final_ospa.png  box plot of the final OSPA per policy
  curves.npz      the mean-over-robots OSPA curve of every run ("POLICY|SEED") and the
                  team belief's ("team|POLICY|SEED")"""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description="Evaluate policies on the same seeds (OSPA, entropy, cardinality error, "
                    "failures).",
        epilog="policy specs (--policies, comma-separated):\n" + policy_specs_help() + "\n\n"
               + OUTPUTS.format(columns=textwrap.fill(", ".join(COLUMNS), 74,
                                                 subsequent_indent=" " * 18)),
        formatter_class=HelpFormatter)
    p.add_argument("--policies", default="mi_gradient,random,lawnmower",
                   help="comma-separated policy specs (listed below)")
    p.add_argument("--seeds", type=int, default=20, help="number of seeds N")
    p.add_argument("--seed-offset", type=int, default=0, help="first seed S (seeds S..S+N-1)")
    p.add_argument("--steps", type=int, default=None,
                   help="steps per episode (default: the config's max_cycles, 200)")
    p.add_argument("--out", default="out/eval", help="output directory")
    p.add_argument("--backend", choices=("process", "ray"), default="process",
                   help="run episodes in a local process pool, or as tasks on Ray")
    p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1),
                   help="processes of the pool (process backend), CPUs of a local Ray (ray "
                        "backend without --address)")
    p.add_argument("--address", default=None,
                   help="Ray cluster address for --backend ray (e.g. 'auto' or HEAD:6379); "
                        "default: a local Ray for this run")
    p.add_argument("--quick", action="store_true", help="tiny world, 2 seeds, 15 steps")
    add_env_options(p)
    return p


def _run_process(jobs, workers: int, advance) -> dict:
    results = {}
    if workers > 1:
        with ProcessPoolExecutor(workers) as pool:
            futs = {pool.submit(_one, j): (j[1], j[2]) for j in jobs}
            for f in as_completed(futs):
                results[futs[f]] = f.result()
                advance()
    else:
        for j in jobs:
            results[(j[1], j[2])] = _one(j)
            advance()
    return results


def _run_ray(jobs, address: str | None, workers: int, advance) -> dict:
    """One Ray task per episode (one CPU each) on the cluster at ``address``, or on a local Ray
    with ``workers`` CPUs; the project's packages are shipped with the tasks."""
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    try:
        import ray
    except ImportError as err:
        raise SystemExit("--backend ray needs Ray: pip install -e '.[rllib]' -c "
                         "constraints-rllib.txt (after torch==2.13.0)") from err
    from .ray_cluster import init_ray

    started = init_ray(address, workers)
    try:
        task = ray.remote(num_cpus=1)(_one)
        refs = {task.remote(j): (j[1], j[2]) for j in jobs}
        pending = list(refs)
        results = {}
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for r in done:
                results[refs[r]] = ray.get(r)
                advance()
        return results
    finally:
        if started:
            ray.shutdown()


def main(argv: list[str] | None = None) -> list[dict]:
    args = build_parser().parse_args(argv)
    console = Console()
    overrides = parse_overrides(args.config, scenario=args.scenario)
    if args.quick:
        overrides = {**QUICK, **overrides}
        args.seeds = min(args.seeds, 2)
        args.steps = args.steps or 15
    config = HazardSearchConfig.from_scenario(args.scenario, **overrides)
    policies = [p.strip() for p in args.policies.split(",") if p.strip()]
    if not policies:
        raise ValueError(f"--policies is empty ({args.policies!r}); specs:\n"
                         + policy_specs_help())
    if args.seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {args.seeds}")
    for p in policies:  # fail early on a bad spec (models are loaded by the workers only)
        check_policy_spec(p)
        note = horizon_note(p, config.max_cycles if args.steps is None else args.steps)
        if note and p.startswith("ppo:"):  # refused at act time: say why before starting
            raise ValueError(note)
        if note:
            console.print(f"note: {note}", markup=False, highlight=False, soft_wrap=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    seeds = list(range(args.seed_offset, args.seed_offset + args.seeds))
    hook = args.scenario if scenarios.get(args.scenario).has_reset_hook else None
    jobs = [(config.to_dict(), p, s, args.steps, hook) for p in policies for s in seeds]
    rows: list[dict] = []
    curves: dict[str, list[np.ndarray]] = {p: [] for p in policies}
    team_curves: dict[str, list[np.ndarray]] = {p: [] for p in policies}
    with progress("evaluate", len(jobs), "episodes", console) as prog:

        def advance():
            prog.advance(1)

        if args.backend == "ray":
            results = _run_ray(jobs, args.address, args.workers, advance)
        else:
            results = _run_process(jobs, args.workers, advance)
    for p in policies:
        for s in seeds:
            row, curve, team_curve = results[(p, s)]
            rows.append(row)
            curves[p].append(curve)
            team_curves[p].append(team_curve)
    with open(out / "results.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    table = summarize(rows, policies)
    steps = args.steps or config.max_cycles
    header = (f"Seeds {seeds[0]}..{seeds[-1]}, {steps} steps, config overrides: "
              f"{overrides or 'none'}\n\n")
    (out / "results.md").write_text(header + table + "\n\n" + textwrap.fill(LEGEND, 100)
                                    + "\n")
    np.savez(out / "curves.npz", **{f"{p}|{s}": results[(p, s)][1] for p in policies
                                   for s in seeds},
             **{f"team|{p}|{s}": results[(p, s)][2] for p in policies for s in seeds})
    plot(curves, rows, policies, out, team_curves=team_curves)
    print(header + table)  # plain print: a markdown row must never wrap (under a pipe rich
    # would wrap it at 80 columns)
    print("wrote " + ", ".join(str(out / f) for f in (
        "results.csv", "results.md", "ospa.png", "final_ospa.png", "curves.npz")))
    return rows


if __name__ == "__main__":
    from .cli import script_main

    raise SystemExit(script_main(main, "baselines.evaluate"))
