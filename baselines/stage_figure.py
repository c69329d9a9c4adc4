"""A training-stages figure from ``evaluate``'s CSVs: a metric on the evaluation seeds against
the labelled (or agent-) steps each stage had used, with baselines as lines.

Example (the ``large`` DAgger stages of ``docs/learned.md``)::

    python -m baselines.stage_figure --results out/eval_large_6000/results.csv \\
        out/eval_large_6000_cd/results.csv out/eval_large_6000_e/results.csv \\
        --stage "clone=learned:models/learned_default@0" \\
        --stage "c=learned:out/learned_large_c@76800" \\
        --stage "d=learned:out/learned_large_d@153600" \\
        --stage "e=learned:out/learned_large_e@307200" \\
        --baselines mi_gradient,lawnmower --metric team_final_ospa \\
        --xlabel "labelled robot-steps in large" --out docs/large_stages.png

Each stage is ``LABEL=POLICY@STEPS``: the policy's rows (by the CSV's ``policy`` column) give a
mean and a 95% interval (normal approximation, as ``evaluate``'s tables), drawn at ``STEPS``;
the stages are joined in the order given. Every stage and baseline must have rows on the same
seeds (a comparison over different seeds would mislead): the figure is refused otherwise.
"""

from __future__ import annotations

import argparse
import csv
from collections import defaultdict
from pathlib import Path

import numpy as np

from .common import HelpFormatter

__all__ = ["main", "build_parser", "parse_stage", "read_rows"]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="hazard-search stage-figure", description=__doc__.split(
        "\n\n")[0], formatter_class=HelpFormatter)
    p.add_argument("--results", nargs="+", required=True, help="evaluate's results.csv files")
    p.add_argument("--stage", action="append", required=True, metavar="LABEL=POLICY@STEPS",
                   help="a stage: its label, its policy spec as in the CSV, the steps it used")
    p.add_argument("--baselines", default="mi_gradient,lawnmower",
                   help="policies drawn as horizontal lines with their interval as a band")
    p.add_argument("--metric", default="final_ospa", help="the CSV column drawn")
    p.add_argument("--xlabel", default="training steps")
    p.add_argument("--title", default=None)
    p.add_argument("--out", required=True, help="writes the figure there (.png)")
    return p


def parse_stage(text: str) -> tuple[str, str, float]:
    """``LABEL=POLICY@STEPS`` -> ``(label, policy, steps)``."""
    label, sep, rest = text.partition("=")
    policy, sep2, steps = rest.rpartition("@")
    if not (sep and sep2 and label and policy):
        raise ValueError(f"--stage must be LABEL=POLICY@STEPS, got {text!r}")
    try:
        x = float(steps)
    except ValueError:
        raise ValueError(f"--stage {text!r}: STEPS must be a number, got {steps!r}") from None
    if not np.isfinite(x) or x < 0:
        raise ValueError(f"--stage {text!r}: STEPS must be finite and >= 0, got {steps!r}")
    return label, policy, x


def read_rows(paths: list[str], metric: str) -> dict[str, dict[int, float]]:
    """``{policy: {seed: value}}`` of ``metric`` from the CSVs (a repeated (policy, seed) is
    refused)."""
    got: dict[str, dict[int, float]] = defaultdict(dict)
    for path in paths:
        with open(path, newline="") as fh:
            for row in csv.DictReader(fh):
                if metric not in row:
                    raise ValueError(f"{path} has no column {metric!r}")
                seed = int(row["seed"])
                if seed in got[row["policy"]]:
                    raise ValueError(f"{row['policy']} seed {seed} appears twice in --results")
                got[row["policy"]][seed] = float(row[metric])
    return dict(got)


def _mean_ci(values: list[float]) -> tuple[float, float]:
    x = np.asarray(values, dtype=np.float64)
    h = 1.96 * x.std(ddof=1) / np.sqrt(len(x)) if len(x) > 1 else 0.0
    return float(x.mean()), float(h)


def main(argv: list[str] | None = None) -> Path:
    args = build_parser().parse_args(argv)
    rows = read_rows(args.results, args.metric)
    stages = [parse_stage(s) for s in args.stage]
    bases = [b.strip() for b in args.baselines.split(",") if b.strip()]
    seeds = None
    for name in [p for _, p, _ in stages] + bases:
        if name not in rows:
            raise ValueError(f"no rows of {name!r} in --results (policies there: "
                             f"{sorted(rows)})")
        if seeds is None:
            seeds = set(rows[name])
        elif set(rows[name]) != seeds:
            raise ValueError(f"{name!r} was run on other seeds than the first stage: a figure "
                             f"over different seeds would mislead")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    xs = np.array([x for _, _, x in stages])
    ms, hs = zip(*(_mean_ci(list(rows[p].values())) for _, p, _ in stages), strict=True)
    ms, hs = np.array(ms), np.array(hs)
    ax.errorbar(xs, ms, yerr=hs, color="C0", marker="o", capsize=3, label="stages")
    for (label, _, x), m in zip(stages, ms, strict=True):
        ax.annotate(label, (x, m), textcoords="offset points", xytext=(6, 6))
    for k, name in enumerate(bases, start=1):
        m, h = _mean_ci(list(rows[name].values()))
        ax.axhline(m, color=f"C{k}", ls="--", label=name)
        ax.axhspan(m - h, m + h, color=f"C{k}", alpha=0.12)
    ax.set_xlabel(args.xlabel)
    ax.set_ylabel(f"mean {args.metric.replace('_', ' ').replace('ospa', 'OSPA')} (m)")
    ax.set_title(args.title or f"{len(seeds)} evaluation seeds ({min(seeds)}-{max(seeds)}), "
                               "mean and 95% interval")
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    out = Path(args.out)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    print(f"wrote {out}")
    return out


if __name__ == "__main__":
    from .cli import script_main

    raise SystemExit(script_main(main, "baselines.stage_figure"))
