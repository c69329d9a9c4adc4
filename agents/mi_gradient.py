"""The paper's controller as the reference policy: follow the analytic MI gradient (eq. 23).

Robot ``i`` computes its own control from its own belief (``env.estimators[i]``), its own position
and the positions of the robots it currently knows of (within ``R_c``): the gradient of
``I[V_C, Z_C]`` with respect to ``q_i`` under the selected approximation (``"ff"`` by default,
Alg. 2, or ``"full"``, ``"sn"``, ``"pw"``, ``"fi"``), through the same information code the env's
reward uses (:mod:`hazard_search_env.information`).  The action ``g / (|g| + eps)`` makes the env
move the robot by ``k g / (|g| + eps)``, exactly eq. 23.  Hazard avoidance comes only from the
model: a failed sensor gives no information, so the gradient points away from likely hazards.

Critical points.  The paper is silent on what a robot does where the gradient vanishes (at the
start far from any unresolved region, or once its local region is resolved).  Here, when
``|g| < grad_tol`` or the information available at the robot's position ``I[X; z_i]`` is below
``mi_tol``, the robot heads for the most uncertain place it knows of: the target leaf maximizing
``h(phi_j) - distance_weight * |c_j - q_i|`` (``h`` the binary entropy of the leaf's occupancy,
``c_j`` its centre) among the leaves whose hazard-cell occupancy at the centre is below
``hazard_tol``; the gradient takes over again as soon as it is informative.
"""

from __future__ import annotations

import numpy as np

from hazard_search_env import information
from hazard_search_env.comms import disk_adjacency

from .base import unwrap

__all__ = ["MIGradientPolicy"]


def _binary_entropy(p: np.ndarray) -> np.ndarray:
    p = np.clip(p, 1e-12, 1 - 1e-12)
    return -(p * np.log(p) + (1 - p) * np.log1p(-p))


class MIGradientPolicy:
    """Eq. 23 with a selectable MI approximation (``"ff"``, ``"full"``, ``"sn"``, ``"pw"``, ``"fi"``).

    Parameters
    ----------
    method : str
        The approximation of Sec. VI used for each robot's gradient (default ``"ff"``).
    grad_tol : float
        Gradient norm (nats / m) below which the robot is at a critical point.
    mi_tol : float
        Information at the robot's position (nats) below which its neighbourhood is resolved.
    distance_weight : float
        Nats per metre traded against distance when choosing where to go from a critical point.
    hazard_tol : float
        Leaves whose centre lies in a hazard cell with occupancy above this are not chosen.
    """

    def __init__(self, method: str = "ff", grad_tol: float = 1e-4, mi_tol: float = 1e-3,
                 distance_weight: float = 0.02, hazard_tol: float = 0.2) -> None:
        if method not in information.METHODS:
            raise ValueError(f"method must be one of {information.METHODS}, got {method!r}")
        self.method = method
        self.name = f"mi_gradient:{method}"
        self.grad_tol = float(grad_tol)
        self.mi_tol = float(mi_tol)
        self.distance_weight = float(distance_weight)
        self.hazard_tol = float(hazard_tol)
        self.last_mode: dict[str, str] = {}
        self.clique_sizes: list[int] = []
        self.clique_cut: list[bool] = []

    def reset(self, seed: int | None = None) -> None:  # deterministic policy
        self.last_mode = {}
        self.clique_sizes = []
        self.clique_cut = []

    def gradient(self, env, i: int) -> tuple[np.ndarray, float]:
        """Robot ``i``'s MI gradient ``(2,)`` and the information ``I[X; z_i]`` at its position."""
        env = unwrap(env)
        cfg = env.config
        e = env.estimators[i]
        robots = np.concatenate([[i], env.known_robots(i)]).astype(np.intp)
        q = env.world.positions[robots]
        mu, dmu = e.mu_and_gradient(q)
        alpha, dalpha = e.alpha_and_gradient(q)
        adj = disk_adjacency(q, cfg.comm_radius)
        args = (e.targets.sets, e.targets.probs, e.hazards.sets, e.hazards.probs)
        g = information.approximate_gradient(
            self.method, 0, *args, mu, alpha, dmu, dalpha, adjacency=adj,
            p_fp=cfg.p_fp, p_f=cfg.p_f)
        mi_here = information.mutual_information(*args, mu[:1], alpha[:1], p_fp=cfg.p_fp,
                                                 p_f=cfg.p_f)
        if self.method == "ff":  # how often the comm range cuts a footprint-overlap clique
            fp = mu > 0
            clique = information.clique_of(0, fp, adj)
            uncut = information.clique_of(0, fp, np.ones_like(adj))
            self.clique_sizes.append(len(clique))
            self.clique_cut.append(len(uncut) > len(clique))
        return g, mi_here

    def _fallback(self, env, i: int) -> np.ndarray:
        e = env.estimators[i]
        q = env.world.positions[i]
        centers = e.tree.centers
        score = _binary_entropy(e.targets.occupancy())
        hz = e.hazards.occupancy()[e.hazard_grid.locate(centers)]
        dist = np.linalg.norm(centers - q, axis=1)
        score = score - self.distance_weight * dist
        score[hz > self.hazard_tol] = -np.inf
        j = int(np.argmax(score))
        d = centers[j] - q
        n = np.linalg.norm(d)
        return d / n if n > 1e-9 else np.zeros(2)

    def act(self, env, observations) -> dict[str, np.ndarray]:
        env = unwrap(env)
        eps = env.config.epsilon
        out = {}
        for agent in observations:
            i = env.agent_name_mapping[agent]
            g, mi_here = self.gradient(env, i)
            norm = float(np.linalg.norm(g))
            if norm < self.grad_tol or mi_here < self.mi_tol:
                a = self._fallback(env, i)
                self.last_mode[agent] = "explore"
            else:
                a = g / (norm + eps)  # eq. 23: the env moves k * a
                self.last_mode[agent] = "gradient"
            out[agent] = a.astype(np.float32)
        return out
