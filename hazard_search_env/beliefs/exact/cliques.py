"""Cliques of the footprint-overlap graph (Alg. 2) and the MI-gradient approximations (Sec. VI).

Robots whose footprints share a cell and who can communicate form the edges of the overlap graph
of Sec. IV-A; its connected components are the cliques ``C_i`` of Alg. 2, and each clique's
mutual information ``I[V_C, Z_C]`` (eq. 18) is exact for its robots.  :func:`approximate_gradient`
evaluates robot ``i``'s gradient under the paper's method (``"ff"``) and under the alternatives
compared in Sec. VI (``"full"``, ``"sn"``, ``"pw"``, ``"fi"``), all through the engine of
:mod:`~hazard_search_env.beliefs.exact.mi`.

References
----------
P. Dames, M. Schwager, V. Kumar, D. Rus, "A Decentralized Control Policy for Adaptive Information
Gathering in Hazardous Environments", IEEE CDC 2012, Sec. IV-A, eqs. (16)-(20), Alg. 2, Sec. VI.
G. M. Hoffmann and C. J. Tomlin, "Mobile sensor network control using mutual information methods
and particle filters", IEEE Trans. Automatic Control 55(1), 2010 (the SN and PW approximations).
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from hazard_search_env.beliefs.exact.mi import _build, _check_inputs, _evaluate, _subproblem
from hazard_search_env.core._validation import as_float_array

__all__ = [
    "METHODS",
    "overlap_graph",
    "cliques",
    "clique_of",
    "method_robots",
    "approximate_gradient",
]

METHODS = ("full", "sn", "pw", "fi", "ff")
"""Names accepted by :func:`approximate_gradient` (Sec. VI)."""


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

    Edge ``i - j`` when ``F_i`` and ``F_j`` share a cell *and* ``adjacency[i, j]`` (the robots are
    within communication range ``R_c``).  Alg. 2 line 6 as printed joins every robot within
    ``R_c`` without the overlap test; we follow the text of Sec. IV-A.

    Parameters
    ----------
    footprints : array_like of bool, shape (n, m)
        ``footprints[i, j]`` is True when cell ``j`` is in ``F_i`` (e.g.
        ``models.footprint_mask(mu)``).  To couple robots through shared hazard cells as well,
        pass ``np.hstack([target_mask, hazard_mask])``.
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
    i = _check_robot(i, n)
    return next(c for c in comps if i in c)


def _check_robot(i, n: int) -> int:
    if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= int(i) < n:
        raise ValueError(f"robot index must be an integer in [0, {n - 1}], got {i!r}")
    return int(i)


def method_robots(method: str, i: int, footprints, adjacency=None) -> np.ndarray:
    """The robots whose measurements robot ``i`` uses under ``method`` (sorted, includes ``i``).

    ``"full"``: all robots; ``"sn"``: ``{i}``; ``"fi"``: ``i`` and its neighbours in
    :func:`overlap_graph`; ``"ff"``: ``i``'s connected component; ``"pw"``: ``i`` and every robot
    it can communicate with (each enters only through a pair ``{i, j}``).
    """
    fp, adj = _check_graph_inputs(footprints, adjacency)
    n = fp.shape[0]
    i = _check_robot(i, n)
    method = _check_method(method)
    if method == "full":
        return np.arange(n)
    if method == "sn":
        return np.array([i])
    if method == "pw":
        return np.flatnonzero(adj[i] | (np.arange(n) == i))
    if method == "fi":
        graph = overlap_graph(fp, adj)
        return np.flatnonzero(graph[i] | (np.arange(n) == i))
    return clique_of(i, fp, adj)


def _check_method(method) -> str:
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    return method


def approximate_gradient(
    method: str,
    i: int,
    target_sets,
    target_probs,
    hazard_sets,
    hazard_probs,
    mu,
    alpha,
    dmu,
    dalpha,
    *,
    footprints=None,
    adjacency=None,
    p_fp,
    p_f,
) -> np.ndarray:
    """Robot ``i``'s mutual-information gradient ``(2,)`` under one approximation (Sec. VI).

    With ``R(i)`` the robots of :func:`method_robots` and ``z_S`` the measurements of robots
    ``S``:

    - ``"full"``: ``d/dq_i I[X; Z]`` over all ``n`` robots (exact, eq. 16).
    - ``"sn"`` (single node, Hoffmann and Tomlin): ``d/dq_i I[X; z_i]``.
    - ``"pw"`` (pairwise, Hoffmann and Tomlin):
      ``d/dq_i [sum_j I[X; z_j] - sum_{j<l} I[z_j; z_l]]`` over the robots ``R(i)``; only the
      terms containing ``z_i`` depend on ``q_i``, so this is
      ``d/dq_i I[X; z_i] - sum_{l in R(i), l != i} d/dq_i I[z_i; z_l]``.  Hoffmann and Tomlin
      derive it assuming measurements independent given the target state (then it is exact for
      two robots); here failures caused by shared hazards (and the joint hazard belief) couple
      the measurements, so PW differs from Full even for two robots.
    - ``"fi"`` (footprint intersection): ``d/dq_i I[X; z_{N_i}]`` with ``N_i`` robot ``i`` and its
      neighbours in :func:`overlap_graph`.
    - ``"ff"`` (finite footprint, the paper's method, eqs. 18, 20): ``d/dq_i I[V_C; Z_C]`` for
      robot ``i``'s connected component ``C`` (Alg. 2).

    Parameters
    ----------
    method : {"full", "sn", "pw", "fi", "ff"}
    i : int
        The robot (row of ``mu``) whose gradient is wanted.
    target_sets, target_probs, hazard_sets, hazard_probs, mu, alpha, dmu, dalpha
        As in :func:`mutual_information_and_gradient`, for all ``n`` robots.
    footprints : array_like of bool, shape (n, m), optional
        Footprint masks for the graph; default ``mu > 0``.
    adjacency : array_like of bool, shape (n, n), optional
        Communication adjacency; default unlimited range.
    p_fp, p_f : float
        As in :func:`mutual_information`.
    """
    method = _check_method(method)
    args = _check_inputs(
        target_sets, target_probs, hazard_sets, hazard_probs, mu, alpha, dmu, dalpha, p_fp, p_f
    )
    mu_arr = args[4]
    n = mu_arr.shape[0]
    i = _check_robot(i, n)
    if footprints is None:
        footprints = mu_arr > 0.0
    robots = method_robots(method, i, footprints, adjacency)
    t_sets, t_probs, h_sets, h_probs, mu_a, al_a, dmu_a, dal_a, p_fp, p_f = args
    prob = _build(  # one projection onto the union footprint of the robots used
        t_sets, t_probs, h_sets, h_probs, mu_a[robots], al_a[robots], dmu_a[robots],
        dal_a[robots], p_fp, p_f,
    )
    local_i = int(np.flatnonzero(robots == i)[0])
    if method != "pw":
        return _evaluate(prob, "mi", want_grad=True)[1][local_i]
    grad = _evaluate(_subproblem(prob, [local_i]), "mi", want_grad=True)[1][0]
    for j in range(len(robots)):
        if j != local_i:
            pair = _subproblem(prob, [local_i, j])
            grad = grad - _evaluate(pair, "tc", want_grad=True)[1][0]
    return grad
