"""Belief kinds: what a robot knows, behind one protocol (``protocol.Belief``).

``exact/`` is the paper's random-finite-set filters on the adaptive quadtree (the reference);
``factored/`` is the product-Bernoulli belief on regular grids that scales to large worlds.
Each kind registers one :class:`~hazard_search_env.core.kinds.BeliefKind` (how to build it, its
memo, its field limits and memory estimate); ``approximations`` holds the rules of Sec. VI
that both kinds' information gradients follow.

May import: ``core`` and itself; never ``env``, ``scenarios``, ``vector``, ``agents`` or
``baselines``.
"""
