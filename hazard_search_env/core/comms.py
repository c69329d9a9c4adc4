"""The disk-model communication protocol of Alg. 1 (Sec. II-E), all of it: contacts, relays of
each robot's own readings, and failure notices.

Nodes are the robots ``0..n-1`` plus the static base station (node ``n``).  Two nodes within
``R_c`` of each other are in contact; at each contact each sends the other its *own* measurements
taken since their last contact (Alg. 1, lines 4-8), so measurements travel one hop, from the
robot that took them.  A robot's failure, with its last position, is observed by the nodes within
``R_c`` of it at that time and by the base station, which hears every robot's heartbeat.  The
measurements a robot had not shared when it failed are lost with it.

**Faults** (``drop_prob``, ``delay``, ``radio_failure_prob``; all 0 by default, when no random
draw is made and the protocol is the one above).  A *message* is one direction of one contact
(the sender's own readings since what the receiver last acknowledged) or one failure notice to a
neighbour:

* each message is lost with probability ``drop_prob`` (one uniform draw per message, from the
  generator given, in a fixed order: notices by failed robot and receiver, then contacts in
  row-major pair order, ``i -> j`` before ``j -> i``);
* a delivered message arrives exactly ``delay`` steps after it was sent (``delay = 0``: in the
  step it was sent) and is incorporated in the receiver's batch of that step;
* at the start of every step each working robot's radio fails with probability
  ``radio_failure_prob`` (one draw per robot, before the drops), for the rest of that robot's
  life: it neither sends nor receives, keeps its own readings (in its belief and its outbox,
  which nobody can empty), and when it fails nobody hears it (no notice, no heartbeat; the
  robot is still replaced at the base, with a working radio).

What is sent again: the link acknowledges delivered messages, so the sender's pointer for a
receiver (:attr:`Communication.sent`) advances only when a message gets through; a lost contact
message's readings go out again, with the newer ones, at the next contact.  What is lost: a lost
failure notice (the failed robot cannot repeat it); messages still in flight to a robot that
fails before they arrive (its successor starts from the base station's belief and is sent every
reading again at its first contacts); the readings a robot had not got through when it failed.
Messages in flight *from* a robot that fails still arrive.  The base station learns every
failure from the heartbeat, never lost, but ``delay`` steps late.  Every reading keeps its key,
and beliefs skip keys they hold, so no reading counts twice whatever arrives twice.

**Outboxes are pruned** once delivered (:meth:`Communication.route`): a reading that every other
node's belief is known to hold (:attr:`Communication.delivered`; a replaced robot's belief is a
copy of the base station's) can never be news to anyone and is dropped from its robot's outbox.
What is then no longer sent is what the receivers already hold, so pruning changes no belief.

**Multi-hop** (``multihop=True``; off by default, when the protocol is Alg. 1 as above): every
node, the base station included, also passes on the readings it received (relay).  A node's
*relay log* is every reading it holds, in the order it got them (its own readings, notices,
readings from others); at a contact each side sends the entries of its log it has not offered
to the other yet, less those the other holds or has in flight (the link's acknowledgements,
as above).  A reading received in step ``t`` is passed on from step ``t + 1`` (one hop per
step, whatever the order of the pairs), and it reaches each node at most once per robot's
life: the faults, draws and losses are those above, message for message.  A failed robot's
successor holds what the base station holds and relays it.  Relay logs are pruned of readings
every node that may still receive holds (a slot per reading stays behind, as in the beliefs'
own logs).
"""

from __future__ import annotations

from bisect import bisect_right
from collections import deque

import numpy as np

from hazard_search_env.core.world import Measurement

__all__ = ["Communication", "disk_adjacency", "disk_neighbors"]

_NEVER = np.iinfo(np.int64).max  # the diagonal of ``delivered``: a node never sends to itself


def disk_adjacency(positions: np.ndarray, radius: float) -> np.ndarray:
    """Boolean ``(N, N)`` adjacency of the disk model: ``|q_i - q_j| <= R_c``, no self-loops."""
    p = np.asarray(positions, dtype=np.float64)
    d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1)
    adj = d <= radius
    np.fill_diagonal(adj, False)
    return adj


