"""The golden episodes: fixed episodes whose every step is recorded as a digest.

They pin today's trajectories bit for bit (one BLAS thread, ``OMP_NUM_THREADS=1``), so a
refactor that changes a single bit of any observation, reward, position or belief marginal in
any step fails ``tests/test_golden.py`` and names the episode and the first step that moved.

Record (only when a change is *meant* to move trajectories, and say so in the commit)::

    OMP_NUM_THREADS=1 python -m tests.golden.episodes --record
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

import numpy as np

FIXTURE = Path(__file__).with_name("episodes.json")

#: name -> (config overrides, policy spec, seed, steps).  Sixteen exact-belief episodes of the
#: paper's scenario (the reference controller, heuristics, faults, shared belief, the
#: batch-invariant sums) and four factored ones (the paper world and ``large``).
EPISODES: dict[str, tuple[dict, str, int, int]] = {
    **{f"exact-mi_gradient-{s}": ({}, "mi_gradient", s, 100) for s in range(4)},
    "exact-mi_gradient:sn-4": ({}, "mi_gradient:sn", 4, 60),
    "exact-mi_gradient:pw-5": ({}, "mi_gradient:pw", 5, 60),
    **{f"exact-random-{s}": ({}, "random", s, 200) for s in range(10, 14)},
    **{f"exact-lawnmower-{s}": ({}, "lawnmower", s, 200) for s in range(20, 22)},
    "exact-faults-30": ({"comm_drop_prob": 0.2, "comm_delay": 2, "comm_radio_failure_prob": 0.01},
                        "random", 30, 150),
    "exact-shared-31": ({"shared_belief": True}, "random", 31, 150),
    "exact-batch-invariant-32": ({"batch_invariant": True}, "random", 32, 150),
    "exact-rule-33": ({"refine_rule": "paper", "comm_radius": 6.0}, "random", 33, 150),
    "factored-mi_gradient-40": ({"belief": "factored"}, "mi_gradient", 40, 60),
    "factored-random-41": ({"belief": "factored"}, "random", 41, 150),
    "large-lawnmower-42": ({"scenario": "large"}, "lawnmower", 42, 40),
    "large-random-43": ({"scenario": "large"}, "random", 43, 40),
}


def _digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()[:16]


def run(name: str) -> list[str]:
    """Run episode ``name`` and return one digest per step (the reset first)."""
    from baselines.common import make_policy
    from hazard_search_env.core.config import HazardSearchConfig
    from hazard_search_env.env.parallel import HazardSearchParallelEnv

    overrides, spec, seed, steps = EPISODES[name]
    overrides = dict(overrides)
    scenario = overrides.pop("scenario", "paper")
    config = HazardSearchConfig.from_scenario(scenario).replace(max_cycles=steps, **overrides)
    env = HazardSearchParallelEnv(config)
    policy = make_policy(spec)
    obs, _ = env.reset(seed=seed)
    policy.reset(seed)
    agents = env.possible_agents

    def step_digest(obs, rewards) -> str:
        beliefs = [env.base_belief, *env.beliefs]
        return _digest(
            np.stack([obs[a] for a in agents]) if obs else np.zeros(0),
            np.array([rewards.get(a, 0.0) for a in agents], dtype=np.float64),
            env.world.positions,
            *[b.target_occupancy() for b in beliefs if b is not None],
            *[b.hazard_occupancy() for b in beliefs if b is not None],
        )

    digests = [step_digest(obs, {})]
    while env.agents:
        views = {a: env.view(a) for a in obs}
        actions = policy.act(views, obs)
        obs, rewards, _, _, _ = env.step(actions)
        digests.append(step_digest(obs, rewards))
    return digests


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--record", action="store_true", help=f"write {FIXTURE.name}")
    args = parser.parse_args()
    import time

    table = {}
    for name in EPISODES:
        t0 = time.perf_counter()
        table[name] = run(name)
        print(f"{name}: {len(table[name])} digests, {time.perf_counter() - t0:.1f} s", flush=True)
    if args.record:
        FIXTURE.write_text(json.dumps(table, indent=0) + "\n")
        print(f"wrote {FIXTURE}")


if __name__ == "__main__":
    main()
