"""Batched simulator against the single ParallelEnv (and VMAS ``discovery`` if installed).

One process, one thread, CPU time (``time.process_time``), the configurations interleaved
(round-robin, best of ``--repeats`` rounds).  Reports env-steps/s, agent-steps/s and memory per
environment (the simulator's tensors, ``VecHazardSearchEnv`` state) at each ``num_envs``.

    OMP_NUM_THREADS=1 python benchmarks/bench_vector.py [--steps 5] [--repeats 2]
    OMP_NUM_THREADS=1 python benchmarks/bench_vector.py --profile paper:256,large:256

    OMP_NUM_THREADS=1 python benchmarks/bench_vector.py --float32 paper:100,large:60

``--profile`` prints where one step's time goes instead (cProfile, the phases of
``VecHazardSearchEnv.step``, over ``--steps`` steps after a warm-up of 10); ``--float32`` the
float32 mode's error against float64 (8 environments, the same actions, ``scenario:steps``).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from hazard_search_env.env.parallel import HazardSearchParallelEnv  # noqa: E402
from hazard_search_env.vector import make_vec  # noqa: E402

torch.set_num_threads(1)


def _state_bytes(env) -> int:
    return sum(v.element_size() * v.numel() for v in vars(env).values()
               if isinstance(v, torch.Tensor))


class VecCase:
    def __init__(self, scenario, num_envs, dtype=torch.float64):
        self.name = f"vector {scenario} x{num_envs}" + (" f32" if dtype == torch.float32 else "")
        self.env = make_vec(num_envs, scenario, seed=1, metrics="never", dtype=dtype)
        self.n, self.E = self.env.n_robots, num_envs
        self.gen = torch.Generator().manual_seed(0)

    def step(self):
        a = torch.rand((self.E, self.n, 2), generator=self.gen) * 2 - 1
        self.env.step(a)

    def mem_per_env(self):
        return _state_bytes(self.env) / self.E


class SingleCase:
    def __init__(self, scenario):
        self.name = f"ParallelEnv {scenario}"
        kw = {"belief": "factored"} if scenario == "paper" else {}
        self.env = HazardSearchParallelEnv(scenario=scenario, **kw)
        self.env.reset(seed=1)
        self.n, self.E = self.env.config.n_robots, 1
        self.rng = np.random.default_rng(0)

    def step(self):
        if not self.env.agents:
            self.env.reset()
        self.env.step({a: self.rng.uniform(-1, 1, 2) for a in self.env.agents})

    def mem_per_env(self):
        return float("nan")


class VmasCase:
    def __init__(self, n_agents, num_envs):
        import vmas

        self.name = f"VMAS discovery {n_agents} agents x{num_envs}"
        self.env = vmas.make_env("discovery", num_envs=num_envs, device="cpu",
                                 n_agents=n_agents, n_targets=20 if n_agents == 32 else 4,
                                 continuous_actions=True, seed=0)
        self.env.reset()
        self.n, self.E = n_agents, num_envs

    def step(self):
        acts = [torch.rand((self.E, 2)) * 2 - 1 for _ in range(self.n)]
        self.env.step(acts)

    def mem_per_env(self):
        return float("nan")


#: The phases of a step: (label, module file suffix, function name or names).
PHASES = (
    ("reward (information.reading_information)", "vector/information.py", "reading_information"),
    ("model rows (rows.local_rows)", "vector/rows.py", "local_rows"),
    ("incorporate: quiet update", "vector/update.py",
     ("quiet_update", "quiet_update_by_readings", "quiet_update_in_rounds")),
    ("incorporate: event update", "vector/update.py", "event_update"),
    ("observe (rasters)", "vector/observe.py", "observe"),
    ("communicate (comms.route)", "vector/comms.py", "route"),
    ("sense (truth.sense)", "vector/truth.py", "sense"),
    ("draws (random.uniform)", "vector/random.py", "uniform"),
    ("replace", "vector/env.py", "_replace"),
)


def profile(spec: str, steps: int) -> None:
    """cProfile of ``steps`` steps of each ``scenario:num_envs`` in ``spec``: the share of each
    phase of :data:`PHASES` (cumulative time; rows count once, inside whichever caller)."""
    import cProfile
    import pstats

    for item in spec.split(","):
        sc, e = item.split(":")
        case = VecCase(sc, int(e))
        for _ in range(10):
            case.step()
        pr = cProfile.Profile(time.process_time)
        t0 = time.process_time()
        pr.enable()
        for _ in range(steps):
            case.step()
        pr.disable()
        total = time.process_time() - t0
        st = pstats.Stats(pr).stats
        print(f"{case.name}: {1000 * total / steps:.1f} ms per step (CPU, under cProfile), "
              f"{case.E * steps / total:.0f} env-steps/s")
        for label, path, fn in PHASES:
            names = (fn,) if isinstance(fn, str) else fn
            cum = sum(v[3] for k, v in st.items() if k[0].endswith(path) and k[2] in names)
            print(f"  {label:44s} {100 * cum / total:5.1f}%")


def float32_error(spec: str, num_envs: int = 8, seed: int = 7) -> None:
    """Largest float32-vs-float64 differences over ``scenario:steps`` (same actions): flipped
    readings, occupancies, rewards, observations."""
    for item in spec.split(","):
        sc, steps = item.split(":")
        steps = int(steps)
        runs = {}
        for dt in (torch.float64, torch.float32):
            env = make_vec(num_envs, sc, seed=seed, max_cycles=steps + 1, dtype=dt,
                           metrics="never")
            gen = torch.Generator().manual_seed(4)
            err = []
            for _ in range(steps):
                a = torch.rand((num_envs, env.n_robots, 2), generator=gen,
                               dtype=torch.float64) * 2 - 1
                o, r, *_ = env.step(a)
                err.append((env.P.double().clone(), env.R.double().clone(), r.double(),
                            o.double()))
            runs[dt] = (env, err)
        (a64, e64), (a32, e32) = runs[torch.float64], runs[torch.float32]
        flips = int((a64.log_z != a32.log_z).sum() + (a64.log_f != a32.log_f).sum())
        worst = [max(float((x[k] - y[k]).abs().max()) for x, y in zip(e64, e32, strict=True))
                 for k in range(4)]
        print(f"float32 {sc} {steps} steps x{num_envs}: flipped readings {flips}, target "
              f"occupancies {worst[0]:.1e}, hazard occupancies {worst[1]:.1e}, rewards "
              f"{worst[2]:.1e}, observations {worst[3]:.1e} (events {int(a64.log_z.sum())}, "
              f"failures {int(a64.log_f.sum())})")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--sizes", default="1,16,64,256")
    ap.add_argument("--scenarios", default="paper,large")
    ap.add_argument("--profile", default=None,
                    help="scenario:num_envs[,...]: print where a step's time goes instead")
    ap.add_argument("--float32", default=None,
                    help="scenario:steps[,...]: print the float32 mode's error instead")
    args = ap.parse_args()
    if args.float32:
        float32_error(args.float32)
        return
    if args.profile:
        profile(args.profile, args.steps)
        return
    sizes = [int(s) for s in args.sizes.split(",")]
    cases = []
    try:
        import vmas  # noqa: F401
        have_vmas = True
    except ImportError:
        have_vmas = False
    for sc in args.scenarios.split(","):
        cases.append(SingleCase(sc))
        for e in sizes + ([1024] if sc == "paper" and 256 in sizes else []):
            cases.append(VecCase(sc, e))
            if have_vmas:
                cases.append(VmasCase(4 if sc == "paper" else 32, e))
        if 256 in sizes:
            cases.append(VecCase(sc, 256, torch.float32))
    for c in cases:  # warm-up
        c.step()
    best = {c.name: float("inf") for c in cases}
    for _ in range(args.repeats):
        for c in cases:
            t0 = time.process_time()
            for _ in range(args.steps):
                c.step()
            best[c.name] = min(best[c.name], (time.process_time() - t0) / args.steps)
    print(f"{'case':42s} {'env-steps/s':>12s} {'agent-steps/s':>14s} {'MB/env':>8s}")
    for c in cases:
        s = best[c.name]
        print(f"{c.name:42s} {c.E / s:12.1f} {c.E * c.n / s:14.1f} "
              f"{c.mem_per_env() / 2**20:8.2f}")


if __name__ == "__main__":
    main()
