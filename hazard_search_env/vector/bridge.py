"""From the batched state to what the policies of ``agents/`` read.

* :func:`beliefs` / :func:`views`: environment ``b``'s per-robot
  :class:`~hazard_search_env.env.views.RobotView` objects, each with a
  :class:`~hazard_search_env.beliefs.factored.belief.FactoredBelief` whose marginals are the
  batched ``P[b, i]``, ``R[b, i]`` and whose ``log`` (and ``keys``) are the readings that node
  holds, in the single env's arrival order (step by step: the node's own reading and the
  failure notices by sender, then Alg. 1's exchange by sender and step; a replaced robot's log
  starts as a copy of the base station's, as its belief does).  Under ``comm_multihop`` the
  keys are the single env's, but within one step's exchange the order is by sender and step,
  not the single env's order of the pairs and relay logs (the marginals do not depend on it).
  The MI-gradient controller (``agents.mi_gradient.MIGradientPolicy``) can then label states
  visited in the batched simulator.
* the learned policy's inputs computed from the batched state directly live with the policy,
  in ``agents/learned/batched.py`` (the package never imports ``agents``).

The log comes from :attr:`.VecHazardSearchEnv.arrived` (when each node got each reading) and
the per-robot episode logs ``log_q, log_z, log_f``; the incarnation of a key is the number of
the robot's failures before that step.  Call these before an environment's episode ends (with
auto-reset, the final state is replaced by the next episode's first one).
"""

from __future__ import annotations

import torch

from hazard_search_env.beliefs.factored.belief import FactoredBelief, RowMemo
from hazard_search_env.core.comms import disk_neighbors
from hazard_search_env.core.world import Measurement
from hazard_search_env.env.views import ReadOnlyBelief, RobotView

__all__ = ["node_log", "beliefs", "views"]


def _measurements(env, b: int, i: torch.Tensor, s: torch.Tensor) -> list[Measurement]:
    """The readings ``(robot i, step s)`` of environment ``b`` as :class:`Measurement` records
    (the key's incarnation: the robot's failures before that step)."""
    if i.numel() == 0:
        return []
    f = env.log_f[b].cpu()
    inc = torch.cumsum(f.to(torch.int64), dim=1) - f.to(torch.int64)  # failures before s
    q = env.log_q[b].cpu().to(torch.float64).numpy()
    z = env.log_z[b].cpu().numpy()
    fn = f.numpy()
    incn = inc.numpy()
    return [Measurement((int(r), int(incn[r, k]), int(k) + 1),
                        (float(q[r, k, 0]), float(q[r, k, 1])), int(z[r, k]), int(fn[r, k]))
            for r, k in zip(i.tolist(), s.tolist(), strict=True)]


def _sorted_entries(code: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The entries ``(i, s)`` of ``mask`` in arrival order: by arrival code, sender, step."""
    i, s = torch.nonzero(mask, as_tuple=True)
    L, n = code.shape[1], code.shape[0]
    order = torch.argsort((code[i, s].to(torch.int64) * n + i) * L + s)
    return i[order], s[order]


def node_log(env, b: int, node: int) -> list[Measurement]:
    """The readings node ``node`` (robots ``0..N-1``, the base station ``N``) of environment
    ``b`` holds, as :class:`Measurement` records in arrival order.

    Incremental: the env keeps each node's last answer with a snapshot of what it was built
    from (arrival codes and the readings' records).  When every earlier entry is unchanged and
    every new one arrived later than all of them (the log only grew), only the new readings
    become records; otherwise (a reset, a replaced robot's log copied from the base's, another
    episode) the log is rebuilt.  The answer is a new list either way."""
    code = env.arrived[b, node].cpu()  # (N, L)
    have = code >= 0
    cache = env.__dict__.setdefault("_bridge_logs", {})
    got = cache.get((b, node))
    rec = (env.log_q[b].cpu(), env.log_z[b].cpu(), env.log_f[b].cpu())
    if got is not None:
        old_code, old_rec, log = got
        old = old_code >= 0
        kept = bool((code[old] == old_code[old]).all()) and all(
            bool((a[old] == o[old]).all()) for a, o in zip(rec, old_rec, strict=True))
        fresh = have & ~old
        later = not fresh.any() or not old.any() or code[fresh].min() > old_code[old].max()
        if kept and bool(later):
            i, s = _sorted_entries(code, fresh)
            log.extend(_measurements(env, b, i, s))  # the cached list; callers get copies
            cache[(b, node)] = (code.clone(), tuple(r.clone() for r in rec), log)
            return list(log)
    i, s = _sorted_entries(code, have)
    log = _measurements(env, b, i, s)
    cache[(b, node)] = (code.clone(), tuple(r.clone() for r in rec), log)
    return list(log)


def beliefs(env, b: int, memo: RowMemo | None = None) -> list[FactoredBelief]:
    """Environment ``b``'s beliefs (robots, then the base station) as
    :class:`FactoredBelief` objects (marginals, log and keys from the batched state)."""
    memo = RowMemo() if memo is None else memo
    out = []
    P = env.P[b].cpu().to(torch.float64).numpy()
    R = env.R[b].cpu().to(torch.float64).numpy()
    for j in range(env.n_robots + 1):
        bel = FactoredBelief(env.config, memo)
        bel.set_occupancy(p=P[j], r=R[j])
        bel.log = node_log(env, b, j)
        bel.keys = {m.key for m in bel.log}
        out.append(bel)
    return out


def views(env, b: int, memo: RowMemo | None = None) -> dict[str, RobotView]:
    """Environment ``b``'s per-robot views (what ``ParallelEnv.view`` returns), keyed by agent
    id: the input of ``policy.act(views, observations)``."""
    cfg = env.config
    bels = beliefs(env, b, memo)
    q = env.q[b].cpu().to(torch.float64).numpy()
    t = int(env.t[b])
    out = {}
    for i, agent in enumerate(cfg.agents):
        known = disk_neighbors(q, i, cfg.comm_radius)
        position = q[i].copy()
        others = q[known]
        for arr in (position, others, known):
            arr.flags.writeable = False
        out[agent] = RobotView(agent=agent, index=i, position=position,
                               belief=ReadOnlyBelief(bels[i]),
                               neighbors=tuple(cfg.agents[j] for j in known),
                               neighbor_indices=known, neighbor_positions=others, t=t,
                               config=cfg)
    return out
