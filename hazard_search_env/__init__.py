"""hazard-search: multi-robot target localization in hazardous environments.

FISST (random-finite-set) Bayesian filters over an adaptive quadtree, the mutual-information
gradient controller with the finite-footprint approximation, and a PettingZoo environment, after
Dames, Schwager, Kumar and Rus, "A Decentralized Control Policy for Adaptive Information Gathering
in Hazardous Environments", IEEE CDC 2012.
"""

__version__ = "0.1.0"
