"""The paper's trial: the MI-gradient reference policy on the default scenario (Sec. VI, Fig. 6).

Runs one seeded episode (4 robots, up to 4 targets and 2 hazards, base station at (1, 1), failed
robots replaced from it) and writes into ``--out`` (default ``out/``):

- ``fig6.png``: the paper's Fig. 6 as one picture (paths with the true targets and hazards;
  target occupancy on the adaptive grid; entropy and number of cells over time; hazard occupancy),
  drawn from robot 0's belief;
- ``run.gif``: an animation of the run (every ``--gif-every`` steps; ``--no-gif`` skips it);
- ``summary.json``: final OSPA, expected and true target count, failures, steps, wall time;

and prints the summary.  ``python -m baselines.run_gradient_policy --help`` lists the options.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from agents.mi_gradient import MIGradientPolicy
from hazard_search_env.env.rendering import fig6, figure_to_rgb, render_frame

from .common import HelpFormatter, add_env_options, env_config, run_episode
from .progress import progress


def summary_table(summary: dict, title: str) -> Table:
    """The summary for a person: units and sensible rounding (``summary.json`` keeps the plain
    numbers)."""
    def num(x, fmt, unit=""):
        return "-" if x is None else f"{x:{fmt}}{unit}"

    ttm = summary["steps_to_ospa_below_1m"]
    cut = summary["ff_clique_cut_share"]
    rows = [
        ("MI approximation", str(summary["method"])),
        ("steps", str(summary["steps"])),
        ("final OSPA, mean over robots", num(summary["final_ospa_mean"], ".2f", " m")),
        ("final OSPA, robot 0", num(summary["final_ospa_robot0"], ".2f", " m")),
        ("expected targets (robot 0) / true",
         f"{summary['expected_targets_robot0']:.2f} / {summary['true_targets']}"),
        ("true hazards", str(summary["true_hazards"])),
        ("failures (robots replaced)", str(summary["failures"])),
        ("final entropy, mean over robots", num(summary["final_entropy_mean"], ".2f", " nats")),
        ("first step with OSPA < 1 m", "never" if ttm is None else str(ttm)),
        ("FF cliques cut by R_c (robot-steps)", "-" if cut is None else f"{100 * cut:.0f}%"),
        ("wall time", num(summary["wall_time_s"], ".1f", " s")),
    ]
    table = Table(title=title)
    table.add_column("quantity")
    table.add_column("value", justify="right")
    for k, v in rows:
        table.add_row(k, v)
    return table


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog="writes OUT/fig6.png (the paper's Fig. 6 from robot 0's belief), OUT/run.gif "
               "(unless --no-gif) and OUT/summary.json (plain numbers), and prints the summary",
        formatter_class=HelpFormatter)
    p.add_argument("--seed", type=int, default=0, help="scenario and env seed")
    p.add_argument("--steps", type=int, default=None,
                   help="episode length (default: the config's max_cycles, 200)")
    p.add_argument("--method", default=None,
                   help="MI approximation: ff, full, sn, pw, fi (default: the config's "
                        "approximation, ff)")
    p.add_argument("--out", default="out", help="output directory")
    p.add_argument("--gif-every", type=int, default=2, help="GIF frame every N steps")
    p.add_argument("--no-gif", action="store_true", help="skip the animated GIF")
    add_env_options(p)
    return p


def main(argv: list[str] | None = None) -> dict:
    args = build_parser().parse_args(argv)
    console = Console()
    config = env_config(args)
    steps = args.steps or config.max_cycles
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    policy = MIGradientPolicy(args.method)
    frames: list[np.ndarray] = []
    fig_holder: dict = {}

    with progress("MI-gradient trial", steps, "steps", console) as prog:

        def on_step(env, t, infos):
            i0 = infos["robot_0"]
            prog.advance(1, f"OSPA {i0['ospa']:.2f} m  H {i0['entropy']:.2f}  "
                            f"cells {i0['n_cells']}")
            if not args.no_gif and (t % args.gif_every == 0 or not env.agents):
                fig_holder["fig"] = render_frame(env.world, env.estimators[0],
                                                 env.entropy_history[0], env.cells_history[0],
                                                 fig=fig_holder.get("fig"), step=t)
                frames.append(figure_to_rgb(fig_holder["fig"]))

        t0 = time.perf_counter()
        res, env = run_episode(config, policy, args.seed, steps=steps, on_step=on_step)
        wall = time.perf_counter() - t0

    e = env.estimators[0]
    fig6(env.world, e, env.entropy_history[0], env.cells_history[0], path=out / "fig6.png")
    if frames:
        import imageio.v2 as imageio

        imageio.mimsave(out / "run.gif", frames, duration=0.1, loop=0)
    summary = {
        "seed": args.seed,
        "method": policy.method_for(config),
        "steps": res.steps,
        "final_ospa_mean": float(res.ospa[-1].mean()),
        "final_ospa_robot0": float(res.ospa[-1, 0]),
        "expected_targets_robot0": float(res.expected_targets[-1, 0]),
        "true_targets": res.n_true_targets,
        "true_hazards": len(env.world.hazards),
        "failures": res.failures,
        "final_entropy_mean": float(res.entropy[-1].mean()),
        "steps_to_ospa_below_1m": res.time_to_ospa(1.0),
        "wall_time_s": round(wall, 2),
        "ff_clique_cut_share": res.extra.get("ff_cut_share"),
        "outputs": [str(out / "fig6.png")] + ([str(out / "run.gif")] if frames else []),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    console.print(summary_table(summary, title=f"MI-gradient ({summary['method']}) trial, "
                                               f"seed {args.seed}"))
    written = [*summary["outputs"], str(out / "summary.json")]
    console.print("wrote " + ", ".join(written))
    return summary


if __name__ == "__main__":
    from .cli import script_main

    raise SystemExit(script_main(main, "baselines.run_gradient_policy"))
