"""A scenario of your own, registered in one file.

Defines ``Corridor`` (a 60 m x 10 m corridor with one hazard in the middle of every episode),
registers it with :func:`hazard_search_env.scenarios.register`, and runs the lawnmower on it.
Importing this module is what registers the name, so the command line sees it once the module
is imported; from Python::

    python -m examples.custom_scenario --steps 40

``parallel_env(scenario="corridor")`` (or ``scenario=Corridor()``) runs the hook at every reset;
a config from ``HazardSearchConfig.from_scenario("corridor")`` carries the fields only.
"""

from __future__ import annotations

import argparse

from agents.registry import make_policy
from hazard_search_env import hazard_search_v0, scenarios
from hazard_search_env.scenarios import Scenario, register


class Corridor(Scenario):
    name = "corridor"
    purpose = "A 60 m x 10 m corridor: does the team spread along one axis?"
    fields = {"width": 60.0, "height": 10.0, "n_robots": 4, "base_station": (1.0, 5.0),
              "belief": "factored", "max_cycles": 200}

    def reset_options(self, config, rng):
        """One hazard in the middle of the corridor, every episode (the targets and the start
        stay the world's own draws)."""
        return {"hazards": [[config.width / 2, config.height / 2]]}


if Corridor.name not in scenarios.names():  # importing twice (tests) registers once
    register(Corridor)


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=40)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--policy", default="lawnmower")
    args = p.parse_args(argv)
    env = hazard_search_v0.parallel_env(scenario="corridor")
    obs, infos = env.reset(seed=args.seed)
    policy = make_policy(args.policy)
    policy.reset(args.seed)
    for _ in range(args.steps):
        obs, rewards, term, trunc, infos = env.step(
            policy.act({a: env.view(a) for a in obs}, obs))
    summary = {"scenario": env.scenario.name, "world": (env.config.width, env.config.height),
               "hazards": env.world.hazards.tolist(), "targets": len(env.world.targets),
               "steps": env.t, "failures": int(env.world.failures.sum()),
               "entropy_robot_0": round(float(infos["robot_0"]["entropy"]), 3)}
    print(summary)
    return summary


if __name__ == "__main__":
    main()
