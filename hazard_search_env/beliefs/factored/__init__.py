"""The factored belief: independent Bernoulli cells on regular grids, exact quiet updates,
batch-marginal event updates, and its mutual information (``information``) with the total
correlation of shared-hazard groups (``tc``) and its certificate (``tc_bound``).

May import: ``core``, ``beliefs.protocol``, ``beliefs.approximations`` and itself.
"""
