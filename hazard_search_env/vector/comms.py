"""Alg. 1 (the disk-model exchange of :class:`.comms.Communication`) for many environments,
fault-free, as tensors.

Nodes are the robots ``0..N-1`` and the base station ``N``.  The bookkeeping is one integer
per (sender robot, receiver node): ``held[b, i, j]``, the step up to which node ``j``'s belief
holds all of robot ``i``'s own readings of its current incarnation (``delivered`` of
:class:`.comms.Communication`; -1 after either fails).  Without faults a contact sends the
sender's readings since the receiver's last acknowledgement, and the receiver skips those it
holds (by key), so what a contact at step ``t`` *adds* to ``j``'s batch is exactly robot
``i``'s readings with steps in ``(max(held[i, j], birth_i), t]`` (its incarnation started at
``birth_i``), after which ``held[i, j] = t``.  A replaced robot starts from a copy of the base
station's belief, so it inherits the base's column.

The readings a robot has not yet got to every node (its *backlog*, Alg. 1's outbox) stay in
the per-robot log of the episode, ``(B, N, max_cycles)`` slots indexed by step: a robot takes
one reading per step, so the log never overflows and no reading is ever dropped.

**Multi-hop** (``comm_multihop=True``, :func:`route_multihop`; the module notes "Multi-hop"
of :mod:`.core.comms`, fault-free).  Every node also relays what it received, so what a node
holds of a robot is no longer a prefix of its steps (a failure notice, heard by the
neighbours, may come before the readings that led to it; a failed robot's readings go on
travelling after it).  The bookkeeping is then the held bitmap itself: node ``j`` holds robot
``i``'s reading of step ``s`` iff ``arrived[b, j, i, s - 1] >= 0`` (one slot per robot and
step, so one key per slot, whatever the incarnation).  Without faults the single env's
protocol reduces to one synchronous rule per step: a working robot offers what it held at the
end of the previous step plus its own new reading, the base station what it held; what node
``j`` adds in the exchange is the union of what its contacts offer, less what it holds after
its own reading and the failure notices of this step (each reading once, nothing twice; what
a node received this step is relayed from the next, one hop per step).  A replaced robot
holds the base station's readings.  The bitmap has a slot for every step of the episode, so
nothing is ever dropped; a step past ``max_cycles`` (no slot) is refused by the env.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

__all__ = ["Deliveries", "route", "route_multihop"]


@dataclass
class Deliveries:
    """This step's readings per receiving node, flat and sorted by ``(env, node, sender,
    step)`` (key order within a node's batch).

    ``node`` the flat receiving node ``b * (N + 1) + j``; ``sender``; ``step``; ``env``.
    ``notice_*``: failure notices (the failed robot's ``f = 1`` reading at its failure site,
    of step ``notice_step``: this step's, or an earlier one relayed under multi-hop), sorted
    the same way.  The readings (not notices) all have ``f = 0``.
    """

    env: torch.Tensor
    node: torch.Tensor
    sender: torch.Tensor
    step: torch.Tensor
    notice_env: torch.Tensor
    notice_node: torch.Tensor
    notice_sender: torch.Tensor
    notice_step: torch.Tensor


def disk(nodes: torch.Tensor, radius: float) -> torch.Tensor:
    """``(B, M, M)`` bool: ``|q_i - q_j| <= R_c``, no self-loops (:func:`.comms.disk_adjacency`)."""
    diff = nodes[:, :, None, :] - nodes[:, None, :, :]
    adj = torch.linalg.vector_norm(diff, dim=-1) <= radius
    eye = torch.eye(nodes.shape[1], dtype=torch.bool, device=nodes.device)
    return adj & ~eye


def route(held: torch.Tensor, birth: torch.Tensor, t: torch.Tensor, near: torch.Tensor,
          failed: torch.Tensor) -> tuple[torch.Tensor, Deliveries]:
    """One step of Alg. 1 in every environment; updates ``held`` in place (contacts) and
    returns the robots' exchange adjacency ``(B, N, N)`` and the deliveries.

    ``held (B, N, N + 1)``, ``birth (B, N)``, ``t (B,)`` this step, ``near (B, N + 1, N + 1)``
    the disk graph of the nodes, ``failed (B, N)``.  The caller handles the replacement
    (:func:`replace`).
    """
    B, N = failed.shape
    dev = failed.device
    working = ~failed
    active = torch.cat([working, torch.ones((B, 1), dtype=torch.bool, device=dev)], dim=1)
    contact = near & active[:, :, None] & active[:, None, :]  # (B, N+1, N+1)
    send = contact[:, :N, :]  # sender robot i -> node j
    lo = torch.maximum(held, birth[:, :, None])
    tt = t[:, None, None]
    lo = torch.where(send, lo, tt)  # no contact: nothing
    # own reading of a working robot: the step (t - 1, t]
    eye = torch.eye(N, N + 1, dtype=torch.bool, device=dev)[None]
    lo = torch.where(eye & working[:, :, None], tt - 1, lo)
    count = (tt - lo).transpose(1, 2)  # (B, N+1 receivers, N senders)
    pairs = torch.nonzero(count > 0)  # sorted (b, j, i)
    n_each = count[pairs[:, 0], pairs[:, 1], pairs[:, 2]]
    rep = torch.repeat_interleave(torch.arange(pairs.shape[0], device=dev), n_each)
    first = torch.cumsum(n_each, 0) - n_each
    offset = torch.arange(rep.shape[0], device=dev) - first[rep]
    pb, pj, pi = pairs[rep, 0], pairs[rep, 1], pairs[rep, 2]
    step = t[pb] - n_each[rep] + 1 + offset
    held.copy_(torch.where(send, tt, held))
    # failure notices: the base always, working robots within R_c
    hear = torch.cat([near[:, :N, :N] & working[:, None, :],
                      torch.ones((B, N, 1), dtype=torch.bool, device=dev)], dim=2)
    hear = hear & failed[:, :, None]  # (B, sender i, receiver j)
    npairs = torch.nonzero(hear.transpose(1, 2))  # (b, j, i)
    d = Deliveries(env=pb, node=pb * (N + 1) + pj, sender=pi, step=step,
                   notice_env=npairs[:, 0], notice_node=npairs[:, 0] * (N + 1) + npairs[:, 1],
                   notice_sender=npairs[:, 2], notice_step=t[npairs[:, 0]])
    return contact[:, :N, :N], d


def route_multihop(held: torch.Tensor, failures: torch.Tensor, t: torch.Tensor,
                   near: torch.Tensor, failed: torch.Tensor
                   ) -> tuple[torch.Tensor, Deliveries]:
    """One step of multi-hop Alg. 1 in every environment (module notes); changes nothing.

    ``held (B, N + 1, N, T)`` bool: node ``j`` holds robot ``i``'s reading of step ``s + 1``
    at the end of the previous step (``T``: the steps so far, ``max(t)``); ``failures
    (B, N, T)`` bool: that reading is a failure notice (``f = 1``; this step's included);
    ``t (B,)``, ``near (B, N + 1, N + 1)``, ``failed (B, N)`` as in :func:`route`.  The caller
    records the deliveries (in ``held``'s source, ``arrived``) and copies the base station's
    holdings into the replaced robots.
    """
    B, N = failed.shape
    T = held.shape[-1]
    dev = failed.device
    working = ~failed
    active = torch.cat([working, torch.ones((B, 1), dtype=torch.bool, device=dev)], dim=1)
    contact = near & active[:, :, None] & active[:, None, :]  # (B, N+1, N+1)
    now = torch.nn.functional.one_hot(t - 1, T).to(torch.bool)  # (B, T): this step's slot
    eye = torch.eye(N + 1, N, dtype=torch.bool, device=dev)[None]  # node j == robot i
    own = (eye & working[:, None, :])[..., None] & now[:, None, None, :]  # (B, N+1, N, T)
    offer = held | own  # what each node relays now (a failed robot is no contact)
    # failure notices: the base always, working robots within R_c
    hear = torch.cat([near[:, :N, :N] & working[:, None, :],
                      torch.ones((B, N, 1), dtype=torch.bool, device=dev)], dim=2)
    hear = (hear & failed[:, :, None]).transpose(1, 2)  # (B, receiver j, sender i)
    notice = hear[..., None] & now[:, None, None, :]
    before = offer | notice  # held before the exchange
    c = contact.to(torch.float32)
    got = torch.bmm(c, offer.reshape(B, N + 1, N * T).to(torch.float32)) > 0
    new = got.reshape(B, N + 1, N, T) & ~before
    f = failures[:, None, :, :]
    rb, rj, ri, rs = torch.nonzero((own | new) & ~f, as_tuple=True)  # sorted (b, j, i, s)
    nb, nj, ni, ns = torch.nonzero(notice | (new & f), as_tuple=True)
    d = Deliveries(env=rb, node=rb * (N + 1) + rj, sender=ri, step=rs + 1,
                   notice_env=nb, notice_node=nb * (N + 1) + nj, notice_sender=ni,
                   notice_step=ns + 1)
    return contact[:, :N, :N], d


def replace(held: torch.Tensor, failed: torch.Tensor) -> None:
    """Failed robots restart from the base station's belief: they hold what the base holds
    (``held[:, :, j] = held[:, :, N]``), and their own (new) readings are held by nobody."""
    B, N = failed.shape
    base_col = held[:, :, N:N + 1].expand(B, N, N)
    held[:, :, :N] = torch.where(failed[:, None, :], base_col, held[:, :, :N])
    held.masked_fill_(failed[:, :, None], -1)
