"""The env surface: the PettingZoo ``ParallelEnv`` (``parallel``), the Gymnasium envs
(``gym_env``), the observation layout (``observation``), per-robot read-only views (``views``)
and figures (``rendering``).

May import: ``core``, ``beliefs``, ``scenarios`` and itself; never ``vector``, ``agents`` or
``baselines``.
"""

from __future__ import annotations

_PARALLEL = ("HazardSearchParallelEnv",)


def __getattr__(name: str):
    # ``from hazard_search_env.env import HazardSearchParallelEnv`` (the module this package
    # replaced) keeps working, without importing the env at package import.
    if name in _PARALLEL:
        from hazard_search_env.env import parallel

        return getattr(parallel, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
