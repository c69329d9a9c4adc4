"""Timings of hazard_search_env.beliefs.factored.information (plain prints, one thread recommended).

Run: OMP_NUM_THREADS=1 PYTHONPATH=. python benchmarks/bench_factored_mi.py
"""

from __future__ import annotations

import time

import numpy as np

from hazard_search_env.beliefs.factored import information as fm
from hazard_search_env.beliefs.factored import tc_bound as tb

PFP, PF = 0.01, 0.001


def _best(fn, *args, repeat=5, number=3):
    """Best time (ms) of ``fn(*args, p_fp=PFP, p_f=PF)`` over ``repeat`` runs of ``number``."""
    fn(*args, p_fp=PFP, p_f=PF)
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        for _ in range(number):
            fn(*args, p_fp=PFP, p_f=PF)
        best = min(best, (time.perf_counter() - t) / number)
    return best * 1e3


def _tc_grid(p, mu) -> int:
    """Largest per-robot grid size of the TC quadrature (support of u_i, Chernoff cut)."""
    from hazard_search_env.beliefs.factored import tc as ft

    sizes = []
    for i in range(mu.shape[0]):
        l_i = np.minimum(-np.log1p(-mu[i]), ft.L_CAP)
        u_hi = min(float(l_i.sum()), ft._chernoff_cut(p, l_i, ft.TAIL_TOL))
        span = u_hi + 2.0 * (ft.WINDOW_MARGIN + ft.WINDOW_OUTER * ft.WINDOW_WIDTH)
        step = ft.GRID_STEP.get(mu.shape[0], ft._STEP_DEFAULT)
        sizes.append(ft._nice(max(ft._N_MIN, int(np.ceil(span / step)))))
    return max(sizes)


