"""Benchmark: one Bayes update of the target filter against one gather over the set array.

For ``k_max = 4`` and 16, 32, 48, 64 cells (2,517 / 41,449 / 213,053 / 679,121 sets) this times

* ``update``: one batch update with 4 robots' readings (mixed ``z``), likelihood computation,
  multiplication and normalization included:
  ``dist.update(joint_detection_likelihood(dist.sets, mu, z, p_fp))``;
* ``update_log``: the same through the log-likelihood path (``log=True`` + ``update_log``);
* ``epoch``: the same readings under ``batch_invariant=True``
(:mod:`hazard_search_env.beliefs.exact.exact_sums`):
  one log-likelihood row per reading, their fixed-point sum added to an epoch, and the
  posterior recomputed from it;
* ``gather``: one numpy gather ``values[sets]`` with a float table of length ``m + 1``,

each as the best of ``--repeat`` runs (``time.perf_counter``) in the same process, and prints the
ratio ``update / gather`` (target: <= 5 at 64 cells).

``mu`` comes from robots spread over a 20 m x 20 m world, each seeing the cells whose centroids
lie within ``R = 6`` m, with ``mu = 0.95 exp(-d^2 / 2^2)`` (the Sec. VI target sensor evaluated
at the centroids, self-contained here so that the benchmark only exercises ``rfs``).

Run: ``OMP_NUM_THREADS=1 python benchmarks/bench_filters.py [--repeat N]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hazard_search_env.beliefs.exact.exact_sums import EpochPosterior
from hazard_search_env.beliefs.exact.rfs import RFSDistribution, joint_detection_likelihood

GRIDS = {16: (4, 4), 32: (8, 4), 48: (8, 6), 64: (8, 8)}
WORLD = 20.0
K_MAX = 4
P_FP = 0.01


def make_mu(n_cells: int, rng: np.random.Generator, n_robots: int = 4) -> np.ndarray:
    """``(n_robots, n_cells)`` detection probabilities of robots at random positions."""
    nx, ny = GRIDS[n_cells]
    xs = (np.arange(nx) + 0.5) * WORLD / nx
    ys = (np.arange(ny) + 0.5) * WORLD / ny
    centroids = np.stack(np.meshgrid(xs, ys, indexing="xy"), axis=-1).reshape(-1, 2)
    robots = rng.uniform(0.0, WORLD, size=(n_robots, 2))
    d2 = ((robots[:, None, :] - centroids[None, :, :]) ** 2).sum(-1)
    return np.where(d2 <= 36.0, 0.95 * np.exp(-d2 / 4.0), 0.0)


def best_of(fn, repeat: int) -> float:
    """Best wall time of ``repeat`` calls of ``fn`` (after one warm-up call)."""
    fn()
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def run(repeat: int = 20, seed: int = 0) -> list[dict]:
    rng = np.random.default_rng(seed)
    z = np.array([1, 0, 1, 0])
    rows = []
    for m in GRIDS:
        dist = RFSDistribution.uniform_prior(m, K_MAX)
        mu = make_mu(m, rng)
        values = np.append(rng.random(m), 0.0)
        sets = dist.sets

        def update(dist=dist, mu=mu):
            dist.update(joint_detection_likelihood(dist.sets, mu, z, P_FP))

        def update_log(dist=dist, mu=mu):
            dist.update_log(joint_detection_likelihood(dist.sets, mu, z, P_FP, log=True))

        box = [EpochPosterior(dist.probs)]

        def epoch(dist=dist, mu=mu, box=box):
            ll = np.stack([joint_detection_likelihood(dist.sets, mu[i:i + 1], z[i:i + 1],
                                                      P_FP, log=True) for i in range(len(z))])
            box[0] = box[0].add(ll)
            return box[0].probabilities()

        def gather(values=values, sets=sets):
            return values[sets]

        t_upd = best_of(update, repeat)
        t_log = best_of(update_log, repeat)
        t_epo = best_of(epoch, repeat)
        t_gat = best_of(gather, repeat)
        assert abs(dist.probs.sum() - 1.0) < 1e-9
        rows.append(dict(cells=m, sets=dist.n_sets, update=t_upd, update_log=t_log, epoch=t_epo,
                         gather=t_gat))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20, help="timed runs per entry (best of)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rows = run(args.repeat, args.seed)
    print(f"k_max = {K_MAX}, 4 robots, z = [1, 0, 1, 0], best of {args.repeat}")
    header = (
        f"{'cells':>5} {'sets':>8} {'update [ms]':>12} {'update_log [ms]':>16} "
        f"{'epoch [ms]':>11} {'gather [ms]':>12} {'ratio':>6} {'ratio_log':>9} "
        f"{'epoch/update':>12}"
    )
    print(header)
    print("-" * len(header))
    for r in rows:
        print(
            f"{r['cells']:>5} {r['sets']:>8} {1e3 * r['update']:>12.3f} "
            f"{1e3 * r['update_log']:>16.3f} {1e3 * r['epoch']:>11.3f} "
            f"{1e3 * r['gather']:>12.3f} {r['update'] / r['gather']:>6.2f} "
            f"{r['update_log'] / r['gather']:>9.2f} {r['epoch'] / r['update']:>12.2f}"
        )


if __name__ == "__main__":
    main()
