"""An OSPA computed apart from ``core.metrics`` (brute force over assignments) and a replay of
one evaluation episode that recomputes its final OSPAs with it, for tests of what the scripts
report (``final_ospa``, ``team_final_ospa``, ``ospa_exact``, ...)."""

from __future__ import annotations

import itertools
from collections.abc import Callable

import numpy as np

from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.env.parallel import HazardSearchParallelEnv

C = 10.0  # the env's cut-off (m)


def brute_ospa(x, y, c: float = C, p: float = 1.0) -> float:
    """OSPA of two finite sets of points by trying every assignment (small sets only)."""
    x = np.asarray(x, dtype=np.float64).reshape(-1, 2)
    y = np.asarray(y, dtype=np.float64).reshape(-1, 2)
    if len(x) > len(y):
        x, y = y, x
    n, m = len(x), len(y)
    if m == 0:
        return 0.0
    best = min(sum(min(c, float(np.hypot(*(x[i] - y[j])))) ** p for i, j in enumerate(perm))
               for perm in itertools.permutations(range(m), n))
    return float(((best + c**p * (m - n)) / m) ** (1.0 / p))


def replay(config: HazardSearchConfig, policy, seed: int,
           beliefs: dict[str, Callable] | None = None) -> dict[str, float]:
    """Run ``policy`` on ``config`` from ``reset(seed)`` as the harness does (views in,
    ``policy.reset(seed)`` after the env's reset), feeding every reading to a team belief and to
    the extra ``beliefs`` (name -> factory of a fresh belief); return the final brute-force OSPA
    of each: ``"robots"`` (the mean over the robots' own beliefs), ``"team"`` and the names."""
    env = HazardSearchParallelEnv(config)
    obs, _ = env.reset(seed=seed)
    policy.reset(seed)
    fed = {"team": env.new_belief()}
    fed.update({k: make() for k, make in (beliefs or {}).items()})
    while env.agents:
        actions = policy.act({a: env.view(a) for a in obs}, obs)
        obs, *_ = env.step(actions)
        for b in fed.values():
            b.incorporate(env.last_readings)
    truth = env.world.targets
    out = {k: brute_ospa(b.map_positions(), truth) for k, b in fed.items()}
    out["robots"] = float(np.mean([brute_ospa(b.map_positions(), truth) for b in env.beliefs]))
    out["n_true"] = len(truth)
    return out

