"""Paired comparison of two policies on the same seeds, from ``evaluate``'s ``results.csv``.

Example::

    python -m baselines.paired --results out/eval_a/results.csv out/eval_b/results.csv \\
        --policy learned:models/rl_paper --against mi_gradient

For every seed both policies ran (rows may come from several CSV files), the differences
``policy - against`` of final OSPA (``--metric``, default ``final_ospa``; ``team_final_ospa``
in ``large``) and of failures: their means with a paired 95% interval (``t`` quantile), the
ratio of the means, on how many seeds the policy is better (lower), and the ratio of the time
spent deciding (``act_seconds``).  Prints a markdown table and writes it to ``--out`` if given.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np
from scipy import stats

from .common import HelpFormatter

__all__ = ["main", "build_parser", "paired"]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="hazard-search paired", description=__doc__.split("\n")[0],
                                formatter_class=HelpFormatter)
    p.add_argument("--results", nargs="+", required=True, help="evaluate's results.csv files")
    p.add_argument("--policy", required=True, help="the policy compared")
    p.add_argument("--against", required=True, help="the policy it is compared against")
    p.add_argument("--metric", default="final_ospa", help="the OSPA column")
    p.add_argument("--out", default=None, help="writes the markdown table there too")
    return p


def _interval(d: np.ndarray) -> tuple[float, float]:
    if len(d) < 2:
        return float(d.mean()), 0.0
    h = float(stats.t.ppf(0.975, len(d) - 1) * d.std(ddof=1) / np.sqrt(len(d)))
    return float(d.mean()), h


def paired(rows: list[dict], policy: str, against: str, metric: str = "final_ospa") -> dict:
    """The paired statistics of the module docstring from evaluate's rows."""
    by = {}
    for r in rows:
        by.setdefault(r["policy"], {})[int(r["seed"])] = r
    for name in (policy, against):
        if name not in by:
            raise ValueError(f"no rows of policy {name!r}; have {sorted(by)}")
    seeds = sorted(set(by[policy]) & set(by[against]))
    if not seeds:
        raise ValueError(f"{policy!r} and {against!r} share no seed")

    def col(name, key):
        return np.array([float(by[name][s][key]) for s in seeds])

    a, b = col(policy, metric), col(against, metric)
    fa, fb = col(policy, "failures"), col(against, "failures")
    ta, tb = col(policy, "act_seconds"), col(against, "act_seconds")
    d, h = _interval(a - b)
    df, hf = _interval(fa - fb)
    return {"seeds": seeds, "n": len(seeds), "policy_mean": float(a.mean()),
            "against_mean": float(b.mean()), "ratio": float(a.mean() / b.mean()),
            "diff": d, "diff_ci95": h, "better": int((a < b).sum()),
            "worse": int((a > b).sum()), "policy_failures": float(fa.mean()),
            "against_failures": float(fb.mean()), "failures_diff": df,
            "failures_diff_ci95": hf, "decision_speedup": float(tb.sum() / max(ta.sum(), 1e-12))}


def table(res: dict, policy: str, against: str, metric: str) -> str:
    s = res["seeds"]
    return "\n".join([
        f"Seeds {s[0]}..{s[-1]} ({res['n']}), metric `{metric}`, `{policy}` against "
        f"`{against}`; intervals: paired 95% (t).",
        "",
        "| quantity | value |",
        "|---|---|",
        f"| mean {metric}: {policy} | {res['policy_mean']:.3f} m |",
        f"| mean {metric}: {against} | {res['against_mean']:.3f} m |",
        f"| ratio of the means | {res['ratio']:.3f} |",
        f"| paired difference | {res['diff']:+.3f} ± {res['diff_ci95']:.3f} m |",
        f"| seeds where {policy} is better / worse | {res['better']} / {res['worse']} |",
        f"| mean failures: {policy} / {against} | {res['policy_failures']:.2f} / "
        f"{res['against_failures']:.2f} |",
        f"| paired failure difference | {res['failures_diff']:+.2f} ± "
        f"{res['failures_diff_ci95']:.2f} |",
        f"| decision time, {against} / {policy} | {res['decision_speedup']:.1f}x |",
    ])


def main(argv: list[str] | None = None) -> dict:
    args = build_parser().parse_args(argv)
    rows: list[dict] = []
    for path in args.results:
        with open(path, newline="") as fh:
            rows.extend(csv.DictReader(fh))
    res = paired(rows, args.policy, args.against, args.metric)
    text = table(res, args.policy, args.against, args.metric)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")
    return res


if __name__ == "__main__":
    from .cli import script_main

    raise SystemExit(script_main(main, "baselines.paired"))
