"""Sec. VI's approximations on the exact belief's array API (sets and their probabilities).

The rules live in :mod:`~hazard_search_env.beliefs.approximations`; this module feeds them the
terms of the exact engine (:class:`~hazard_search_env.beliefs.exact.mi.CliqueProblem`), for
callers that hold distributions as arrays (``baselines/compare_approximations.py``, the tests).
The graph functions of Alg. 2 are re-exported under their historical names.

References
----------
P. Dames, M. Schwager, V. Kumar, D. Rus, "A Decentralized Control Policy for Adaptive Information
Gathering in Hazardous Environments", IEEE CDC 2012, Sec. IV-A, eqs. (16)-(20), Alg. 2, Sec. VI.
"""

from __future__ import annotations

import numpy as np

from hazard_search_env.beliefs.approximations import (
    APPROXIMATIONS,
    approximation_robots,
    check_approximation,
    check_robot,
    clique_of,
    cliques,
    combine,
    overlap_graph,
)
from hazard_search_env.beliefs.exact.mi import CliqueProblem, check_clique_inputs

__all__ = [
    "METHODS",
    "overlap_graph",
    "cliques",
    "clique_of",
    "method_robots",
    "approximate_gradient",
]

#: The approximations' names (historical alias of ``approximations.APPROXIMATIONS``).
METHODS = APPROXIMATIONS


def method_robots(method: str, i: int, footprints, adjacency=None) -> np.ndarray:
    """:func:`~hazard_search_env.beliefs.approximations.approximation_robots` (its historical
    name)."""
    return approximation_robots(method, i, footprints, adjacency)


def approximate_gradient(
    approximation: str,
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
    """Robot ``i``'s mutual-information gradient ``(2,)`` under one approximation of Sec. VI
    (see :mod:`~hazard_search_env.beliefs.approximations` for the rules).

    Parameters
    ----------
    approximation : {"full", "sn", "pw", "fi", "ff"}
    i : int
        The robot (row of ``mu``) whose gradient is wanted.
    target_sets, target_probs, hazard_sets, hazard_probs, mu, alpha, dmu, dalpha
        As in :func:`~hazard_search_env.beliefs.exact.mi.mutual_information_and_gradient`, for
        all ``n`` robots.
    footprints : array_like of bool, shape (n, m), optional
        Footprint masks for the graph; default ``mu > 0``.
    adjacency : array_like of bool, shape (n, n), optional
        Communication adjacency; default unlimited range.
    p_fp, p_f : float
        As in :func:`~hazard_search_env.beliefs.exact.mi.mutual_information`.
    """
    approximation = check_approximation(approximation)
    args = check_clique_inputs(target_sets, target_probs, hazard_sets, hazard_probs, mu, alpha,
                               dmu, dalpha, p_fp, p_f)
    n = args[4].shape[0]
    i = check_robot(i, n)
    if footprints is None:
        footprints = args[4] > 0.0
    robots = approximation_robots(approximation, i, footprints, adjacency)
    terms = CliqueProblem(args, robots)
    return combine(approximation, robots, int(np.flatnonzero(robots == i)[0]), terms)
