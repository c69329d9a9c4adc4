"""Sec. VI's approximations of the MI gradient, once: the rules, the clique cap, the names.

Robots whose footprints share a cell and who can communicate form the edges of the overlap
graph of Sec. IV-A; its connected components are the cliques ``C_i`` of Alg. 2, and each
clique's mutual information ``I[V_C, Z_C]`` (eq. 18) is exact for its robots.  An
*approximation* picks the robots whose readings robot ``i`` accounts for
(:func:`approximation_robots`) and how their terms combine (:func:`combine`); a belief kind
supplies the terms (:class:`CliqueTerms`) from its own engine: the exact belief's set
enumeration (``beliefs/exact/mi.py``), the factored belief's product-Bernoulli formulas
(``beliefs/factored/information.py``).

- ``"full"``: ``d/dq_i I[X; Z]`` over all ``n`` robots (exact, eq. 16).
- ``"sn"`` (single node, Hoffmann and Tomlin): ``d/dq_i I[X; z_i]``.
- ``"pw"`` (pairwise, Hoffmann and Tomlin): ``d/dq_i [sum_j I[X; z_j] - sum_{j<l} I[z_j;
  z_l]]`` over ``i`` and the robots it can communicate with; only the terms containing ``z_i``
  depend on ``q_i``, so this is ``d/dq_i I[X; z_i] - sum_{l != i} d/dq_i I[z_i; z_l]``.
  Hoffmann and Tomlin derive it assuming measurements independent given the target state
  (then it is exact for two robots); here failures caused by shared hazards (and the joint
  hazard belief) couple the measurements, so PW differs from Full even for two robots.
- ``"fi"`` (footprint intersection): ``d/dq_i I[X; z_{N_i}]`` with ``N_i`` robot ``i`` and its
  neighbours in :func:`overlap_graph`.
- ``"ff"`` (finite footprint, the paper's method, eqs. 18, 20): ``d/dq_i I[V_C; Z_C]`` for
  robot ``i``'s connected component ``C`` (Alg. 2).

**The clique cap** (a deviation from Alg. 2, never binding with the paper's 4 robots): a clique
of more robots than a cap keeps robot ``i`` and its nearest members, nearest first, ties by
index (:func:`cap_nearest`).  The cap is one parameter, ``max_clique_robots``; its defaults
stay where results were measured with them: 8 known robots in the reference policy
(``agents/mi_gradient.py``, applied before the graph), 6 clique members in the factored belief
(whose ``H[Z]`` costs ``4^n``), none in the exact belief (whose engine refuses more than 20).

References
----------
P. Dames, M. Schwager, V. Kumar, D. Rus, "A Decentralized Control Policy for Adaptive
Information Gathering in Hazardous Environments", IEEE CDC 2012, Sec. IV-A, eqs. (16)-(20),
Alg. 2, Sec. VI.  G. M. Hoffmann and C. J. Tomlin, "Mobile sensor network control using mutual
information methods and particle filters", IEEE Trans. Automatic Control 55(1), 2010.
"""

from __future__ import annotations

import warnings
from typing import Protocol

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from hazard_search_env.core._validation import as_float_array
from hazard_search_env.core.config import APPROXIMATIONS

__all__ = ["APPROXIMATIONS", "CliqueTerms", "approximation_robots", "cap_nearest",
           "check_approximation", "clique_of", "cliques", "combine", "overlap_graph",
           "renamed_method"]

# The approximations of Sec. VI by name: the config's ``approximation`` field takes these.


def check_approximation(approximation) -> str:
    """``approximation`` if it is one of :data:`APPROXIMATIONS`, else a ``ValueError``."""
    if approximation not in APPROXIMATIONS:
        raise ValueError(f"approximation must be one of {APPROXIMATIONS}, got {approximation!r}")
    return approximation


def renamed_method(approximation, method, where: str):
    """The value of ``approximation`` from a call that may still say ``method=`` (deprecated)."""
    if method is None:
        return approximation
    warnings.warn(f"{where}: 'method' is deprecated, say 'approximation'", DeprecationWarning,
                  stacklevel=3)
    if approximation is not None:
        raise ValueError(f"{where}: give 'approximation' or 'method', not both")
    return method


# ---- Alg. 2: the overlap graph and its cliques -----------------------------------------------
def _check_graph_inputs(footprints, adjacency):
    fp = np.asarray(footprints)
    if fp.ndim != 2:
        raise ValueError(f"footprints must be a boolean (n, m) mask, got shape {fp.shape}")
    if fp.dtype != bool:
        fp = as_float_array("footprints", fp, ndim=2) != 0.0
    n = fp.shape[0]
    if adjacency is None:
        adj = np.ones((n, n), dtype=bool)
    else:
        adj = np.asarray(adjacency)
        if adj.shape != (n, n):
            raise ValueError(f"adjacency must have shape {(n, n)}, got {adj.shape}")
        if adj.dtype != bool:
            adj = as_float_array("adjacency", adj, ndim=2) != 0.0
        if not np.array_equal(adj, adj.T):
            raise ValueError("adjacency must be symmetric (the disk model is)")
    return fp, adj


