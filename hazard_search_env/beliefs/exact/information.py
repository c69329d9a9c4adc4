"""Mutual information of a clique's measurements and the targets, its gradient and use (Sec. IV).

A facade with the historical public names of the information side of the math core:

* :mod:`~hazard_search_env.beliefs.exact.mi`: the MI engine, ``I[V_C, Z_C]`` of a clique and its
analytic
  gradient (eqs. 6, 15-22), the measurements' total correlation and the single-robot MI;
* :mod:`~hazard_search_env.beliefs.exact.cliques`: the overlap graph and cliques of Alg. 2 and the
gradient
  approximations of Sec. VI;
* :mod:`~hazard_search_env.core.control`: the control law of eq. (23).

References
----------
P. Dames, M. Schwager, V. Kumar, D. Rus, "A Decentralized Control Policy for Adaptive Information
Gathering in Hazardous Environments", IEEE CDC 2012, eqs. (2)-(6), (15)-(23), Alg. 2, Sec. VI.
"""

from __future__ import annotations

from hazard_search_env.beliefs.exact.cliques import (
    METHODS,
    approximate_gradient,
    clique_of,
    cliques,
    method_robots,
    overlap_graph,
)
from hazard_search_env.beliefs.exact.mi import (
    distribution_reading_information,
    measurement_information,
    measurement_information_and_gradient,
    mutual_information,
    mutual_information_and_gradient,
    mutual_information_gradient,
    reading_information,
    single_robot_information,
)
from hazard_search_env.core.control import control_step

__all__ = [
    "METHODS",
    "mutual_information",
    "mutual_information_gradient",
    "mutual_information_and_gradient",
    "measurement_information",
    "measurement_information_and_gradient",
    "overlap_graph",
    "cliques",
    "clique_of",
    "method_robots",
    "approximate_gradient",
    "control_step",
    "single_robot_information",
    "reading_information",
    "distribution_reading_information",
]
