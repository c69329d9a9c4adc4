"""Compare grid-refinement rules and thresholds for the reference policy (Sec. V choices).

Runs ``baselines.evaluate`` for the MI-gradient policy under each variant (refinement rule,
``tau_o``, ``tau_e``) on the same seeds and writes ``DIR/refinement.md`` with one row per variant
(final OSPA, final entropy, cardinality error, failures, share of runs reaching OSPA < 1 m, and
the variant's wall time).  Tuning seeds default to ``100..111``, apart from the evaluation seeds
``0..19``, so the chosen default is not fitted to the seeds it is reported on.

Example: ``python -m baselines.compare_refinement --seeds 12 --out out/refinement``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from . import evaluate
from .common import HelpFormatter, add_env_options

VARIANTS = [
    ("paper", 0.6, 0.05),
    ("paper", 0.5, 0.05),
    ("conserving", 0.6, 0.05),
    ("conserving", 0.5, 0.05),
    ("conserving", 0.7, 0.05),
    ("conserving", 0.6, 0.1),
    ("conserving", 0.4, 0.05),
]


def main(argv: list[str] | None = None) -> str:
    p = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog="writes OUT/refinement.md (one row per variant) and, per variant, the evaluation "
               "outputs in OUT/RULE_TAUO_TAUE/ (results.csv, results.md, ospa.png, "
               "final_ospa.png, curves.npz)\n\nbuilt-in variants (rule:tau_o:tau_e): "
               + ", ".join(f"{r}:{o}:{e}" for r, o, e in VARIANTS),
        formatter_class=HelpFormatter)
    p.add_argument("--seeds", type=int, default=12, help="tuning seeds per variant")
    p.add_argument("--seed-offset", type=int, default=100,
                   help="first tuning seed (apart from the evaluation seeds 0..19)")
    p.add_argument("--steps", type=int, default=None,
                   help="steps per episode (default: the config's max_cycles, 200)")
    p.add_argument("--workers", type=int, default=2, help="evaluation processes")
    p.add_argument("--out", default="out/refinement", help="output directory")
    p.add_argument("--variants", default=None,
                   help="comma-separated rule:tau_o:tau_e (default: the built-in list below)")
    p.add_argument("--quick", action="store_true", help="tiny smoke run (2 variants)")
    add_env_options(p)
    args = p.parse_args(argv)
    out = Path(args.out)
    variants = VARIANTS[::2][:2] if args.quick else VARIANTS
    if args.variants:
        variants = []
        for v in args.variants.split(","):
            parts = v.split(":")
            try:
                r, o, e = parts
                variants.append((r, float(o), float(e)))
            except ValueError as err:
                raise ValueError(f"--variants: {v!r} is not rule:tau_o:tau_e (e.g. "
                                 "conserving:0.6:0.05)") from err
    lines = ["| rule | tau_o | tau_e | final OSPA (m) | final entropy (nats) | card. error | "
             "failures | OSPA < 1 m reached | wall (s) |", "|" + "---|" * 9]
    for rule, tau_o, tau_e in variants:
        sub = out / f"{rule}_{tau_o}_{tau_e}"
        cli = ["--policies", "mi_gradient", "--seeds", str(args.seeds), "--seed-offset",
               str(args.seed_offset), "--out", str(sub), "--workers", str(args.workers),
               "--scenario", args.scenario, "--config", *args.config, f"refine_rule={rule}",
               f"tau_o={tau_o}", f"tau_e={tau_e}"]
        if args.steps:
            cli += ["--steps", str(args.steps)]
        if args.quick:
            cli.append("--quick")
        t0 = time.perf_counter()
        rows = evaluate.main(cli)
        wall = time.perf_counter() - t0

        def stat(key, rows=rows):
            x = np.array([float(r[key]) for r in rows])
            h = 1.96 * x.std(ddof=1) / np.sqrt(len(x)) if len(x) > 1 else float("nan")
            return evaluate.format_interval(float(x.mean()), float(h), *evaluate.BOUNDS[key])

        reached = sum(r["steps_to_ospa_1m"] != "" for r in rows)
        lines.append(f"| {rule} | {tau_o} | {tau_e} | {stat('final_ospa')} | "
                     f"{stat('final_entropy')} | {stat('cardinality_error')} | "
                     f"{stat('failures')} | {reached}/{len(rows)} | {wall:.0f} |")
    seeds = f"seeds {args.seed_offset}..{args.seed_offset + args.seeds - 1}"
    table = f"Reference policy (mi_gradient:ff), {seeds}, mean ± 95% interval\n\n" + \
        "\n".join(lines) + "\n"
    out.mkdir(parents=True, exist_ok=True)
    (out / "refinement.md").write_text(table)
    print(table)
    print(f"wrote {out / 'refinement.md'} (and each variant's evaluation in {out}/RULE_TAUO_TAUE/)")
    return table


if __name__ == "__main__":
    from .cli import script_main

    raise SystemExit(script_main(main, "baselines.compare_refinement"))
