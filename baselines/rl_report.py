"""The learning-curve figure of a :mod:`baselines.train_rl` run, with the reference and the
lawnmower on the same validation episodes.

Example::

    python -m baselines.rl_report --run out/rl_paper

reads ``RUN/curve.csv`` and ``RUN/final/meta.json`` (the validation seed, number of
environments, scenario and overrides), runs every ``--policies`` entry once on those batched
validation episodes through the bridge (:func:`agents.learned.vec_rl.evaluate_policy`; cached
in ``RUN/validation_baselines.json``), and writes ``RUN/learning_curve.png``: mean final OSPA
(m) against agent-steps with its 95% interval shaded, and each baseline as a line with its
interval as a band.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np

from .common import HelpFormatter, make_policy, parse_overrides

__all__ = ["main", "build_parser", "baselines_on_validation", "plot_curve"]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="hazard-search rl-report",
                                description=__doc__.split("\n")[0],
                                formatter_class=HelpFormatter)
    p.add_argument("--run", required=True, help="a baselines.train_rl output directory")
    p.add_argument("--policies", default="mi_gradient,lawnmower",
                   help="baselines drawn as lines")
    p.add_argument("--baseline-envs", type=int, default=None,
                   help="run the baselines on the first N validation environments only "
                        "(environment b's episode depends only on the seed and b, so these are "
                        "episodes of the validation set; default: all of them)")
    p.add_argument("--before", nargs="*", default=[], metavar="DIR",
                   help="earlier stages' directories (their curve.csv), drawn as their own "
                        "series: a stage continued from a checkpoint follows on in agent-steps "
                        "(its validation episodes may differ)")
    p.add_argument("--out", default=None,
                   help="figure path (writes RUN/learning_curve.png by default)")
    return p


def _ci(x) -> float:
    x = np.asarray(x, dtype=np.float64)
    return float(1.96 * x.std(ddof=1) / np.sqrt(len(x))) if len(x) > 1 else 0.0


def baselines_on_validation(run: Path, policies: list[str], meta: dict,
                            num_envs: int | None = None) -> dict:
    """Each policy's validation OSPA and failures on the first ``num_envs`` (default: all)
    validation environments (cached in the run directory)."""
    from agents.learned.vec_rl import evaluate_policy

    cache = run / "validation_baselines.json"
    got = json.loads(cache.read_text()) if cache.exists() else {}
    a = meta["args"]
    n = int(a["eval_envs"] if num_envs is None else num_envs)
    if not 1 <= n <= a["eval_envs"]:
        raise ValueError(f"--baseline-envs must be in [1, {a['eval_envs']}] (the run's "
                         f"validation environments), got {n}")
    overrides = parse_overrides(a.get("config") or [], scenario=a["scenario"])
    for spec in policies:
        if spec in got and len(got[spec]["ospa"]) == n:
            continue
        res = evaluate_policy(make_policy(spec), a["scenario"], num_envs=n,
                              seed=a["eval_seed"], **overrides)
        key = "ospa" if a.get("score", "own") == "own" else "team_ospa"
        got[spec] = {"ospa": res[key].tolist(), "own_ospa": res["ospa"].tolist(),
                     "team_ospa": res["team_ospa"].tolist(),
                     "failures": res["failures"].tolist()}
        cache.write_text(json.dumps(got, indent=1))
        print(f"{spec}: validation OSPA {np.mean(got[spec]['ospa']):.3f} +- "
              f"{_ci(got[spec]['ospa']):.3f} m, "
              f"failures {res['mean_failures']:.2f}", flush=True)
    return got


def _stage_label(run: Path) -> str:
    """An earlier stage's legend entry: its directory and validation episodes."""
    meta = run / "final" / "meta.json"
    if meta.exists():
        a = json.loads(meta.read_text())["args"]
        return f"earlier stage: {run} ({a['eval_envs']} validation episodes, seed {a['eval_seed']})"
    return f"earlier stage: {run}"


def read_curve(run: Path) -> list[dict]:
    """A run's ``curve.csv`` rows as floats."""
    with open(run / "curve.csv", newline="") as fh:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(fh)]


def plot_curve(curve: list[dict], lines: dict, path: Path, title: str,
               label: str = "PPO from the clone (validation)",
               before: dict[str, list[dict]] | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = np.array([r["agent_steps"] for r in curve], dtype=np.float64)
    y = np.array([r["ospa"] for r in curve])
    h = np.array([r["ospa_ci95"] for r in curve])
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(x, y, color="C0", label=label)
    ax.fill_between(x, y - h, y + h, color="C0", alpha=0.2)
    for j, (name, rows) in enumerate((before or {}).items()):
        bx = np.array([r["agent_steps"] for r in rows], dtype=np.float64)
        by = np.array([r["ospa"] for r in rows])
        bh = np.array([r["ospa_ci95"] for r in rows])
        ax.plot(bx, by, color="0.4", ls=(0, (1, 1 + j)), label=name)
        ax.fill_between(bx, by - bh, by + bh, color="0.5", alpha=0.12)
    for k, (name, res) in enumerate(lines.items(), start=1):
        m, ci = float(np.mean(res["ospa"])), _ci(res["ospa"])
        ax.axhline(m, color=f"C{k}", ls="--", label=name)
        ax.axhspan(m - ci, m + ci, color=f"C{k}", alpha=0.12)
    ax.set_xlabel("agent-steps")
    ax.set_ylabel("mean final OSPA (m)")
    ax.set_title(title)
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> Path:
    args = build_parser().parse_args(argv)
    run = Path(args.run)
    curve = read_curve(run)
    meta = json.loads((run / "final" / "meta.json").read_text())
    policies = [p.strip() for p in args.policies.split(",") if p.strip()]
    lines = baselines_on_validation(run, policies, meta, args.baseline_envs)
    a = meta["args"]
    n = len(next(iter(lines.values()))["ospa"]) if lines else a["eval_envs"]
    names = {(f"{p} (first {n} of them)" if n < a["eval_envs"] else p): lines[p]
             for p in policies}
    before = {_stage_label(Path(d)): read_curve(Path(d)) for d in args.before}
    start = ("the clone" if not a.get("prior_agent_steps")
             else f"an earlier stage's checkpoint, {a['prior_agent_steps']:,} agent-steps")
    out = Path(args.out) if args.out else run / "learning_curve.png"
    plot_curve(curve, names, out,
               f"{a['scenario']} (factored), {a['eval_envs']} validation episodes "
               f"(seed {a['eval_seed']})", label=f"PPO from {start} (validation)",
               before=before)
    print(f"wrote {out}")
    return out


if __name__ == "__main__":
    from .cli import script_main

    raise SystemExit(script_main(main, "baselines.rl_report"))
