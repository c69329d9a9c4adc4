"""The paper's controller as the reference policy: follow the analytic MI gradient (eq. 23).

Robot ``i`` computes its own control from its read-only view (``env.view(agent)``): its own
belief, its own position and the positions of the robots it currently knows of (within
``R_c``).  The control is the gradient of ``I[V_C, Z_C]`` with respect to ``q_i`` under the
selected approximation (the config's ``approximation`` unless a method is given: ``"ff"`` by
default, Alg. 2, or ``"full"``, ``"sn"``, ``"pw"``, ``"fi"``), asked of the belief
(:meth:`~hazard_search_env.beliefs.protocol.Belief.information_gradient`), which uses the same
information code as the env's reward.  The action ``g / (|g| + eps)`` makes the env
move the robot by ``k g / (|g| + eps)``, exactly eq. 23.  Hazard avoidance comes only from the
model: a failed sensor gives no information, so the gradient points away from likely hazards.

Clique cap (a deviation from Alg. 2).  Before asking the belief for the gradient, a robot keeps
itself and its ``max_clique_robots - 1`` nearest known robots (nearest first, ties by index) and
drops the others.  Alg. 2 takes every robot of the footprint-overlap component (FF) or every
known robot (Full); their MI costs ``2^n`` reading patterns, so a team of 32 or 64 robots
clustered within ``R_c`` would ask for an intractable clique (the MI code refuses more than 20
robots).  The dropped robots are the farthest, whose footprints overlap the robot's least (not
at all beyond twice the sensor radius, where they enter an FF clique only through a chain of
others).  The default cap of 8 exceeds the paper's team of 4,
so there the control is exactly Alg. 2; ``max_clique_robots=None`` disables the cap.

Critical points.  The paper is silent on what a robot does where the gradient vanishes (at the
start far from any unresolved region, or once its local region is resolved).  Here, when
``|g| < grad_tol`` or the information available at the robot's position ``I[X; z_i]`` is below
``mi_tol`` (a local maximum not worth staying at), the robot heads for the most uncertain place
it knows of along the safest path its own belief allows:

1. a risk map on a lattice of ``planner_spacing`` (1 m; coarser in large worlds, see below): the
   probability of surviving one step at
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

Cost at scale.  The lattice spacing is ``max(planner_spacing, max(W, H) / planner_max_side)``
(1 m in the paper's 20 m world, 1.5625 m in a 100 m one).  ``alpha`` of the lattice nodes
depends only on the hazard cells and the failure model, not on the occupancies, so it is asked
of the belief once per lattice and cells: in one call, as a dense ``(N, m_H)`` table, while that
has at most ``2^16`` entries; otherwise tile by tile (so that each call evaluates only the cells
near its tile) and kept sparse, since the failure model is zero beyond ``hazard_radius``.  The
weighted graph is remembered per hazard occupancy (a bounded cache that robots and steps with
equal occupancies share; its structure is built once per lattice), the goal nodes per target
cells, and the coverage exposure is summed in blocks of the log that are remembered per robot.
Only Dijkstra (under 1 ms on a 64 x 64 lattice) and the goal choice run at every call.  In the
paper scenario every number is the one the uncached planner computes, bit for bit; with the
sparse table, or a log of more than ``2^20 / N`` entries, the risk map and the exposure are
equal to it up to rounding.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra

from hazard_search_env.beliefs.approximations import (
    cap_nearest,
    check_approximation,
    renamed_method,
)
from hazard_search_env.core.comms import disk_adjacency
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.core.control import direction
from hazard_search_env.core.numerics import binary_entropy
from hazard_search_env.env.views import RobotView

from .base import views_for

__all__ = ["MIGradientPolicy"]


#: Largest lattice-by-hazard-cells table kept dense (as the planner always did); above, only its
#: nonzero entries (the failure model is truncated at ``hazard_radius``).
_DENSE_ALPHA = 2**16
#: Entries of the node-by-log sensor table summed at once by the coverage branch.
_EXPOSURE_BLOCK = 2**20
#: Weighted graphs remembered (one per distinct hazard occupancy).
_GRAPHS = 16


def _digest(a: np.ndarray) -> bytes:
    return hashlib.blake2b(a.tobytes(), digest_size=16).digest()


def _remember(cache: dict, key, value, size: int) -> None:
    """``cache[key] = value``, dropping the oldest entries beyond ``size``."""
    cache.pop(key, None)
    cache[key] = value
    while len(cache) > size:
        del cache[next(iter(cache))]


@dataclass(frozen=True, eq=False)
class _Lattice:
    """The planner's 8-connected lattice over the world and its graph structure."""

    key: tuple
    nodes: np.ndarray  # (N, 2), node (ix, iy) at row ix * ny + iy
    shape: tuple[int, int]
    src: np.ndarray  # (E,) undirected edges src -- dst
    dst: np.ndarray
    length: np.ndarray  # (E,)
    indices: np.ndarray  # CSR structure of the directed edges (src -> dst, then dst -> src)
    indptr: np.ndarray
    perm: np.ndarray  # CSR entry -> directed edge

    @classmethod
    def build(cls, key: tuple, width: float, height: float, spacing: float) -> _Lattice:
        nx = max(2, int(round(width / spacing)))
        ny = max(2, int(round(height / spacing)))
        xs = (np.arange(nx) + 0.5) * width / nx
        ys = (np.arange(ny) + 0.5) * height / ny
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
        n = len(nodes)
        ids = np.arange(1, 2 * len(src) + 1, dtype=np.float64)  # edge ids (no zero entries)
        template = coo_matrix((ids, (np.concatenate([src, dst]), np.concatenate([dst, src]))),
                              shape=(n, n)).tocsr()
        return cls(key, nodes, (nx, ny), src, dst, length, template.indices, template.indptr,
                   template.data.astype(np.intp) - 1)

    def graph(self, w: np.ndarray) -> csr_matrix:
        """The symmetric weighted graph of edge weights ``w (E,)``: the matrix that
        ``coo_matrix(...).tocsr()`` builds from both directions, without rebuilding it."""
        n = len(self.nodes)
        return csr_matrix((np.concatenate([w, w])[self.perm], self.indices, self.indptr),
                          shape=(n, n))

    def tiles(self, side: int = 16):
        """Node indices of square tiles of ``side x side`` nodes (spatially compact)."""
        nx, ny = self.shape
        idx = np.arange(nx * ny).reshape(nx, ny)
        for i in range(0, nx, side):
            for j in range(0, ny, side):
                yield idx[i:i + side, j:j + side].ravel()


