"""Policies for hazard-search, each behind the interface of :mod:`agents.base`.

- :mod:`.registry`: policy specs (``mi_gradient:sn``, ``ppo:DIR``, ...) -> policies;
- :mod:`.mi_gradient` (the reference controller), :mod:`.heuristics` (random, lawnmower);
- :mod:`.ppo` (SB3 PPO), :mod:`.learned` (the imitation-learned deep set), :mod:`.rllib`;
- :mod:`.vec_env`, :mod:`.subproc`: SB3 vector envs over PettingZoo parallel envs.

May import ``hazard_search_env`` and third-party libraries, never ``baselines`` (the scripts
and the evaluation harness, which import this package).
"""

from . import _compat

_compat.install()
