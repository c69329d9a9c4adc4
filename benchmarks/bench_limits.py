"""Set counts, step times, peak memory and the config's memory estimate of the exact belief at
its sizes (README, "Limits").  Each config runs in its own process (peak RSS is per process).

    OMP_NUM_THREADS=1 python benchmarks/bench_limits.py [--steps 5]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

CONFIGS = [
    {},
    {"root_cells": [6, 8], "max_leaves": 48, "min_leaf_size": 2.5},
    {"root_cells": [6, 8], "max_leaves": 48, "min_leaf_size": 2.5, "max_targets": 5},
    {"root_cells": [6, 4], "max_leaves": 24, "min_leaf_size": 3.3, "max_targets": 6},
    {"hazard_cells": [12, 12], "max_hazards": 3},
    {"hazard_cells": [16, 16], "max_hazards": 3},
    {"n_robots": 16},
    {"width": 200.0, "height": 200.0, "max_leaves": 48},
]

CHILD = r"""
import json, resource, sys, time
import numpy as np
from hazard_search_env.core import limits
from hazard_search_env.core import sets
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.env.parallel import HazardSearchParallelEnv
c, steps = json.loads(sys.argv[1]), int(sys.argv[2])
kw = {k: tuple(v) if isinstance(v, list) else v for k, v in c.items()}
cfg = HazardSearchConfig(max_cycles=steps + 1, **kw)
env = HazardSearchParallelEnv(cfg)
env.reset(seed=0)
rng = np.random.default_rng(0)
env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
t0 = time.perf_counter()
for _ in range(steps):
    env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
dt = (time.perf_counter() - t0) / steps
m_t = max(e.n_target_cells for e in env.estimators)
hx, hy = cfg.hazard_cells
print(json.dumps({"leaves": m_t, "S_T": sets.n_sets(m_t, cfg.max_targets),
                  "S_H": sets.n_sets(hx * hy, cfg.max_hazards), "ms": dt * 1000,
                  "rss": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "estimate": limits.format_bytes(cfg.memory_estimate()["total"])}))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=5)
    args = ap.parse_args()
    print("| config | target leaves | target sets | hazard sets | ms / step | peak RSS | "
          "estimate |")
    print("|---|---|---|---|---|---|---|")
    for c in CONFIGS:
        out = subprocess.run([sys.executable, "-c", CHILD, json.dumps(c), str(args.steps)],
                             capture_output=True, text=True, check=True).stdout
        r = json.loads(out.strip().splitlines()[-1])
        name = ", ".join(f"{k}={tuple(v) if isinstance(v, list) else v}" for k, v in c.items())
        print(f"| {name or 'defaults'} | {r['leaves']} | {r['S_T']:,} | {r['S_H']:,} | "
              f"{r['ms']:.0f} | {r['rss']:.0f} MiB | {r['estimate']} |", flush=True)


if __name__ == "__main__":
    main()