def main() -> None:
    rng = np.random.default_rng(0)
    print("reading_information (ms, best of 5): p ~ 0.003 with 5% of cells up to 0.9, K = 20")
    print(f"{'robots':>7} {'cells':>6} {'value':>8} {'+grad':>8}")
    for n in (1, 8, 32, 64):
        for m in (50, 100, 200):
            k = 20
            p = np.where(rng.random((n, m)) < 0.95, 0.003, rng.uniform(0.1, 0.9, (n, m)))
            mu = rng.uniform(0.0, 0.95, (n, m))
            r = rng.uniform(0.0, 0.3, (n, k))
            alpha = rng.uniform(0.0, 0.9, (n, k))
            dmu = rng.normal(size=(n, m, 2))
            dal = rng.normal(size=(n, k, 2))
            t0 = _best(fm.reading_information, p, r, mu, alpha)
            t1 = _best(fm.reading_information_and_gradient, p, r, mu, alpha, dmu, dal)
            print(f"{n:>7} {m:>6} {t0:8.2f} {t1:8.2f}")
    print()
    print("clique_information (+ gradient) (ms), unshared hazards, K = 40")
    print(f"{'n':>3} {'M':>5} {'value':>8} {'+grad':>8}")
    for n in (1, 2, 3, 4):
        for m in (100, 300):
            k = 40
            p = np.where(rng.random(m) < 0.95, 0.003, rng.uniform(0.1, 0.9, m))
            mu = rng.uniform(0.0, 0.95, (n, m))
            r = rng.uniform(0.0, 0.3, k)
            alpha = np.zeros((n, k))
            alpha[rng.integers(0, n, k), np.arange(k)] = rng.uniform(0.0, 0.9, k)
            dmu = rng.normal(size=(n, m, 2))
            dal = rng.normal(size=(n, k, 2))
            t0 = _best(fm.clique_information, p, r, mu, alpha)
            t1 = _best(fm.clique_information_and_gradient, p, r, mu, alpha, dmu, dal)
            print(f"{n:>3} {m:>5} {t0:8.2f} {t1:8.2f}")
    print()
    print("clique_information (+ gradient) (ms), shared hazards: one component of n robots,")
    print("K = 12 hazard cells all shared; footprints of M cells per robot, a fraction `shared`")
    print("of them seen by every robot; N = grid points per robot of the TC quadrature")
    print(f"{'n':>3} {'M':>5} {'shared':>7} {'N':>4} {'I_fact':>8} {'+TC':>8} {'+grad':>8}"
          f" {'TC/I':>7}")
    for n in (2, 3):
        for m, frac in ((100, 0.3), (300, 0.3), (300, 1.0)):
            if n == 3 and m == 300 and frac == 1.0:
                continue
            k = 12
            n_sh = int(frac * m)
            cells = n_sh + n * (m - n_sh)
            p = np.where(rng.random(cells) < 0.95, 0.003, rng.uniform(0.1, 0.9, cells))
            mu = np.zeros((n, cells))
            mu[:, :n_sh] = rng.uniform(0.0, 0.95, (n, n_sh))
            for i in range(n):
                own = slice(n_sh + i * (m - n_sh), n_sh + (i + 1) * (m - n_sh))
                mu[i, own] = rng.uniform(0.0, 0.95, m - n_sh)
            r = rng.uniform(0.0, 0.3, k)
            alpha = rng.uniform(0.05, 0.9, (n, k))
            dmu = rng.normal(size=(n, cells, 2))
            dal = rng.normal(size=(n, k, 2))
            saved = fm.TC_MAX_ROBOTS
            try:
                fm.TC_MAX_ROBOTS = 0
                t_fact = _best(fm.clique_information, p, r, mu, alpha, repeat=3, number=1)
                fm.TC_MAX_ROBOTS = n
                reps = 1 if n == 3 else 3
                t0 = _best(fm.clique_information, p, r, mu, alpha, repeat=reps, number=1)
                t1 = _best(fm.clique_information_and_gradient, p, r, mu, alpha, dmu, dal,
                           repeat=reps, number=1)
                info = fm.clique_information(p, r, mu, alpha, p_fp=PFP, p_f=PF)
            finally:
                fm.TC_MAX_ROBOTS = saved
            tc, _ = fm.total_correlation(p, r, mu, alpha, p_fp=PFP, p_f=PF)
            grid = _tc_grid(p, mu)
            print(f"{n:>3} {m:>5} {frac:>7.1f} {grid:>4} {t_fact:8.2f} {t0:8.2f} {t1:8.2f}"
                  f" {tc / info:7.3f}")
    print(f"(clique_information computes TC for components of at most TC_MAX_ROBOTS = "
          f"{fm.TC_MAX_ROBOTS} robots)")
    print()
    print("certificate of an omitted component (factored_tc_bound.component_tc_bound, ms):")
    print(f"{'n':>3} {'M':>5} {'bound':>8} {'bound/TC[W]':>12}")
    for n in (3, 4, 6):
        for m in (100, 300):
            p = np.where(rng.random(m) < 0.95, 0.003, rng.uniform(0.1, 0.9, m))
            mu = rng.uniform(0.0, 0.95, (n, m))
            r = rng.uniform(0.0, 0.3, 12)
            alpha = rng.uniform(0.05, 0.9, (n, 12))
            t = _best(lambda *a, p_fp, p_f: tb.component_tc_bound(*a, 1.0 - p_fp, p_f),
                      p, r, mu, alpha)
            bound = tb.component_tc_bound(p, r, mu, alpha, 1.0 - PFP, PF)
            tcw = fm.hazard_correlation_bound(r, alpha, p_f=PF)
            print(f"{n:>3} {m:>5} {t:8.3f} {bound / tcw:12.3g}")
    print()
    p = np.where(rng.random(300) < 0.95, 0.003, rng.uniform(0.1, 0.9, 300))
    mu = rng.uniform(0.0, 0.95, (2, 300))
    r = rng.uniform(0.0, 0.3, 40)
    alpha = rng.uniform(0.0, 0.9, (2, 40))
    t = _best(fm.pair_correlation_and_gradient, p, r, mu, alpha, np.ones((2, 300, 2)),
              np.ones((2, 40, 2)))
    print(f"pair_correlation_and_gradient, M = 300, K = 40: {t:.2f} ms")


if __name__ == "__main__":
    main()
