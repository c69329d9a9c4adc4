"""Benchmark of the mutual-information gradient (``hazard_search_env.beliefs.exact.information``).

Prints, for the Table I configuration of ``baselines/compare_approximations.py`` and for cliques
of 1 to 6 robots on the default world, the time of each method of ``approximate_gradient``
(robot 1's gradient from the whole-world beliefs, ``mu``/``alpha`` precomputed), its ratio to
Full, the size ``2^|C| x |V_C| x |W_C|`` of the tensor a direct evaluation of eq. (21) would
form (summed over the sub-problems for PW), and the time divided by the "floor": the time of one
numpy elementwise multiply (``np.multiply(a, b, out=c)``, float64) of a tensor of that size,
measured in the same run.  Tensors over ``2^24`` elements cannot be allocated, so their floor is
the measured per-element time of a ``2^24``-element multiply times the size.

Cliques of 1-6 robots: the default 20 m x 20 m world, a quadtree-like target grid (the 4 x 4 root
cells of 5 m with the 10 cells nearest the centre split into 2.5 m leaves: 46 leaves), at most 4
targets (179,447 sets), the default 8 x 8 hazard grid with at most 2 hazards (2,081 sets), a
near-uniform random target belief and the cardinality prior over hazards; robots near the centre,
all in one clique (so FF is Full there).

Targets: FF at least 5x faster than Full on the Table I configuration; the exact MI
plus gradient (Full) within 3x its floor wherever the tensor has at least 10^6 elements.

Run: ``OMP_NUM_THREADS=1 python benchmarks/bench_information.py [--quick]``.
"""

from __future__ import annotations

import argparse
import time
from math import comb

import numpy as np

from baselines.compare_approximations import cardinality_prior, fig4_setup, grid_bounds
from hazard_search_env.beliefs.exact import information
from hazard_search_env.beliefs.exact.rfs import enumerate_sets
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.core.models import cell_average_and_gradient, lattice_samples

CHAIN = np.array([[8.6, 8.9], [11.3, 9.4], [9.4, 11.8], [12.1, 12.2], [7.2, 11.3], [10.2, 6.6]])
FLOOR_CAP = 1 << 24


def quadtree_leaves(cfg: HazardSearchConfig, n_split: int = 10) -> np.ndarray:
    """Root grid with the ``n_split`` cells nearest the centre split into four: leaf bounds."""
    root = grid_bounds(*cfg.root_cells, cfg.width, cfg.height)
    centre = np.array([cfg.width, cfg.height]) / 2
    mid = (root[:, :2] + root[:, 2:]) / 2
    order = np.argsort(np.linalg.norm(mid - centre, axis=1), kind="stable")
    split = set(order[:n_split].tolist())
    leaves = []
    for c, (x0, y0, x1, y1) in enumerate(root):
        if c in split:
            xm, ym = (x0 + x1) / 2, (y0 + y1) / 2
            leaves += [[x0, y0, xm, ym], [xm, y0, x1, ym], [x0, ym, xm, y1], [xm, ym, x1, y1]]
        else:
            leaves.append([x0, y0, x1, y1])
    return np.array(leaves)


class Problem:
    """Whole-world beliefs and per-robot ``mu``/``alpha`` for one configuration."""

    def __init__(self, target_sets, target_probs, hazard_sets, hazard_probs, mu, alpha, dmu,
                 dalpha, p_fp, p_f, k_t, k_h):
        self.args = (target_sets, target_probs, hazard_sets, hazard_probs, mu, alpha, dmu, dalpha)
        self.mu, self.alpha = mu, alpha
        self.p_fp, self.p_f, self.k_t, self.k_h = p_fp, p_f, k_t, k_h

    def gradient(self, method: str) -> np.ndarray:
        return information.approximate_gradient(method, 0, *self.args, p_fp=self.p_fp,
                                                p_f=self.p_f)

    def tensor_size(self, robots) -> int:
        """``2^|C| x |V_C| x |W_C|`` for a full-support belief over the clique's footprint."""
        f_t = int(np.any(self.mu[robots] > 0, axis=0).sum())
        f_h = int(np.any(self.alpha[robots] > 0, axis=0).sum())
        v = sum(comb(f_t, j) for j in range(self.k_t + 1))
        w = sum(comb(f_h, j) for j in range(self.k_h + 1))
        return (1 << len(robots)) * v * w

    def method_size(self, method: str) -> tuple[int, int]:
        robots = information.method_robots(method, 0, self.mu > 0).tolist()
        if method != "pw":
            return len(robots), self.tensor_size(robots)
        size = self.tensor_size([0]) + sum(self.tensor_size([0, j]) for j in robots if j != 0)
        return len(robots), size


def table1_problem(cfg: HazardSearchConfig) -> Problem:
    s = fig4_setup(cfg)
    rng = np.random.default_rng(0)
    p = rng.uniform(size=len(s.target_sets))
    return Problem(s.target_sets, p / p.sum(), s.hazard_sets, s.hazard_probs, s.mu, s.alpha,
                   s.dmu, s.dalpha, s.p_fp, s.p_f, s.target_sets.shape[1],
                   s.hazard_sets.shape[1])


