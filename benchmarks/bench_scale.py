"""How the env scales: steps/s over team size and world size, both beliefs, against MPE2.

Each configuration runs in a fresh process (so its peak memory is its own): reset, 5 steps of
uniform random actions (seeded), then the next ``--steps`` (40) steps are timed; MPE2's
``simple_spread`` with the *same number of agents* (continuous actions) is timed the same way
in the same process right after, and the ratio printed.  Peak memory is the process's maximum
resident set size (``ru_maxrss``), which includes Python, numpy and the imports (about
100 MB before any env is built).

Rows: the ``"large"`` preset (100 m, factored) with 4, 8, 16, 32 and 64 robots; worlds of 20,
50, 100 and 200 m with the preset's 32 robots (factored); the exact belief where it runs (the
paper's 20 m world with 4 and 8 robots, a 50 m world with 4 robots and 12.5 m root cells).
``--policy`` adds the reference policy's decision time per robot on the ``"large"`` preset
(``--policy-steps`` steps after reset).

Targets: ``large`` with random actions at least 0.5x MPE2 with the same agents;
agent-steps/s with the preset's robots at least half of that with 4 robots in the same world;
peak memory at most 3 GB.

Run: ``OMP_NUM_THREADS=1 python benchmarks/bench_scale.py``.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import resource
import time

import numpy as np

WARMUP = 5


def _timed_steps(env, steps: int, seed: int = 0) -> float:
    """Steps/s of ``steps`` random steps after ``WARMUP`` (episodes restarted if they end)."""
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    space = env.action_space(env.possible_agents[0])
    low, high = space.low, space.high

    def act():
        return {a: rng.uniform(low, high).astype(np.float32) for a in env.agents}

    for _ in range(WARMUP):
        env.step(act())
    t0 = time.perf_counter()
    for _ in range(steps):
        if not env.agents:
            env.reset(seed=seed + 1)
        env.step(act())
    return steps / (time.perf_counter() - t0)


def _mpe(n_agents: int, steps: int) -> float:
    try:
        from mpe2 import simple_spread_v4 as spread
    except ImportError:  # mpe2 < 1.2
        from mpe2 import simple_spread_v3 as spread
    env = spread.parallel_env(N=n_agents, continuous_actions=True,
                              max_cycles=WARMUP + steps + 1)
    return _timed_steps(env, steps)


def _measure(args) -> dict:
    scenario, overrides, steps = args
    from hazard_search_env.env.parallel import HazardSearchParallelEnv

    env = HazardSearchParallelEnv(scenario=scenario, **overrides)
    ours = _timed_steps(env, steps)
    n = env.config.n_robots
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    mpe = _mpe(n, steps)
    return {"steps_s": ours, "agent_steps_s": ours * n, "mpe": mpe, "peak": peak,
            "belief": env.config.belief, "world": env.config.width, "robots": n}


def _policy_time(args) -> dict:
    scenario, overrides, steps = args
    from agents.mi_gradient import MIGradientPolicy
    from hazard_search_env.env.parallel import HazardSearchParallelEnv

    env = HazardSearchParallelEnv(scenario=scenario, **overrides)
    obs, _ = env.reset(seed=0)
    policy = MIGradientPolicy()
    policy.reset(0)
    per_robot = []
    for _ in range(steps):
        views = {a: env.view(a) for a in obs}
        t0 = time.perf_counter()
        acts = policy.act(views, obs)
        per_robot.append((time.perf_counter() - t0) / len(obs))
        obs, *_ = env.step(acts)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    return {"mean": float(np.mean(per_robot)), "max": float(np.max(per_robot)), "peak": peak,
            "robots": env.config.n_robots}


def _in_fresh_process(fn, args):
    ctx = mp.get_context("spawn")
    with ctx.Pool(1) as pool:
        return pool.apply(fn, (args,))


ROWS = (
    [("large", {"n_robots": n}) for n in (4, 8, 16, 32, 64)]
    + [("large", {"width": w, "height": w, "base_station": (w / 2, w / 2)})
       for w in (20.0, 50.0, 200.0)]
    + [("paper", {}), ("paper", {"n_robots": 8}),
       ("paper", {"width": 50.0, "height": 50.0})]
)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=40, help="timed steps after 5 (default 40)")
    p.add_argument("--policy", action="store_true",
                   help="also time the reference policy's decisions on the large preset")
    p.add_argument("--policy-steps", type=int, default=10)
    args = p.parse_args(argv)
    print(f"{'scenario':>8} {'belief':>8} {'world m':>7} {'robots':>6} {'steps/s':>8} "
          f"{'agent-steps/s':>13} {'MPE2 steps/s':>12} {'x MPE2':>7} {'peak MB':>8}")
    for scenario, over in ROWS:
        r = _in_fresh_process(_measure, (scenario, over, args.steps))
        print(f"{scenario:>8} {r['belief']:>8} {r['world']:>7.0f} {r['robots']:>6} "
              f"{r['steps_s']:>8.1f} {r['agent_steps_s']:>13.0f} {r['mpe']:>12.1f} "
              f"{r['steps_s'] / r['mpe']:>7.3f} {r['peak'] / 2**20:>8.0f}", flush=True)
    if args.policy:
        for scenario, over in (("paper", {}), ("large", {})):
            r = _in_fresh_process(_policy_time, (scenario, over, args.policy_steps))
            print(f"reference policy, {scenario} ({r['robots']} robots): "
                  f"{1e3 * r['mean']:.1f} ms per robot decision (max {1e3 * r['max']:.1f}), "
                  f"peak {r['peak'] / 2**20:.0f} MB", flush=True)


if __name__ == "__main__":
    main()
