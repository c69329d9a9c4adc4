"""The batched simulator: ``num_envs`` hazard-search episodes with factored beliefs
stepped together in torch (``make_vec``), the same model as the ``ParallelEnv`` under
``belief="factored"``; see ``docs/vector.md``.

Modules, one concept each: :mod:`.spec` (constants of a config), :mod:`.random` (keyed
draws), :mod:`.truth` (targets, hazards, sensing), :mod:`.rows` (eqs. 7-8 on windows),
:mod:`.update` (the batch update), :mod:`.comms` (Alg. 1), :mod:`.information` (the reward),
:mod:`.observe` (rasters), :mod:`.metrics` (episode-end OSPA), :mod:`.env` (the env),
:mod:`.bridge` (views for ``agents/``), :mod:`.torchrl_env` and :mod:`.sb3_env` (adapters).
"""

from hazard_search_env.vector.env import VecHazardSearchEnv, make_vec

__all__ = ["VecHazardSearchEnv", "make_vec"]
