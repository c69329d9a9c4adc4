"""Versioned module of the hazard-search environment (PettingZoo convention).

``parallel_env(**kwargs)`` builds the
:class:`~hazard_search_env.env.parallel.HazardSearchParallelEnv`
(``raw_env`` is that class); ``env(**kwargs)`` is its AEC version via ``parallel_to_aec`` (which
adds PettingZoo's order-enforcing wrapper).  Keyword arguments are config fields or ``config``
and ``render_mode``.
"""

from __future__ import annotations

from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import BaseWrapper, OrderEnforcingWrapper

from hazard_search_env.env.parallel import HazardSearchParallelEnv

__all__ = ["env", "parallel_env", "raw_env"]

raw_env = HazardSearchParallelEnv


def parallel_env(**kwargs) -> HazardSearchParallelEnv:
    """The Parallel API environment."""
    return HazardSearchParallelEnv(**kwargs)


class CheckedActions(BaseWrapper):
    """Refuses a bad action when it is given (``ValueError`` naming the agent), not when the
    last agent of the cycle acts and the parallel step runs."""

    def step(self, action) -> None:
        agent = self.agent_selection
        if not (self.terminations.get(agent) or self.truncations.get(agent)):
            self.env.unwrapped.check_action(agent, action)
        self.env.step(action)


def env(**kwargs):
    """The AEC API environment (``parallel_to_aec`` with order enforcement and each action
    checked when given)."""
    return OrderEnforcingWrapper(CheckedActions(parallel_to_aec_wrapper(
        HazardSearchParallelEnv(**kwargs))))
