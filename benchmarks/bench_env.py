"""Env steps per second over whole default episodes with random actions, against MPE2 for scale.

Prints, for ``shared_belief`` False and True and 1, 4 and 8 robots, the env steps per second over
``--episodes`` whole episodes of ``max_cycles`` steps with uniform random actions (seeded), and
the steps per second of MPE2's ``simple_spread`` (``simple_spread_v4``, ``_v3`` before mpe2 1.2;
3 agents, continuous actions) measured just before and after each run (their mean), with the
ratio.  Each configuration is measured ``--repeats`` times and the medians are printed, so that
a shared, frequency-scaling machine moves both sides of the ratio together.  Target on the
default scenario (4 robots, decentralized): at least 0.1 times MPE2's steps per second.
``--profile`` prints a cProfile summary of one default episode.

Run: ``OMP_NUM_THREADS=1 python benchmarks/bench_env.py``.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

import numpy as np

from hazard_search_env.env.parallel import HazardSearchParallelEnv


def run_episodes(make, episodes: int, seed: int = 0) -> tuple[float, int]:
    steps = 0
    t0 = time.perf_counter()
    for ep in range(episodes):
        env = make()
        env.reset(seed=seed + ep)
        rng = np.random.default_rng(seed + ep)
        while env.agents:
            acts = {a: rng.uniform(-1, 1, env.action_space(a).shape).astype(np.float32)
                    for a in env.agents}
            if hasattr(env.action_space(env.agents[0]), "low") and \
                    env.action_space(env.agents[0]).low.min() >= 0:
                acts = {a: (v + 1) / 2 for a, v in acts.items()}
            env.step(acts)
            steps += 1
        env.close()
    return time.perf_counter() - t0, steps


def simple_spread():
    """MPE2's ``simple_spread`` module: ``simple_spread_v4`` since mpe2 1.2, ``_v3`` before."""
    try:
        from mpe2 import simple_spread_v4 as module
    except ImportError:
        from mpe2 import simple_spread_v3 as module
    return module


def mpe_steps_per_second(episodes: int) -> float:
    spread = simple_spread()
    wall, steps = run_episodes(
        lambda: spread.parallel_env(N=3, continuous_actions=True, max_cycles=25),
        episodes * 8)
    return steps / wall


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=2, help="episodes per configuration")
    p.add_argument("--repeats", type=int, default=3,
                   help="measurements of each configuration (the median is reported)")
    p.add_argument("--profile", action="store_true", help="profile one default episode")
    args = p.parse_args(argv)
    print(f"{'shared_belief':>13} {'robots':>6} {'steps/s':>8} {'MPE2 steps/s':>12} "
          f"{'x MPE2':>7}   (medians of {args.repeats}; MPE2 measured next to each run)")
    for shared in (False, True):
        for n in (1, 4, 8):
            ours, mpe, ratio = [], [], []
            for _ in range(args.repeats):
                before = mpe_steps_per_second(args.episodes)
                wall, steps = run_episodes(
                    lambda n=n, shared=shared: HazardSearchParallelEnv(n_robots=n,
                                                                       shared_belief=shared),
                    args.episodes)
                after = mpe_steps_per_second(args.episodes)
                ours.append(steps / wall)
                mpe.append(0.5 * (before + after))
                ratio.append(ours[-1] / mpe[-1])
            print(f"{shared!s:>13} {n:>6} {np.median(ours):>8.1f} {np.median(mpe):>12,.0f} "
                  f"{np.median(ratio):>7.4f}")
    if args.profile:
        prof = cProfile.Profile()
        prof.enable()
        run_episodes(lambda: HazardSearchParallelEnv(), 1)
        prof.disable()
        pstats.Stats(prof).sort_stats("cumulative").print_stats(25)


if __name__ == "__main__":
    main()