def overlap_graph(footprints, adjacency=None) -> np.ndarray:
    """The footprint-overlap graph of Sec. IV-A as a boolean ``(n, n)`` matrix (no self loops).

    Edge ``i - j`` when ``F_i`` and ``F_j`` share a cell *and* ``adjacency[i, j]`` (the robots
    are within communication range ``R_c``).  Alg. 2 line 6 as printed joins every robot within
    ``R_c`` without the overlap test; we follow the text of Sec. IV-A.

    Parameters
    ----------
    footprints : array_like of bool, shape (n, m)
        ``footprints[i, j]`` is True when cell ``j`` is in ``F_i`` (e.g. ``mu > 0``).  To couple
        robots through shared hazard cells as well, pass ``np.hstack([target_mask,
        hazard_mask])``.
    adjacency : array_like of bool, shape (n, n), optional
        Symmetric communication adjacency; ``None`` means unlimited range.
    """
    fp, adj = _check_graph_inputs(footprints, adjacency)
    f = fp.astype(np.float64)
    graph = (f @ f.T) > 0.0
    graph &= adj
    np.fill_diagonal(graph, False)
    return graph


def cliques(footprints, adjacency=None) -> list[np.ndarray]:
    """Connected components of :func:`overlap_graph` (the cliques ``C_i`` of Alg. 2).

    Returns a list of sorted robot-index arrays, ordered by their smallest member.
    """
    graph = overlap_graph(footprints, adjacency)
    n = graph.shape[0]
    if n == 0:
        return []
    if n > 64:
        _, comp = connected_components(csr_matrix(graph), directed=False)
    else:  # transitive closure by repeated squaring: cheaper than scipy for small teams
        reach = graph | np.eye(n, dtype=bool)
        while True:
            r = reach.astype(np.float64)
            nxt = (r @ r) > 0.0
            if np.array_equal(nxt, reach):
                break
            reach = nxt
        comp = np.argmax(reach, axis=1)  # smallest member of each robot's component
    groups: dict[int, list[int]] = {}
    for i, c in enumerate(comp):
        groups.setdefault(int(c), []).append(i)
    return [np.array(g, dtype=np.intp) for g in sorted(groups.values(), key=min)]


def clique_of(i: int, footprints, adjacency=None) -> np.ndarray:
    """The clique (connected component, Alg. 2) containing robot ``i``, sorted."""
    comps = cliques(footprints, adjacency)
    n = sum(len(c) for c in comps)
    i = check_robot(i, n)
    return next(c for c in comps if i in c)


def check_robot(i, n: int) -> int:
    """``i`` as an int if it is a robot index in ``[0, n)``, else a ``ValueError``."""
    if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= int(i) < n:
        raise ValueError(f"robot index must be an integer in [0, {n - 1}], got {i!r}")
    return int(i)


# ---- the rules --------------------------------------------------------------------------------
def approximation_robots(approximation: str, i: int, footprints, adjacency=None) -> np.ndarray:
    """The robots whose readings robot ``i`` uses under ``approximation`` (sorted, includes
    ``i``).

    ``"full"``: all robots; ``"sn"``: ``{i}``; ``"fi"``: ``i`` and its neighbours in
    :func:`overlap_graph`; ``"ff"``: ``i``'s connected component; ``"pw"``: ``i`` and every
    robot it can communicate with (each enters only through a pair ``{i, j}``).
    """
    fp, adj = _check_graph_inputs(footprints, adjacency)
    n = fp.shape[0]
    i = check_robot(i, n)
    approximation = check_approximation(approximation)
    if approximation == "full":
        return np.arange(n)
    if approximation == "sn":
        return np.array([i])
    if approximation == "pw":
        return np.flatnonzero(adj[i] | (np.arange(n) == i))
    if approximation == "fi":
        graph = overlap_graph(fp, adj)
        return np.flatnonzero(graph[i] | (np.arange(n) == i))
    return clique_of(i, fp, adj)


def cap_nearest(q: np.ndarray, robots: np.ndarray, i: int, cap: int | None) -> np.ndarray:
    """The clique cap: ``robots`` (which holds ``i``) unchanged if at most ``cap`` (or ``cap``
    is None), else ``i`` and its ``cap - 1`` nearest by squared distance, in that order
    (nearest first, ties by index)."""
    robots = np.asarray(robots, dtype=np.intp)
    if cap is None or len(robots) <= cap:
        return robots
    d2 = ((q[robots] - q[i]) ** 2).sum(axis=1)
    d2[robots == i] = -1.0  # the robot itself first
    return robots[np.lexsort((robots, d2))[:cap]]


class CliqueTerms(Protocol):
    """The quantities of one set of robots ``R`` (sorted) that a belief supplies, for the
    gradient of robot ``R[k]`` (``k`` its position in ``R``)."""

    def clique_gradient(self, k: int) -> np.ndarray:
        """``d/dq_{R[k]} I[X; Z_R]`` ``(2,)`` (eqs. 16, 18, 20); for ``|R| = 1`` the robot's own
        term."""

    def own_gradient(self, k: int) -> np.ndarray:
        """``d/dq_{R[k]} I[X; z_{R[k]}]`` ``(2,)``."""

    def pair_gradient(self, k: int, j: int) -> np.ndarray:
        """``d/dq_{R[k]} I[z_{R[k]}; z_{R[j]}]`` ``(2,)``: the pair's total correlation."""


def combine(approximation: str, robots: np.ndarray, k: int, terms: CliqueTerms) -> np.ndarray:
    """Robot ``robots[k]``'s gradient ``(2,)`` under ``approximation`` from a belief's terms on
    the robots of :func:`approximation_robots` (after any :func:`cap_nearest`)."""
    if check_approximation(approximation) != "pw":
        return terms.clique_gradient(k)
    g = terms.own_gradient(k)
    for j in range(len(robots)):
        if j != k:
            g = g - terms.pair_gradient(k, j)
    return g
