"""Runnable scripts: the paper's trial, Table I / Fig. 5, evaluation and training, and the
evaluation harness (``common.run_episode``, which alone may see the ground truth).

May import ``hazard_search_env`` and ``agents`` (policies are built by ``agents.registry``);
nothing imports ``baselines`` but its own modules, the tests and the benchmarks.

Importing the package (which ``python -m baselines.NAME`` and the ``hazard-search`` command do
before anything else) asks numpy's BLAS for one thread unless the environment already says
otherwise: a dot product over many sets rounds differently on two threads, so the results in
the README, which are single-threaded, would differ in their last bits and then in the
trajectories.  Set ``OMP_NUM_THREADS`` / ``OPENBLAS_NUM_THREADS`` before starting to override.
"""

import os as _os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_name, "1")
