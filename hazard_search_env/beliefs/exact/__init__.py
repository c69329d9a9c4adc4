"""The exact belief (the paper's filters): RFS distributions over sets of quadtree cells
(eqs. 9-14, Alg. 3/4, Sec. V), their mutual information and its gradient (eqs. 15-22), Alg. 2's
cliques and the batch-invariant sums.

May import: ``core``, ``beliefs.protocol``, ``beliefs.approximations`` and itself.
"""
