"""Rollouts on every core: :class:`~agents.vec_env.ParallelEnvVecEnv` split over worker processes.

``SubprocParallelVecEnv(env_fns, workers=2)`` gives the same slots, observations, rewards,
dones, infos and seeds as ``ParallelEnvVecEnv(env_fns)`` (tested bit for bit), with the env
copies stepped in ``workers`` processes at once (SB3's ``SubprocVecEnv`` wants one
``gym.Env`` per slot; here one env copy holds all its robots' slots).  Env copy ``k`` runs in
worker ``k % workers``'s ``ParallelEnvVecEnv``, whose ``seed_offset`` keeps copy ``k``'s seed
``s + seed_offset + k``.  The factories are sent with cloudpickle, so lambdas work.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Sequence
from typing import Any

import cloudpickle
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

__all__ = ["SubprocParallelVecEnv"]


def _worker(remote, parent_remote, payload: bytes) -> None:
    from agents.vec_env import ParallelEnvVecEnv

    parent_remote.close()
    fns, offset = cloudpickle.loads(payload)
    # copies k0, k0 + W, ...: one ParallelEnvVecEnv each, so each keeps its own seed offset
    venvs = [ParallelEnvVecEnv([fn], seed_offset=off) for fn, off in zip(fns, offset,
                                                                          strict=True)]
    try:
        while True:
            try:
                cmd, arg = remote.recv()
            except EOFError:  # the parent went away without close()
                break
            if cmd == "spaces":
                v = venvs[0]
                remote.send((v.n_agents, v.observation_space, v.action_space, v.metadata))
            elif cmd == "seed":
                remote.send([v.seed(arg) for v in venvs])
            elif cmd == "reset":
                out = []
                for v, options in zip(venvs, arg, strict=True):
                    v.set_options(options)
                    out.append((v.reset(), list(v.reset_infos)))
                remote.send(out)
            elif cmd == "step":
                out = []
                for v, act in zip(venvs, arg, strict=True):
                    v.step_async(act)
                    out.append((*v.step_wait(), list(v.reset_infos)))
                remote.send(out)
            elif cmd == "call":
                name, local, args, kwargs = arg
                remote.send([getattr(venvs[i], name)(*args, **kwargs) for i in local])
            elif cmd == "close":
                for v in venvs:
                    v.close()
                remote.send(None)
                break
    finally:
        remote.close()


class SubprocParallelVecEnv(VecEnv):
    """:class:`~agents.vec_env.ParallelEnvVecEnv` with its env copies in worker processes.

    Parameters
    ----------
    env_fns : callables that build the parallel envs (one per env copy).
    seed_offset : as in :class:`~agents.vec_env.ParallelEnvVecEnv`.
    workers : number of processes (default: one per env copy); copy ``k`` runs in worker
        ``k % workers``.
    start_method : ``multiprocessing`` start method (default ``"forkserver"`` where available,
        else ``"spawn"``: never ``fork`` from a process holding torch threads).
    """

    def __init__(self, env_fns: Sequence[Callable[[], Any]], seed_offset: int = 0,
                 workers: int | None = None, start_method: str | None = None) -> None:
        if not env_fns:
            raise ValueError("SubprocParallelVecEnv needs at least one env factory")
        n_copies = len(env_fns)
        workers = n_copies if workers is None else int(workers)
        if not 1 <= workers <= n_copies:
            raise ValueError(f"workers must lie in [1, {n_copies}] (one env copy at least "
                             f"each), got {workers}")
        if start_method is None:
            methods = mp.get_all_start_methods()
            start_method = "forkserver" if "forkserver" in methods else "spawn"
        ctx = mp.get_context(start_method)
        self._copies = [list(range(w, n_copies, workers)) for w in range(workers)]
        self.remotes, self.processes = [], []
        for copies in self._copies:
            remote, work_remote = ctx.Pipe()
            payload = cloudpickle.dumps(([env_fns[k] for k in copies],
                                         [int(seed_offset) + k for k in copies]))
            proc = ctx.Process(target=_worker, args=(work_remote, remote, payload), daemon=True)
            proc.start()
            work_remote.close()
            self.remotes.append(remote)
            self.processes.append(proc)
        self.remotes[0].send(("spaces", None))
        self.n_agents, obs_space, act_space, self.metadata = self.remotes[0].recv()
        self.n_copies = n_copies
        self.closed = False
        super().__init__(n_copies * self.n_agents, obs_space, act_space)

    # -- copy k, agent j <-> slot k * n_agents + j
    def _gather(self, per_worker: list[list]) -> list:
        """Results per env copy, in copy order, from the workers' lists."""
        out: list = [None] * self.n_copies
        for copies, results in zip(self._copies, per_worker, strict=True):
            for k, r in zip(copies, results, strict=True):
                out[k] = r
        return out

    def _broadcast(self, cmd: str, args_per_copy: list) -> list:
        """Send each worker its copies' arguments; the replies per copy, in copy order."""
        for remote, copies in zip(self.remotes, self._copies, strict=True):
            remote.send((cmd, [args_per_copy[k] for k in copies]))
        return self._gather([remote.recv() for remote in self.remotes])

    def seed(self, seed: int | None = None) -> list[int | None]:
        if seed is None:
            seed = int(np.random.default_rng().integers(np.iinfo(np.uint32).max))
        for remote in self.remotes:
            remote.send(("seed", int(seed)))
        per_copy = self._gather([remote.recv() for remote in self.remotes])
        return [s for seeds in per_copy for s in seeds]

    def reset(self) -> np.ndarray:
        options = [self._options[k * self.n_agents] for k in range(self.n_copies)]
        per_copy = self._broadcast("reset", options)
        obs = np.concatenate([o for o, _ in per_copy])
        self.reset_infos = [info for _, infos in per_copy for info in infos]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        if actions.shape[0] != self.num_envs:
            raise ValueError(f"expected {self.num_envs} actions, got {actions.shape[0]}")
        n = self.n_agents
        per_copy = [actions[k * n:(k + 1) * n] for k in range(self.n_copies)]
        for remote, copies in zip(self.remotes, self._copies, strict=True):
            remote.send(("step", [per_copy[k] for k in copies]))

    def step_wait(self):
        per_copy = self._gather([remote.recv() for remote in self.remotes])
        obs = np.concatenate([r[0] for r in per_copy])
        rewards = np.concatenate([r[1] for r in per_copy])
        dones = np.concatenate([r[2] for r in per_copy])
        infos = [info for r in per_copy for info in r[3]]
        self.reset_infos = [info for r in per_copy for info in r[4]]
        return obs, rewards, dones, infos

    def close(self) -> None:
        if self.closed:
            return
        for remote in self.remotes:
            remote.send(("close", None))
        for remote in self.remotes:
            remote.recv()
        for proc in self.processes:
            proc.join()
        self.closed = True

    def _call(self, name: str, slot_indices: VecEnvIndices, *args, **kwargs) -> list:
        """``name(*args)`` on the copy of each requested slot, once per copy, repeated."""
        slots = list(self._get_indices(slot_indices))
        copies = [s // self.n_agents for s in slots]
        wanted = sorted(set(copies))
        results: dict[int, Any] = {}
        for remote, mine in zip(self.remotes, self._copies, strict=True):
            local = [mine.index(k) for k in wanted if k in mine]
            if local:
                remote.send(("call", (name, local, args, kwargs)))
                for i, r in zip(local, remote.recv(), strict=True):
                    results[mine[i]] = r
        return [results[k] for k in copies]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [r[0] for r in self._call("get_attr", indices, attr_name, 0)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        self._call("set_attr", indices, attr_name, value, 0)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None,
                   **method_kwargs) -> list[Any]:
        return [r[0] for r in self._call("env_method", indices, method_name, *method_args,
                                         indices=0, **method_kwargs)]

    def env_is_wrapped(self, wrapper_class, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]
