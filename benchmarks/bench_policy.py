"""Decision time of the reference policy (``MIGradientPolicy``) per robot, gradient vs planner.

For each scenario one seeded episode of ``--steps`` steps is run with the reference policy
(the harness's loop: ``env.view`` for every robot, then ``policy.act``).  The policy's two
parts are timed on the instance, without changing it: ``gradient`` (the belief's clique MI
gradient, asked for every robot at every step) and ``_fallback`` (the critical-point planner,
only where the gradient vanishes).  Printed per scenario, in milliseconds per robot decision:

* ``decide mean / max``: the whole ``act`` time of a step divided by the robots deciding, mean
  and max over steps;
* ``grad mean / max``: the gradient's time per call;
* ``plan mean / max`` and ``plan calls``: the planner's time per call and how often it ran;
* ``forced plan``: the planner asked for every robot at every ``--forced-every``-th step by a
  second policy instance (its own caches), so large worlds measure the planner even when the
  gradient rarely vanishes; mean and max per call.

Scenarios (exact belief; the larger ones are kept short, the exact belief gets slow):

* ``default``: the paper scenario (20 m, 4 robots);
* ``40m-8``: 40 m, 8 robots, ``root_cells=(8, 8)``, ``max_leaves=96``, ``max_targets=3``,
  ``hazard_cells=(16, 16)`` (2.5 m hazard cells as in the paper);
* ``100m-4``: 100 m, 4 robots, a coarse exact belief (``root_cells=(4, 4)``, 25 m leaves,
  ``hazard_cells=(16, 16)``, 6.25 m hazard cells): the planner at 100 m;
* ``100m-32``: the same world with 32 robots (started on a 3 m arc): the gradient at 32 robots
  (without a clique cap the clustered start asks for a 32-robot clique, which the MI code
  refuses; the row then says so).

Run: ``OMP_NUM_THREADS=1 python benchmarks/bench_policy.py`` (``--only default`` for one row,
``--profile NAME`` for a cProfile summary of that scenario's episode).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

import numpy as np

from agents.mi_gradient import MIGradientPolicy
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.env.parallel import HazardSearchParallelEnv

SCENARIOS: dict[str, tuple[dict, int]] = {
    # name: (config overrides, default steps)
    "default": ({}, 200),
    "40m-8": ({"width": 40.0, "height": 40.0, "n_robots": 8, "root_cells": (8, 8),
               "max_leaves": 96, "max_targets": 3, "hazard_cells": (16, 16)}, 40),
    "100m-4": ({"width": 100.0, "height": 100.0, "n_robots": 4, "root_cells": (4, 4),
                "min_leaf_size": 6.25, "max_leaves": 48, "max_targets": 3,
                "hazard_cells": (16, 16), "base_station": (2.0, 2.0)}, 40),
    "100m-32": ({"width": 100.0, "height": 100.0, "n_robots": 32, "root_cells": (4, 4),
                 "min_leaf_size": 6.25, "max_leaves": 48, "max_targets": 3,
                 "hazard_cells": (16, 16), "base_station": (2.0, 2.0),
                 "start_arc_radius": 3.0}, 15),
}


class _Timed:
    """Wrap ``policy.gradient`` and ``policy._fallback`` on the instance and record call times."""

    def __init__(self, policy) -> None:
        self.grad: list[float] = []
        self.plan: list[float] = []
        for name, sink in (("gradient", self.grad), ("_fallback", self.plan)):
            inner = getattr(policy, name)

            def timed(view, _inner=inner, _sink=sink):
                t0 = time.perf_counter()
                out = _inner(view)
                _sink.append(time.perf_counter() - t0)
                return out

            setattr(policy, name, timed)


def run(name: str, steps: int, seed: int, forced_every: int, policy_kwargs: dict) -> dict:
    """One episode of scenario ``name``; times in seconds."""
    over, _ = SCENARIOS[name]
    cfg = HazardSearchConfig().replace(max_cycles=steps, **over)
    env = HazardSearchParallelEnv(cfg)
    obs, _ = env.reset(seed=seed)
    policy = MIGradientPolicy(**policy_kwargs)
    policy.reset(seed)
    timed = _Timed(policy)
    forced_policy = MIGradientPolicy(**policy_kwargs)
    forced: list[float] = []
    per_robot: list[float] = []
    t = 0
    while env.agents:
        views = {a: env.view(a) for a in obs}
        t0 = time.perf_counter()
        actions = policy.act(views, obs)
        per_robot.append((time.perf_counter() - t0) / max(1, len(views)))
        if forced_every and t % forced_every == 0:
            for a in obs:
                f0 = time.perf_counter()
                forced_policy._fallback(views[a])
                forced.append(time.perf_counter() - f0)
        obs, *_ = env.step(actions)
        t += 1
    return {"decide": per_robot, "grad": timed.grad, "plan": timed.plan, "forced": forced,
            "robots": cfg.n_robots, "steps": t}


def _ms(values: list[float], fn) -> str:
    return f"{1e3 * fn(values):8.2f}" if values else "       -"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", choices=sorted(SCENARIOS), default=None)
    parser.add_argument("--steps", type=int, default=None, help="override every scenario's steps")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--forced-every", type=int, default=10)
    parser.add_argument("--profile", choices=sorted(SCENARIOS), default=None)
    args = parser.parse_args(argv)
    names = args.only or list(SCENARIOS)
    if args.profile:
        prof = cProfile.Profile()
        prof.enable()
        run(args.profile, args.steps or SCENARIOS[args.profile][1], args.seed, 0, {})
        prof.disable()
        pstats.Stats(prof).sort_stats("cumulative").print_stats(30)
        return
    print(f"{'scenario':>9} {'robots':>6} {'steps':>5} | {'decide mean':>11} {'max':>8} | "
          f"{'grad mean':>9} {'max':>8} | {'plan mean':>9} {'max':>8} {'calls':>5} | "
          f"{'forced plan':>11} {'max':>8}   (ms per robot decision / call)")
    for name in names:
        steps = args.steps or SCENARIOS[name][1]
        try:
            r = run(name, steps, args.seed, args.forced_every, {})
        except ValueError as exc:  # e.g. a clique beyond the MI code's 20 robots
            print(f"{name:>9} fails: {exc}", flush=True)
            continue
        print(f"{name:>9} {r['robots']:>6} {r['steps']:>5} | {_ms(r['decide'], np.mean):>11} "
              f"{_ms(r['decide'], np.max)} | {_ms(r['grad'], np.mean):>9} "
              f"{_ms(r['grad'], np.max)} | {_ms(r['plan'], np.mean):>9} "
              f"{_ms(r['plan'], np.max)} {len(r['plan']):>5} | "
              f"{_ms(r['forced'], np.mean):>11} {_ms(r['forced'], np.max)}", flush=True)


if __name__ == "__main__":
    main()
