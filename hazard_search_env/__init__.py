"""hazard-search: multi-robot target localization in hazardous environments.

FISST (random-finite-set) Bayesian filters over an adaptive quadtree, the mutual-information
gradient controller with the finite-footprint approximation, and a PettingZoo environment, after
Dames, Schwager, Kumar and Rus, "A Decentralized Control Policy for Adaptive Information Gathering
in Hazardous Environments", IEEE CDC 2012.
"""

__version__ = "0.1.0"

import gymnasium as _gym

from hazard_search_env import _compat
from hazard_search_env import beliefs as _beliefs  # noqa: F401  (registers the belief kinds)
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.scenarios.presets import SCENARIOS

_compat.install()

__all__ = ["HazardSearchConfig", "SCENARIOS", "__version__"]

# Gymnasium 1.x has no entry-point plugins: register on import.
for _id, _entry in (
    ("HazardSearch-v0", "hazard_search_env.env.gym_env:HazardSearchGymEnv"),
    ("HazardSearchTeam-v0", "hazard_search_env.env.gym_env:HazardSearchTeamGymEnv"),
):
    if _id not in _gym.registry:
        _gym.register(id=_id, entry_point=_entry)