class MIGradientPolicy:
    """Eq. 23 with a selectable MI approximation (``ff``, ``full``, ``sn``, ``pw``, ``fi``).

    Parameters
    ----------
    approximation : str, optional
        The approximation of Sec. VI used for each robot's gradient; default: the env config's
        ``approximation`` (``"ff"`` unless changed).  ``method=`` is its deprecated name.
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
    planner_max_side : int
        At most about this many lattice nodes per side: the planner's spacing is
        ``max(planner_spacing, max(W, H) / planner_max_side)`` (1 m in the paper's 20 m world,
        1.5625 m in a 100 m one).
    planner_cache : bool
        Remember the planner's lattice, its ``alpha`` table, the weighted graphs (per hazard
        occupancy), the goal nodes and the sensor exposure between calls (default).  ``False``
        recomputes them at every call, with the same results.
    planner : bool
        Use the critical-point planner (default).  ``False`` is the paper's controller alone:
        eq. 23 everywhere, so a robot at a critical point stays there (spec
        ``mi_gradient[:METHOD]:noplanner``).
    exposure_block : int
        Lattice-node x log-entry products per block of the planner's sensor-exposure sum
        (default ``2**20``; see :meth:`_exposure`).  Smaller blocks give the same sums up to
        rounding.
    """

    def __init__(self, approximation: str | None = None, grad_tol: float = 1e-4,
                 mi_tol: float = 0.01,
                 resume_factor: float = 2.0, distance_weight: float = 0.02,
                 risk_weight: float = 20.0, resolved_entropy: float = 0.05,
                 planner_spacing: float = 1.0, max_clique_robots: int | None = 8,
                 planner_max_side: int = 64, planner_cache: bool = True,
                 planner: bool = True, exposure_block: int = _EXPOSURE_BLOCK, *,
                 method: str | None = None) -> None:
        method = renamed_method(approximation, method, "MIGradientPolicy")
        if method is not None:
            check_approximation(method)
        if (isinstance(exposure_block, (bool, np.bool_))
                or not isinstance(exposure_block, (int, np.integer)) or exposure_block < 1):
            raise ValueError(f"exposure_block must be an integer >= 1, got {exposure_block!r}")
        self.exposure_block = int(exposure_block)
        if max_clique_robots is not None and (
                isinstance(max_clique_robots, (bool, np.bool_))
                or not isinstance(max_clique_robots, (int, np.integer)) or max_clique_robots < 1):
            raise ValueError("max_clique_robots must be an integer >= 1 or None, "
                             f"got {max_clique_robots!r}")
        self.max_clique_robots = None if max_clique_robots is None else int(max_clique_robots)
        if not isinstance(planner, (bool, np.bool_)):
            raise ValueError(f"planner must be a bool, got {planner!r}")
        self.planner = bool(planner)
        self.approximation = method
        self.name = "mi_gradient" if method is None else f"mi_gradient:{method}"
        if not self.planner:
            self.name += ":noplanner"
        self.grad_tol = float(grad_tol)
        self.mi_tol = float(mi_tol)
        self.resume_factor = float(resume_factor)
        self.distance_weight = float(distance_weight)
        self.risk_weight = float(risk_weight)
        self.resolved_entropy = float(resolved_entropy)
        self.planner_spacing = float(planner_spacing)
        if not (math.isfinite(self.planner_spacing) and self.planner_spacing > 0):
            raise ValueError(f"planner_spacing must be a positive number, got {planner_spacing!r}")
        if (isinstance(planner_max_side, (bool, np.bool_))
                or not isinstance(planner_max_side, (int, np.integer)) or planner_max_side < 2):
            raise ValueError(f"planner_max_side must be an integer >= 2, got {planner_max_side!r}")
        self.planner_max_side = int(planner_max_side)
        self.planner_cache = bool(planner_cache)
        self._lattices: dict = {}
        self._alphas: dict = {}
        self._graphs: dict = {}
        self._goals: dict = {}
        self._exposures: dict = {}
        self.last_mode: dict[str, str] = {}

    def reset(self, seed: int | None = None) -> None:  # deterministic policy
        self.last_mode = {}
        self._exposures = {}  # the logs start again (the other caches stay valid)

    @property
    def method(self) -> str | None:
        """The older name of :attr:`approximation` (read-only)."""
        return self.approximation

    def method_for(self, config: HazardSearchConfig) -> str:
        """The approximation used: the one given, else ``config.approximation``."""
        return config.approximation if self.approximation is None else self.approximation

    def clique_positions(self, view: RobotView) -> np.ndarray:
        """The robots given to the belief, ``(n, 2)``: row 0 the robot, then (at most
        ``max_clique_robots - 1``) its nearest known robots, nearest first, ties by index.

        With no more known robots than the cap, :attr:`RobotView.team_positions` unchanged
        (the robot, then the others by index).
        """
        q = view.team_positions  # the robot, then the robots it knows of, by index
        keep = cap_nearest(q, np.arange(len(q)), 0, self.max_clique_robots)
        return q if len(keep) == len(q) else q[keep]

    def gradient(self, view: RobotView) -> tuple[np.ndarray, float]:
        """The robot's MI gradient ``(2,)`` and the information ``I[X; z_i]`` at its position,
        for the clique of :meth:`clique_positions`."""
        q = self.clique_positions(view)
        adj = disk_adjacency(q, view.config.comm_radius)
        return view.belief.information_gradient(q, self.method_for(view.config), adjacency=adj)

    # ---- the critical-point planner ----------------------------------------------------------
    def planner_spacing_for(self, cfg: HazardSearchConfig) -> float:
        """The planner's lattice spacing in a world of ``cfg``: ``planner_spacing``, coarsened to
        ``max(W, H) / planner_max_side`` in large worlds."""
        return max(self.planner_spacing, max(cfg.width, cfg.height) / self.planner_max_side)

    def _lattice_for(self, cfg: HazardSearchConfig) -> _Lattice:
        spacing = self.planner_spacing_for(cfg)
        key = (cfg.width, cfg.height, spacing)
        lat = self._lattices.get(key)
        if lat is None:
            lat = _Lattice.build(key, cfg.width, cfg.height, spacing)
            _remember(self._lattices, key, lat, 4)
        return lat

    def _alpha_table(self, lat: _Lattice, e, cfg: HazardSearchConfig):
        """``alpha`` of the lattice nodes on the belief's hazard cells (eq. 7), dense
        ``(N, m_H)`` when small, else sparse ``(rows, cols, values)``; remembered per lattice,
        hazard cells and failure model (alpha does not depend on the occupancies)."""
        bounds = np.ascontiguousarray(e.hazard_bounds, dtype=np.float64)
        key = (lat.key, _digest(bounds), len(bounds), cfg.failure_model, cfg.sample_spacing)
        hit = self._alphas.get(key) if self.planner_cache else None
        if hit is not None:
            return key, hit
        n = len(lat.nodes)
        if n * len(bounds) <= _DENSE_ALPHA:
            table = e.alpha(lat.nodes)  # (N, m_H), as the planner always computed it
        else:  # tile by tile, so that each call evaluates only the cells near its tile
            rows, cols, vals = [], [], []
            for tile in lat.tiles():
                a = e.alpha(lat.nodes[tile])
                r, c = np.nonzero(a)
                rows.append(tile[r])
                cols.append(c)
                vals.append(a[r, c])
            rows, cols, vals = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
            order = np.lexsort((cols, rows))
            table = (rows[order], cols[order], vals[order])
        if self.planner_cache:
            _remember(self._alphas, key, table, 4)
        return key, table

    def _graph(self, lat: _Lattice, e, cfg: HazardSearchConfig) -> csr_matrix:
        """The lattice graph weighted by length and risk under the belief's hazard occupancy
        (see the module notes), remembered per (alpha table, occupancy, weights)."""
        occ = np.ascontiguousarray(e.hazard_occupancy(), dtype=np.float64)
        alpha_key, table = self._alpha_table(lat, e, cfg)
        key = (alpha_key, _digest(occ), cfg.p_f, cfg.step_size, self.risk_weight)
        graph = self._graphs.get(key) if self.planner_cache else None
        if graph is not None:
            return graph
        if isinstance(table, tuple):  # sparse: only the nonzero alpha terms
            rows, cols, vals = table
            log_s = np.log1p(-cfg.p_f) + np.bincount(rows, weights=np.log1p(-vals * occ[cols]),
                                                     minlength=len(lat.nodes))
        else:
            log_s = np.log1p(-cfg.p_f) + np.log1p(-table * occ).sum(axis=1)
        risk = -0.5 * (log_s[lat.src] + log_s[lat.dst])  # nats of log-survival per step
        w = lat.length * (1.0 + self.risk_weight * risk / cfg.step_size)
        graph = lat.graph(w)
        if self.planner_cache:
            _remember(self._graphs, key, graph, _GRAPHS)
        return graph

    def _goal_nodes(self, lat: _Lattice, centers: np.ndarray) -> np.ndarray:
        """The lattice node nearest to each target-cell centre (remembered per cells)."""
        centers = np.ascontiguousarray(centers, dtype=np.float64)
        key = (lat.key, _digest(centers), len(centers))
        hit = self._goals.get(key) if self.planner_cache else None
        if hit is None:
            hit = np.empty(len(centers), dtype=np.intp)
            for i in range(0, len(centers), 64):  # bounded (64, N, 2) temporaries
                c = centers[i:i + 64]
                hit[i:i + 64] = np.argmin(np.linalg.norm(c[:, None] - lat.nodes[None], axis=-1),
                                          axis=1)
            if self.planner_cache:
                _remember(self._goals, key, hit, 16)
        return hit

    def _exposure(self, agent: str, lat: _Lattice, e, cfg: HazardSearchConfig) -> np.ndarray:
        """``sum_t g_s(q_t, x)`` over the positions of the belief's log, for every node.

        Summed in blocks of ``B = exposure_block // N`` log entries, in log order: complete
        blocks are remembered per robot (the log only grows), the last partial block is
        summed afresh.  The result depends only on the log, not on when it was asked; while
        the log has at most ``B`` entries (the paper scenario) it is the one dense sum.
        """
        log = tuple(e.log)
        nodes = lat.nodes
        n, size = len(nodes), len(log)
        block = max(1, self.exposure_block // n)
        key = (lat.key, cfg.sensor_model)
        hit = self._exposures.get(agent) if self.planner_cache else None
        if hit is not None and (hit[0] != key or len(hit[1]) > size or log[:len(hit[1])] != hit[1]):
            hit = None
        done, total = (hit[1], hit[2]) if hit is not None else ((), np.zeros(n))
        full = (size // block) * block
        if len(done) < full:
            total = total.copy()
            for b in range(len(done), full, block):
                seen = np.array([m_.position for m_ in log[b:b + block]], dtype=np.float64)
                total += cfg.sensor_model(nodes, seen).sum(axis=1)
            done = log[:full]
            if self.planner_cache:
                _remember(self._exposures, agent, (key, done, total), 256)
        if size == full:
            return total
        seen = np.array([m_.position for m_ in log[full:]], dtype=np.float64).reshape(-1, 2)
        return total + cfg.sensor_model(nodes, seen).sum(axis=1)

    def _fallback(self, view: RobotView) -> np.ndarray:
        cfg = view.config
        e = view.belief
        q = view.position
        lat = self._lattice_for(cfg)
        nodes = lat.nodes
        graph = self._graph(lat, e, cfg)
        start = int(np.argmin(np.linalg.norm(nodes - q, axis=1)))
        cost, pred = dijkstra(graph, indices=start, return_predecessors=True)
        centers = e.target_centers
        h = binary_entropy(e.target_occupancy(), clip=1e-12)
        if h.max() >= self.resolved_entropy:
            goal_nodes = self._goal_nodes(lat, centers)
            best = int(np.argmax(h / (cost[goal_nodes] + cfg.sensor_radius)))
            node, target = int(goal_nodes[best]), centers[best]
        else:  # coverage: the least observed place, not too far
            exposure = self._exposure(view.agent, lat, e, cfg)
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
            if self.planner and (norm < self.grad_tol or mi_here < tol):
                a = self._fallback(view)
                self.last_mode[agent] = "explore"
            else:
                a = direction(g, view.config.epsilon)  # eq. 23: the env moves k * a
                self.last_mode[agent] = "gradient"
            out[agent] = a.astype(np.float32)
        return out
