"""Belief kinds: what a robot knows, behind one protocol (``protocol.Belief``).

``exact/`` is the paper's random-finite-set filters on the adaptive quadtree (the reference);
``factored/`` is the product-Bernoulli belief on regular grids that scales to large worlds.
Each kind registers one :class:`~hazard_search_env.core.kinds.BeliefKind` (how to build it, its
memo, its field limits and memory estimate); ``approximations`` holds the rules of Sec. VI
that both kinds' information gradients follow.

May import: ``core`` and itself; never ``env``, ``scenarios``, ``vector``, ``agents`` or
``baselines``.
"""

from hazard_search_env.beliefs.exact import kind as _exact_kind  # noqa: F401  (registers)
from hazard_search_env.beliefs.factored import kind as _factored_kind  # noqa: F401  (registers)