def disk_neighbors(positions: np.ndarray, i: int, radius: float) -> np.ndarray:
    """Indices of the nodes within ``R_c`` of node ``i`` (row ``i`` of :func:`disk_adjacency`)."""
    p = np.asarray(positions, dtype=np.float64)
    near = np.linalg.norm(p - p[i], axis=1) <= radius
    near[i] = False
    return np.flatnonzero(near)


class Communication:
    """Last-contact bookkeeping and message routing of Alg. 1, with optional faults.

    Parameters
    ----------
    n_robots : int
        Number of robots; node ``n_robots`` is the base station.
    radius : float
        Communication radius ``R_c`` in metres.
    drop_prob : float
        Probability that a message is lost (default 0; see the module notes).
    delay : int
        Steps between sending and arrival of every delivered message (default 0).
    radio_failure_prob : float
        Per-step probability that a working robot's radio fails for good (default 0).
    rng : numpy.random.Generator, optional
        The draws of the faults; required when ``drop_prob`` or ``radio_failure_prob`` is
        above 0.
    multihop : bool
        Also relay the readings received from others (default ``False``: Alg. 1's one hop;
        see the module notes).

    Attributes
    ----------
    last_contact : (n + 1, n + 1) int
        Step of the last contact of each pair (``-1``: none since a failure).
    sent : (n + 1, n + 1) int
        ``sent[i, j]``: the step up to which ``i``'s own readings went out to ``j`` in a
        message that got through (acknowledged); the next contact sends the rest.
    delivered : (n + 1, n + 1) int
        ``delivered[i, j]``: the step up to which ``j``'s belief holds all of ``i``'s own
        readings (what outbox pruning relies on); the diagonal holds the largest int64.
    """

    def __init__(self, n_robots: int, radius: float, drop_prob: float = 0.0, delay: int = 0,
                 rng: np.random.Generator | None = None, radio_failure_prob: float = 0.0,
                 multihop: bool = False) -> None:
        self.n_robots = int(n_robots)
        self.radius = float(radius)
        if not 0.0 <= float(drop_prob) <= 1.0:
            raise ValueError(f"drop_prob must lie in [0, 1], got {drop_prob!r}")
        if isinstance(delay, bool) or int(delay) != delay or delay < 0:
            raise ValueError(f"delay must be an integer >= 0, got {delay!r}")
        if not 0.0 <= float(radio_failure_prob) <= 1.0:
            raise ValueError(f"radio_failure_prob must lie in [0, 1], got {radio_failure_prob!r}")
        if (drop_prob > 0 or radio_failure_prob > 0) and rng is None:
            raise ValueError("rng is required when drop_prob or radio_failure_prob is above 0")
        self.drop_prob = float(drop_prob)
        self.radio_failure_prob = float(radio_failure_prob)
        self.delay = int(delay)
        self.rng = rng
        n = self.n_robots + 1
        self.last_contact = np.full((n, n), -1, dtype=np.int64)
        self.sent = np.full((n, n), -1, dtype=np.int64)
        self.delivered = np.full((n, n), -1, dtype=np.int64)
        np.fill_diagonal(self.delivered, _NEVER)
        self.own_logs: list[list[Measurement]] = [[] for _ in range(self.n_robots)]
        self._steps: list[list[int]] = [[] for _ in range(self.n_robots)]
        self._epoch = np.zeros(n, dtype=np.int64)  # renewed when a robot fails
        #: whether each robot's radio works (the base station's always does)
        self.radio_ok = np.ones(self.n_robots, dtype=bool)
        # (arrival, receiver, receiver epoch, sender, sender epoch, sent at, readings, outbox?)
        self._in_flight: deque = deque()
        if not isinstance(multihop, (bool, np.bool_)):
            raise ValueError(f"multihop must be a bool, got {multihop!r}")
        self.multihop = bool(multihop)
        if self.multihop:
            #: the keys each node's belief holds (or takes in this step's batch)
            self.held: list[set] = [set() for _ in range(n)]
            #: each node's relay log: what it holds, in arrival order (``None``: pruned)
            self.relay_logs: list[list[Measurement | None]] = [[] for _ in range(n)]
            self._index: list[dict] = [{} for _ in range(n)]  # key -> slot in the relay log
            self._pending: list[set] = [set() for _ in range(n)]  # keys in flight to the node
            self._staged: list[list[Measurement]] = [[] for _ in range(n)]  # relayed next step
            #: ``offered[i, j]``: the slots of ``i``'s relay log offered to ``j`` (acknowledged)
            self.offered = np.zeros((n, n), dtype=np.int64)
            self._candidates: set = set()  # keys that reached a node in this step
            self._recheck = False  # the receivers changed: every live key is a candidate

    @property
    def base(self) -> int:
        """Node index of the base station."""
        return self.n_robots

    @property
    def in_flight(self) -> int:
        """Number of messages sent and not yet arrived (``delay > 0``)."""
        return len(self._in_flight)

    def record(self, m: Measurement) -> None:
        """Add robot ``m.robot``'s own new measurement to its outbox log (in step order)."""
        steps = self._steps[m.robot]
        if steps and m.step < steps[-1]:
            raise ValueError(f"measurements must be recorded in step order, got {m.key}")
        if self.multihop:  # straight into its relay log: sent in this step's contacts
            self._steps[m.robot] = [m.step]
            self.held[m.robot].add(m.key)
            self._candidates.add(m.key)
            self._index[m.robot][m.key] = len(self.relay_logs[m.robot])
            self.relay_logs[m.robot].append(m)
            return
        self.own_logs[m.robot].append(m)
        steps.append(m.step)

    # ---- multi-hop bookkeeping -------------------------------------------------------------
    def _hold(self, node: int, msgs: list) -> None:
        """``node``'s belief takes ``msgs`` now; it relays them from its next contact step."""
        held = self.held[node]
        for m in msgs:
            held.add(m.key)
            self._candidates.add(m.key)
        self._staged[node].extend(msgs)

    def _flush(self, node: int) -> None:
        log, index = self.relay_logs[node], self._index[node]
        for m in self._staged[node]:
            index[m.key] = len(log)
            log.append(m)
        self._staged[node] = []

    def _offer(self, sender: int, receiver: int) -> list[Measurement]:
        """The entries of ``sender``'s relay log not yet offered to ``receiver``, less what it
        holds or has in flight."""
        log = self.relay_logs[sender]
        held, pending = self.held[receiver], self._pending[receiver]
        return [m for m in log[int(self.offered[sender, receiver]):]
                if m is not None and m.key not in held and m.key not in pending]

    def _prune_relays(self) -> None:
        """Drop from every relay log the readings every node that may still receive holds."""
        n = self.n_robots
        receivers = [self.held[r] for r in range(n) if self.radio_ok[r]] + [self.held[n]]
        if self._recheck:
            cands = set().union(*(ix.keys() for ix in self._index))
        else:
            cands = self._candidates
        for key in cands:
            if all(key in h for h in receivers):
                for log, index in zip(self.relay_logs, self._index, strict=True):
                    slot = index.pop(key, None)
                    if slot is not None:
                        log[slot] = None
        self._candidates = set()
        self._recheck = False

    def relay_backlog(self) -> list[int]:
        """Live (unpruned) entries of each node's relay log (multi-hop only)."""
        return [len(ix) for ix in self._index]

    def _since(self, robot: int, tau: int) -> list[Measurement]:
        return self.own_logs[robot][bisect_right(self._steps[robot], tau):]

    def forget(self, robot: int) -> None:
        """A robot failed: its unshared log is lost, its contact times and pointers reset, and
        the messages in flight to it are lost."""
        self.own_logs[robot] = []
        self._steps[robot] = []
        for arr in (self.last_contact, self.sent, self.delivered):
            arr[robot, :] = -1
            arr[:, robot] = -1
        self.delivered[robot, robot] = _NEVER
        self._epoch[robot] += 1
        self.radio_ok[robot] = True  # its successor has a working radio
        if self.multihop:
            self.held[robot] = set()
            self.relay_logs[robot] = []
            self._index[robot] = {}
            self._pending[robot] = set()
            self._staged[robot] = []
            self.offered[robot, :] = 0
            self.offered[:, robot] = 0
            self._recheck = True

    def _dropped(self, count: int) -> np.ndarray:
        """Which of ``count`` messages are lost (no draw without drops)."""
        if self.drop_prob == 0.0 or count == 0:
            return np.zeros(count, dtype=bool)
        return self.rng.random(count) < self.drop_prob

    def _send(self, t: int, sender: int, receiver: int, msgs: list, inbox: list,
              outbox: bool) -> None:
        """Deliver ``msgs`` now (``delay = 0``) or put them in flight."""
        if self.delay == 0:
            inbox[receiver].extend(msgs)
            if self.multihop:
                self._hold(receiver, msgs)
            elif outbox:
                self.delivered[sender, receiver] = t
            return
        if self.multihop:
            self._pending[receiver].update(m.key for m in msgs)
        self._in_flight.append((t + self.delay, receiver, int(self._epoch[receiver]), sender,
                                int(self._epoch[sender]), t, msgs, outbox))

    def _arrivals(self, t: int, inbox: list) -> None:
        """Messages arriving at step ``t``, to receivers that have not failed since."""
        q = self._in_flight
        while q and q[0][0] <= t:
            _, r, r_epoch, s, s_epoch, sent_at, msgs, outbox = q.popleft()
            if self._epoch[r] != r_epoch or (r < self.n_robots and not self.radio_ok[r]):
                continue  # the receiver failed, or its radio did, meanwhile: lost
            if self.multihop:
                self._pending[r].difference_update(m.key for m in msgs)
                msgs = [m for m in msgs if m.key not in self.held[r]]
                self._hold(r, msgs)
            inbox[r].extend(msgs)
            if outbox and self._epoch[s] == s_epoch:
                self.delivered[s, r] = max(self.delivered[s, r], sent_at)

    def route(self, t: int, robot_positions: np.ndarray, base_position, measurements,
              failed: np.ndarray) -> tuple[np.ndarray, list[list[Measurement]]]:
        """One step of Alg. 1: who hears what at step ``t``.

        ``measurements[i]`` is robot ``i``'s reading of this step at ``robot_positions[i]``,
        ``failed (n,)`` marks the robots that failed now.  A working robot keeps its own reading
        and records it for later contacts; a failed robot's reading (its failure notice, with
        its last position) reaches the working robots within ``R_c`` and the base station, and
        its unshared log is lost (:meth:`forget`).  Then the working robots and the base
        exchange what each has taken since their last contact (:meth:`exchange`; failed robots
        do not communicate).  Under faults (module notes) messages may be lost or arrive later.
        Last, the outboxes are pruned of readings every node holds.

        The caller must incorporate every node's batch (a failed robot's belief excepted, which
        is replaced by a copy of the base station's): pruning relies on it.

        Returns the robots' ``(n, n)`` adjacency of the exchange and, for every node (robots,
        then the base station), the measurements it receives this step (own reading and
        notices first, then the exchange's inbox).  Beliefs apply a batch in key order, so
        the order within a batch does not matter.
        """
        n = self.n_robots
        failed = np.asarray(failed, dtype=bool)
        if self.radio_failure_prob > 0.0:
            before = int(self.radio_ok.sum())
            self.radio_ok &= ~(self.rng.random(n) < self.radio_failure_prob)
            if self.multihop and int(self.radio_ok.sum()) != before:
                self._recheck = True  # fewer receivers: more readings held by all of them
        nodes = np.vstack([robot_positions, np.asarray(base_position, dtype=np.float64)[None]])
        near = disk_adjacency(nodes, self.radius)
        batches: list[list[Measurement]] = [[] for _ in range(n + 1)]
        for i in range(n):
            m = measurements[i]
            if failed[i] and not self.radio_ok[i]:
                self.forget(i)  # nobody hears a robot without a radio fail
            elif failed[i]:
                ok = ~failed & self.radio_ok
                hear = [j for j in range(n + 1)  # the base hears every robot's heartbeat
                        if j != i and (j == n or (ok[j] and near[i, j]))]
                lost = self._dropped(len(hear) - 1)  # never the base's (the last)
                for j, drop in zip(hear, [*lost, False], strict=True):
                    if not drop:
                        self._send(t, i, j, [m], batches, outbox=False)
                self.forget(i)
            else:
                batches[i].append(m)
                self.record(m)
        working = ~failed if self.radio_failure_prob == 0.0 else ~failed & self.radio_ok
        active = np.append(working, True)
        adj, inbox = self._exchange(t, near & active[:, None] & active[None, :])
        if self._in_flight:
            self._arrivals(t, inbox)
        for j in range(n + 1):
            batches[j].extend(inbox[j])
        if self.multihop:
            for j in range(n + 1):
                self._flush(j)
            for j in np.flatnonzero(failed):  # its successor starts from the base's belief
                self.held[j] = set(self.held[n])
                self.relay_logs[j] = [m for m in self.relay_logs[n] if m is not None]
                self._index[j] = {m.key: k for k, m in enumerate(self.relay_logs[j])}
            self._prune_relays()
            return adj[:n, :n], batches
        if failed.any():
            for j in np.flatnonzero(failed):  # its successor starts from the base's belief
                self.delivered[:, j] = self.delivered[:, n]
                self.delivered[j, j] = _NEVER
        self._prune()
        return adj[:n, :n], batches

    def _prune(self) -> None:
        """Drop from each outbox the readings that every node that may still receive one holds
        (a robot without a radio never receives again; its successor starts from the base
        station's belief, which is a node)."""
        held = self.delivered[: self.n_robots]  # the diagonal holds _NEVER: no self-delivery
        if not self.radio_ok.all():
            held = np.where(np.append(self.radio_ok, True)[None, :], held, _NEVER)
        for r, horizon in enumerate(held.min(axis=1).tolist()):
            steps = self._steps[r]
            if steps and steps[0] <= horizon:
                cut = bisect_right(steps, horizon)
                del self.own_logs[r][:cut]
                del steps[:cut]

    def exchange(self, t: int, node_positions: np.ndarray, active=None
                 ) -> tuple[np.ndarray, list[list]]:
        """Run Alg. 1 at step ``t`` for nodes at ``node_positions (n + 1, 2)``.

        ``active (n + 1,)`` marks the nodes that can communicate (failed robots cannot).
        Returns the adjacency used and, for every node, the list of measurements it receives
        (other robots' own measurements taken after their last contact with it, and what
        arrives now under ``delay``).
        """
        adj = disk_adjacency(node_positions, self.radius)
        if active is not None:
            act = np.asarray(active, dtype=bool)
            adj &= act[:, None] & act[None, :]
        adj, inbox = self._exchange(t, adj)
        self._arrivals(t, inbox)
        if self.multihop:
            for j in range(self.n_robots + 1):
                self._flush(j)
        return adj, inbox

    def _exchange(self, t: int, adj: np.ndarray) -> tuple[np.ndarray, list[list]]:
        """:meth:`exchange` over a given node adjacency ``(n + 1, n + 1)`` (no arrivals)."""
        n = self.n_robots
        inbox: list[list[Measurement]] = [[] for _ in range(n + 1)]
        rows, cols = np.nonzero(np.triu(adj))
        last = self.last_contact
        pairs = [(i, j) for i, j in zip(rows.tolist(), cols.tolist(), strict=True)
                 if last[i, j] < t]
        lost = self._dropped(2 * len(pairs)).tolist() if self.drop_prob > 0.0 else None
        sent = self.sent
        if self.multihop:  # both sides relay their logs, the base station's included
            offered = self.offered
            for k, (i, j) in enumerate(pairs):
                for a, b, drop in ((i, j, lost and lost[2 * k]), (j, i, lost and lost[2 * k + 1])):
                    if not drop:
                        self._send(t, a, b, self._offer(a, b), inbox, outbox=True)
                        offered[a, b] = len(self.relay_logs[a])
                        sent[a, b] = t
                last[i, j] = last[j, i] = t
            return adj, inbox
        for k, (i, j) in enumerate(pairs):
            # the base has no readings of its own; a lost message is resent at the next contact
            if i < n and not (lost and lost[2 * k]):
                self._send(t, i, j, self._since(i, sent[i, j]), inbox, outbox=True)
                sent[i, j] = t
            if j < n and not (lost and lost[2 * k + 1]):
                self._send(t, j, i, self._since(j, sent[j, i]), inbox, outbox=True)
                sent[j, i] = t
            last[i, j] = last[j, i] = t
        return adj, inbox
