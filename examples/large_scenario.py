"""The ``large`` scenario (100 m, 32 robots, the factored belief) with a figure.

Runs a lawnmower sweep (cheap; ``--policy mi_gradient`` runs the reference, about half a
second per step) for ``--steps`` steps and writes ``large.png``: (a) the robots' paths with the
true targets and hazards, (b) the target occupancy of a *team belief* fed every robot's reading
(evaluation only, as ``hazard-search evaluate`` keeps it: with one-hop exchange a robot's own
map of this world stays mostly prior, so the team's is the one to look at).  From the
repository root::

    python -m examples.large_scenario --steps 60 --out out/large
"""

from __future__ import annotations

import argparse
from pathlib import Path

from matplotlib.figure import Figure

from agents.registry import make_policy
from hazard_search_env import hazard_search_v0
from hazard_search_env.core.metrics import ospa_and_gospa
from hazard_search_env.env.rendering import draw_cells, draw_scene


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=60, help="steps to run (the episode has 300)")
    p.add_argument("--robots", type=int, default=32)
    p.add_argument("--policy", default="lawnmower", help="a policy spec, e.g. mi_gradient")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="out/large")
    args = p.parse_args(argv)

    env = hazard_search_v0.parallel_env(scenario="large", n_robots=args.robots)
    obs, infos = env.reset(seed=args.seed)
    policy = make_policy(args.policy)
    policy.reset(args.seed)
    team = env.new_belief()  # the config's kind (factored), at the prior
    for _ in range(args.steps):
        if not env.agents:
            break
        obs, rewards, term, trunc, infos = env.step(
            policy.act({a: env.view(a) for a in obs}, obs))
        team.incorporate(env.last_readings)  # every robot's reading of this step

    truth = env.world.targets
    own = [infos[a]["ospa"] for a in env.possible_agents]
    summary = {"steps": env.t, "robots": env.config.n_robots,
               "failures": int(env.world.failures.sum()),
               "robots_own_ospa_mean": float(sum(own) / len(own)),
               "team_ospa": float(ospa_and_gospa(team.map_positions(), truth)[0])}

    fig = Figure(figsize=(10.0, 4.8), dpi=90)
    ax0, ax1 = fig.subplots(1, 2)
    draw_scene(ax0, env.world, team, show_footprints=False, show_hazard_belief=False,
               title=f"(a) {args.policy}: paths and truth, step {env.t}", legend=False)
    pc = draw_cells(ax1, team.target_bounds, team.target_occupancy(), edgecolor="none")
    ax1.plot(truth[:, 0], truth[:, 1], "D", color="#f28e2b", mec="k", ms=4, ls="none")
    ax1.set_title(f"(b) team belief's target occupancy (OSPA {summary['team_ospa']:.2f} m)",
                  fontsize=9)
    ax1.set_xlim(0, env.config.width)
    ax1.set_ylim(0, env.config.height)
    ax1.set_aspect("equal")
    fig.colorbar(pc, ax=ax1, fraction=0.046, label="P(cell holds a target)")
    fig.tight_layout()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "large.png")
    summary["figure"] = str(out / "large.png")
    print(summary)
    return summary


if __name__ == "__main__":
    main()
