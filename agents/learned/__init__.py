"""The decentralized deep-set policy learned by imitation of the reference, in four modules:

- :mod:`.features`: a robot's inputs from its own view and observation (no torch);
- :mod:`.net`: the network (torch) and its numpy forward pass;
- :mod:`.policy`: :class:`LearnedPolicy`, its model directory (data only, checked on load);
- :mod:`.rl`: PPO fine-tuning adapters (stable-baselines3), imported only by who fine-tunes.

May import ``hazard_search_env`` and ``agents.base`` / ``agents.vec_env``, never ``baselines``.
The flat modules of 0.1 (``agents.learned_features``, ``agents.learned_net``,
``agents.learned_rl``) are aliases of these with a ``DeprecationWarning``.
"""

from .policy import (
    CONFIG_FILE,
    META_FILE,
    NET_FILE,
    NORM_FILE,
    WEIGHTS_FILE,
    LearnedPolicy,
    batch_arrays,
    batch_inputs,
    unit_actions,
)

__all__ = ["LearnedPolicy", "batch_arrays", "batch_inputs", "unit_actions", "CONFIG_FILE",
           "NET_FILE", "WEIGHTS_FILE", "NORM_FILE", "META_FILE"]