def chain_problem(cfg: HazardSearchConfig, n_robots: int, targets, hazards) -> Problem:
    (tsets, tprobs, tcells), (hsets, hprobs, hcells) = targets, hazards
    q = CHAIN[:n_robots]
    mu, dmu = cell_average_and_gradient(cfg.sensor_model, q, tcells)
    alpha, dalpha = cell_average_and_gradient(cfg.failure_model, q, hcells)
    return Problem(tsets, tprobs, hsets, hprobs, mu, alpha, dmu, dalpha, cfg.p_fp, cfg.p_f,
                   cfg.max_targets, cfg.max_hazards)


def timeit(fun, budget: float = 0.4, min_runs: int = 3, max_runs: int = 50) -> float:
    """Median wall time of ``fun()`` over repeated runs (after one warm-up)."""
    fun()
    times = []
    start = time.perf_counter()
    while len(times) < min_runs or (time.perf_counter() - start < budget
                                    and len(times) < max_runs):
        t0 = time.perf_counter()
        fun()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


class Floor:
    """Time of one elementwise multiply of a float64 tensor of a given size (cached)."""

    def __init__(self):
        self._cache: dict[int, float] = {}

    def __call__(self, size: int) -> float:
        n = int(min(size, FLOOR_CAP))
        if n not in self._cache:
            a, b, c = np.random.default_rng(0).random((3, n))
            self._cache[n] = min(timeit(lambda: np.multiply(a, b, out=c), budget=0.2)
                                 for _ in range(3))
        return self._cache[n] * size / n


def report(name: str, prob: Problem, floor: Floor, rows: list) -> dict:
    times = {m: timeit(lambda m=m: prob.gradient(m)) for m in information.METHODS}
    for m in information.METHODS:
        size_c, size = prob.method_size(m)
        fl = floor(size)
        rows.append((name, m, size_c, times[m], times[m] / times["full"], size, fl,
                     times[m] / fl))
    return times


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="cliques of 1-3 robots only")
    parser.add_argument("--max-clique", type=int, default=6)
    args = parser.parse_args(argv)
    cfg = HazardSearchConfig()
    floor = Floor()
    rows: list = []
    t1 = report("Table I", table1_problem(cfg), floor, rows)

    leaves = quadtree_leaves(cfg)
    tcells = lattice_samples(leaves, cfg.sample_spacing)
    tsets = np.array(enumerate_sets(len(leaves), cfg.max_targets))
    rng = np.random.default_rng(1)
    tprobs = rng.uniform(size=len(tsets))
    tprobs /= tprobs.sum()
    hcells = lattice_samples(grid_bounds(*cfg.hazard_cells, cfg.width, cfg.height),
                             cfg.sample_spacing)
    hsets = np.array(enumerate_sets(hcells.n_cells, cfg.max_hazards))
    targets, hazards = (tsets, tprobs, tcells), (hsets, cardinality_prior(hsets), hcells)
    top = 3 if args.quick else args.max_clique
    for c in range(1, top + 1):
        prob = chain_problem(cfg, c, targets, hazards)
        assert len(information.cliques(prob.mu > 0)) == 1
        report(f"clique {c}", prob, floor, rows)

    print(f"{len(leaves)} target leaves, {len(tsets)} target sets (k_max={cfg.max_targets}); "
          f"{hcells.n_cells} hazard cells, {len(hsets)} hazard sets (k_max={cfg.max_hazards})")
    head = (f"| {'config':<9} | {'method':<6} | {'|C|':>3} | {'time (ms)':>10} | "
            f"{'/ Full':>7} | {'2^C x V x W':>13} | {'floor (ms)':>11} | {'time/floor':>10} |")
    print(head)
    print("|" + "|".join("-" * (len(c)) for c in head.split("|")[1:-1]) + "|")
    for name, m, size_c, t, ratio, size, fl, over in rows:
        print(f"| {name:<9} | {m:<6} | {size_c:>3} | {1e3 * t:>10.3f} | {ratio:>7.3f} | "
              f"{size:>13.3e} | {1e3 * fl:>11.3f} | {over:>10.3f} |")
    speedup = t1["full"] / t1["ff"]
    print(f"\nTable I: FF is {speedup:.1f}x faster than Full (target >= 5): "
          f"{'PASS' if speedup >= 5 else 'FAIL'}")
    big = [(r[0], r[7]) for r in rows if r[1] == "full" and r[5] >= 1e6]
    worst = max((o for _, o in big), default=float("nan"))
    ok = all(o <= 3 for _, o in big)
    print(f"MI + gradient (Full) where the tensor has >= 1e6 elements: worst time/floor "
          f"{worst:.3f} over {len(big)} configurations (target <= 3): {'PASS' if ok else 'FAIL'}")
    return 0 if ok and speedup >= 5 else 1


if __name__ == "__main__":
    raise SystemExit(main())
