"""The disk-model communication protocol of Alg. 1 (Sec. II-E), all of it: contacts, relays of
each robot's own readings, and failure notices.

Nodes are the robots ``0..n-1`` plus the static base station (node ``n``).  Two nodes within
``R_c`` of each other are in contact; at each contact each sends the other its *own* measurements
taken since their last contact (Alg. 1, lines 4-8), so measurements travel one hop, from the
robot that took them.  A robot's failure, with its last position, is observed by the nodes within
``R_c`` of it at that time and by the base station, which hears every robot's heartbeat.  The
measurements a robot had not shared when it failed are lost with it.
"""

from __future__ import annotations

from bisect import bisect_right

import numpy as np

from .world import Measurement

__all__ = ["Communication", "disk_adjacency", "disk_neighbors"]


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
    """Last-contact bookkeeping and message routing of Alg. 1.

    Parameters
    ----------
    n_robots : int
        Number of robots; node ``n_robots`` is the base station.
    radius : float
        Communication radius ``R_c`` in metres.
    """

    def __init__(self, n_robots: int, radius: float) -> None:
        self.n_robots = int(n_robots)
        self.radius = float(radius)
        n = self.n_robots + 1
        self.last_contact = np.full((n, n), -1, dtype=np.int64)
        self.own_logs: list[list[Measurement]] = [[] for _ in range(self.n_robots)]
        self._steps: list[list[int]] = [[] for _ in range(self.n_robots)]

    @property
    def base(self) -> int:
        """Node index of the base station."""
        return self.n_robots

    def record(self, m: Measurement) -> None:
        """Add robot ``m.robot``'s own new measurement to its outbox log (in step order)."""
        steps = self._steps[m.robot]
        if steps and m.step < steps[-1]:
            raise ValueError(f"measurements must be recorded in step order, got {m.key}")
        self.own_logs[m.robot].append(m)
        steps.append(m.step)

    def _since(self, robot: int, tau: int) -> list[Measurement]:
        return self.own_logs[robot][bisect_right(self._steps[robot], tau):]

    def forget(self, robot: int) -> None:
        """A robot failed: its unshared log is lost and its contact times reset."""
        self.own_logs[robot] = []
        self._steps[robot] = []
        self.last_contact[robot, :] = -1
        self.last_contact[:, robot] = -1

    def route(self, t: int, robot_positions: np.ndarray, base_position, measurements,
              failed: np.ndarray) -> tuple[np.ndarray, list[list[Measurement]]]:
        """One step of Alg. 1: who hears what at step ``t``.

        ``measurements[i]`` is robot ``i``'s reading of this step at ``robot_positions[i]``,
        ``failed (n,)`` marks the robots that failed now.  A working robot keeps its own reading
        and records it for later contacts; a failed robot's reading (its failure notice, with
        its last position) reaches the working robots within ``R_c`` and the base station, and
        its unshared log is lost (:meth:`forget`).  Then the working robots and the base
        exchange what each has taken since their last contact (:meth:`exchange`; failed robots
        do not communicate).

        Returns the robots' ``(n, n)`` adjacency of the exchange and, for every node (robots,
        then the base station), the measurements it receives this step (own reading and
        notices first, then the exchange's inbox).  Beliefs apply a batch in key order, so
        the order within a batch does not matter.
        """
        n = self.n_robots
        failed = np.asarray(failed, dtype=bool)
        nodes = np.vstack([robot_positions, np.asarray(base_position, dtype=np.float64)[None]])
        near = disk_adjacency(nodes, self.radius)
        batches: list[list[Measurement]] = [[] for _ in range(n + 1)]
        for i in range(n):
            m = measurements[i]
            if failed[i]:
                for j in range(n + 1):  # the base hears every robot's heartbeat
                    if j != i and (j == n or (not failed[j] and near[i, j])):
                        batches[j].append(m)
                self.forget(i)
            else:
                batches[i].append(m)
                self.record(m)
        active = np.append(~failed, True)
        adj, inbox = self._exchange(t, near & active[:, None] & active[None, :])
        for j in range(n + 1):
            batches[j].extend(inbox[j])
        return adj[:n, :n], batches

    def exchange(self, t: int, node_positions: np.ndarray, active=None
                 ) -> tuple[np.ndarray, list[list]]:
        """Run Alg. 1 at step ``t`` for nodes at ``node_positions (n + 1, 2)``.

        ``active (n + 1,)`` marks the nodes that can communicate (failed robots cannot).
        Returns the adjacency used and, for every node, the list of measurements it receives
        (other robots' own measurements taken after their last contact with it).
        """
        adj = disk_adjacency(node_positions, self.radius)
        if active is not None:
            act = np.asarray(active, dtype=bool)
            adj &= act[:, None] & act[None, :]
        return self._exchange(t, adj)

    def _exchange(self, t: int, adj: np.ndarray) -> tuple[np.ndarray, list[list]]:
        """:meth:`exchange` over a given node adjacency ``(n + 1, n + 1)``."""
        inbox: list[list[Measurement]] = [[] for _ in range(self.n_robots + 1)]
        for i, j in zip(*np.nonzero(np.triu(adj)), strict=True):
            tau = self.last_contact[i, j]
            if tau >= t:
                continue
            if i < self.n_robots:
                inbox[j].extend(self._since(i, tau))
            if j < self.n_robots:
                inbox[i].extend(self._since(j, tau))
            self.last_contact[i, j] = self.last_contact[j, i] = t
        return adj, inbox
