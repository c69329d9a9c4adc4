"""The paper's controller as the reference policy: follow the analytic MI gradient (eq. 23).

Robot ``i`` computes its own control from its read-only view (``env.view(agent)``): its own
belief, its own position and the positions of the robots it currently knows of (within
``R_c``).  The control is the gradient of ``I[V_C, Z_C]`` with respect to ``q_i`` under the
selected approximation (the config's ``approximation`` unless a method is given: ``"ff"`` by
default, Alg. 2, or ``"full"``, ``"sn"``, ``"pw"``, ``"fi"``), asked of the belief
(:meth:`~hazard_search_env.belief.Belief.information_gradient`), which uses the same information
code as the env's reward.  The action ``g / (|g| + eps)`` makes the env
move the robot by ``k g / (|g| + eps)``, exactly eq. 23.  Hazard avoidance comes only from the
model: a failed sensor gives no information, so the gradient points away from likely hazards.

Clique cap (a deviation from Alg. 2).  Before asking the belief for the gradient, a robot keeps
itself and its ``max_clique_robots - 1`` nearest known robots (nearest first, ties by index) and
drops the others.  Alg. 2 takes every robot of the footprint-overlap component (FF) or every
known robot (Full); their MI costs ``2^n`` reading patterns, so a team of 32 or 64 robots
clustered within ``R_c`` would ask for an intractable clique (the MI code refuses more than 20
robots).  The dropped robots are the farthest, whose footprints overlap the robot's least, so
their terms of eqs. 16-22 are the smallest.  The default cap of 8 exceeds the paper's team of 4,
so there the control is exactly Alg. 2; ``max_clique_robots=None`` disables the cap.

Critical points.  The paper is silent on what a robot does where the gradient vanishes (at the
start far from any unresolved region, or once its local region is resolved).  Here, when
``|g| < grad_tol`` or the information available at the robot's position ``I[X; z_i]`` is below
``mi_tol`` (a local maximum not worth staying at), the robot heads for the most uncertain place
it knows of along the safest path its own belief allows:

1. a risk map on a lattice of ``planner_spacing`` (1 m): the probability of surviving one step at
   ``x``, ``s(x) = (1 - p_f) prod_k (1 - psi(k in H) alpha(x, k))`` (the mean-field value of
   eq. 2 under the hazard belief, exact for at most one hazard);
2. shortest paths (Dijkstra, 8-connected) from the robot with edge cost
   ``length * (1 + risk_weight * (-log s) / k)``: metres plus ``risk_weight`` metres per nat of
   expected log-survival along the edge (``k`` the step size: ``length / k`` steps);
3. the goal is the target leaf maximizing ``h(phi_j) / (cost_j + R)`` (``h`` the binary entropy
   of the leaf's occupancy, ``cost_j`` the path cost to its centre, ``R`` the sensor radius):
   uncertainty per metre travelled, so any uncertain leaf beats a resolved one; if no leaf
   is uncertain (``max h < resolved_entropy``: the belief considers the world resolved, which a
   model mismatch such as a target in the corner of a coarse cell can cause), the goal is the
   lattice node least exposed to the sensor so far, ``sum_t g_s(q_t, x)`` over the measurement
   positions in the robot's log, plus ``distance_weight * cost`` (coverage);
4. the robot moves towards the first lattice node of that path at least 1 m away.

The gradient takes over again once ``I[X; z_i] >= resume_factor * mi_tol`` (hysteresis: without it
a robot leaving a resolved region is pulled back by the weak gradient of its local maximum).
Hazard avoidance in both modes comes from the model (the failure likelihood of eq. 2 under the
hazard belief), not from a hand-made repulsion.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from hazard_search_env import information
from hazard_search_env.comms import disk_adjacency
from hazard_search_env.config import HazardSearchConfig
from hazard_search_env.control import direction
from hazard_search_env.views import RobotView

from .base import views_for

__all__ = ["MIGradientPolicy"]


def _binary_entropy(p: np.ndarray) -> np.ndarray:
    p = np.clip(p, 1e-12, 1 - 1e-12)
    return -(p * np.log(p) + (1 - p) * np.log1p(-p))


class MIGradientPolicy:
    """Eq. 23 with a selectable MI approximation (``ff``, ``full``, ``sn``, ``pw``, ``fi``).

    Parameters
    ----------
    method : str, optional
        The approximation of Sec. VI used for each robot's gradient; default: the env config's
        ``approximation`` (``"ff"`` unless changed).
    grad_tol : float
        Gradient norm (nats / m) below which the robot is at a critical point.
    mi_tol : float
        Information at the robot's position (nats) below which its neighbourhood is resolved.
    resume_factor : float
        An exploring robot returns to the gradient once ``I[X; z_i] >= resume_factor * mi_tol``.
    distance_weight : float
        Exposure per metre traded against distance when choosing a coverage goal.
    risk_weight : float
        Metres of detour accepted per nat of expected log-survival on the way (planner).
    resolved_entropy : float
        Below this largest leaf entropy (nats) the planner switches to coverage.
    planner_spacing : float
        Lattice spacing of the critical-point planner in metres.
    max_clique_robots : int or None
        At most this many robots (the robot itself included) in the clique given to the belief:
        the robot and its ``max_clique_robots - 1`` nearest known robots (nearest first, ties by
        index).  A deviation from Alg. 2, which takes the whole component, for teams too large
        for the ``2^n`` patterns of the clique MI (see the module notes); default 8, above the
        paper's 4 robots, so the paper scenario is unchanged.  ``None``: no cap.
    """

    def __init__(self, method: str | None = None, grad_tol: float = 1e-4, mi_tol: float = 0.01,
                 resume_factor: float = 2.0, distance_weight: float = 0.02,
                 risk_weight: float = 20.0, resolved_entropy: float = 0.05,
                 planner_spacing: float = 1.0, max_clique_robots: int | None = 8) -> None:
        if method is not None and method not in information.METHODS:
            raise ValueError(f"method must be one of {information.METHODS}, got {method!r}")
        if max_clique_robots is not None and (
                isinstance(max_clique_robots, (bool, np.bool_))
                or not isinstance(max_clique_robots, (int, np.integer)) or max_clique_robots < 1):
            raise ValueError("max_clique_robots must be an integer >= 1 or None, "
                             f"got {max_clique_robots!r}")
        self.max_clique_robots = None if max_clique_robots is None else int(max_clique_robots)
        self.method = method
        self.name = "mi_gradient" if method is None else f"mi_gradient:{method}"
        self.grad_tol = float(grad_tol)
        self.mi_tol = float(mi_tol)
        self.resume_factor = float(resume_factor)
        self.distance_weight = float(distance_weight)
        self.risk_weight = float(risk_weight)
        self.resolved_entropy = float(resolved_entropy)
        self.planner_spacing = float(planner_spacing)
        self._lattice: tuple | None = None
        self.last_mode: dict[str, str] = {}

    def reset(self, seed: int | None = None) -> None:  # deterministic policy
        self.last_mode = {}

    def method_for(self, config: HazardSearchConfig) -> str:
        """The approximation used: the one given, else ``config.approximation``."""
        return config.approximation if self.method is None else self.method

    def clique_positions(self, view: RobotView) -> np.ndarray:
        """The robots given to the belief, ``(n, 2)``: row 0 the robot, then (at most
        ``max_clique_robots - 1``) its nearest known robots, nearest first, ties by index.

        With no more known robots than the cap, :attr:`RobotView.team_positions` unchanged
        (the robot, then the others by index).
        """
        q = view.team_positions  # the robot, then the robots it knows of, by index
        cap = self.max_clique_robots
        if cap is None or len(q) <= cap:
            return q
        d2 = ((q[1:] - q[0]) ** 2).sum(axis=1)
        keep = np.argsort(d2, kind="stable")[:cap - 1]  # stable: ties by index
        return np.vstack([q[:1], q[1:][keep]])

    def gradient(self, view: RobotView) -> tuple[np.ndarray, float]:
        """The robot's MI gradient ``(2,)`` and the information ``I[X; z_i]`` at its position,
        for the clique of :meth:`clique_positions`."""
        q = self.clique_positions(view)
        adj = disk_adjacency(q, view.config.comm_radius)
        return view.belief.information_gradient(q, self.method_for(view.config), adjacency=adj)

    def _lattice_for(self, cfg):
        key = (cfg.width, cfg.height, self.planner_spacing)
        if self._lattice is None or self._lattice[0] != key:
            nx = max(2, int(round(cfg.width / self.planner_spacing)))
            ny = max(2, int(round(cfg.height / self.planner_spacing)))
            xs = (np.arange(nx) + 0.5) * cfg.width / nx
            ys = (np.arange(ny) + 0.5) * cfg.height / ny
            gx, gy = np.meshgrid(xs, ys, indexing="ij")
            nodes = np.column_stack([gx.ravel(), gy.ravel()])
            idx = np.arange(nx * ny).reshape(nx, ny)
            src, dst = [], []
            for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
                a = idx[max(0, -dx):nx - max(0, dx), max(0, -dy):ny - max(0, dy)]
                b = idx[max(0, dx):nx - max(0, -dx) or None, max(0, dy):ny - max(0, -dy) or None]
                src.append(a.ravel())
                dst.append(b.ravel())
            src, dst = np.concatenate(src), np.concatenate(dst)
            length = np.linalg.norm(nodes[src] - nodes[dst], axis=1)
            self._lattice = (key, nodes, src, dst, length, (nx, ny))
        return self._lattice

    def _fallback(self, view: RobotView) -> np.ndarray:
        cfg = view.config
        e = view.belief
        q = view.position
        _, nodes, src, dst, length, (nx, ny) = self._lattice_for(cfg)
        alpha = e.alpha(nodes)  # (N, m_H)
        log_s = np.log1p(-cfg.p_f) + np.log1p(-alpha * e.hazard_occupancy()).sum(axis=1)
        risk = -0.5 * (log_s[src] + log_s[dst])  # nats of log-survival per step, edge average
        w = length * (1.0 + self.risk_weight * risk / cfg.step_size)
        n = len(nodes)
        graph = coo_matrix((np.concatenate([w, w]), (np.concatenate([src, dst]),
                            np.concatenate([dst, src]))), shape=(n, n)).tocsr()
        start = int(np.argmin(np.linalg.norm(nodes - q, axis=1)))
        cost, pred = dijkstra(graph, indices=start, return_predecessors=True)
        centers = e.target_centers
        h = _binary_entropy(e.target_occupancy())
        if h.max() >= self.resolved_entropy:
            goal_nodes = np.argmin(np.linalg.norm(centers[:, None] - nodes[None], axis=-1), axis=1)
            best = int(np.argmax(h / (cost[goal_nodes] + cfg.sensor_radius)))
            node, target = int(goal_nodes[best]), centers[best]
        else:  # coverage: the least observed place, not too far
            seen = np.array([m_.position for m_ in e.log], dtype=np.float64).reshape(-1, 2)
            exposure = cfg.sensor_model(nodes, seen).sum(axis=1) if len(seen) else np.zeros(n)
            node = int(np.argmin(exposure + self.distance_weight * cost))
            target = nodes[node]
        path = [node]
        while path[-1] != start and pred[path[-1]] >= 0:
            path.append(int(pred[path[-1]]))
        path.reverse()  # start ... goal
        way = next((nodes[p] for p in path[1:] if np.linalg.norm(nodes[p] - q) >= 1.0), target)
        d = way - q
        norm = np.linalg.norm(d)
        return d / norm if norm > 1e-9 else np.zeros(2)

    def act(self, views, observations) -> dict[str, np.ndarray]:
        views = views_for(views, observations)
        out = {}
        for agent in observations:
            view = views[agent]
            g, mi_here = self.gradient(view)
            norm = float(np.linalg.norm(g))
            exploring = self.last_mode.get(agent) == "explore"
            tol = self.mi_tol * (self.resume_factor if exploring else 1.0)
            if norm < self.grad_tol or mi_here < tol:
                a = self._fallback(view)
                self.last_mode[agent] = "explore"
            else:
                a = direction(g, view.config.epsilon)  # eq. 23: the env moves k * a
                self.last_mode[agent] = "gradient"
            out[agent] = a.astype(np.float32)
        return out
