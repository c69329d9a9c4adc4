"""Timings of hazard_search_env.factored_mi (plain prints, one thread recommended).

Run: OMP_NUM_THREADS=1 PYTHONPATH=. python benchmarks/bench_factored_mi.py
"""

from __future__ import annotations

import time

import numpy as np

from hazard_search_env import factored_mi as fm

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
    p = np.where(rng.random(300) < 0.95, 0.003, rng.uniform(0.1, 0.9, 300))
    mu = rng.uniform(0.0, 0.95, (2, 300))
    r = rng.uniform(0.0, 0.3, 40)
    alpha = rng.uniform(0.0, 0.9, (2, 40))
    t = _best(fm.pair_correlation_and_gradient, p, r, mu, alpha, np.ones((2, 300, 2)),
              np.ones((2, 40, 2)))
    print(f"pair_correlation_and_gradient, M = 300, K = 40: {t:.2f} ms")


if __name__ == "__main__":
    main()
