"""The shared core: what every belief kind, the env and the batched simulator build on.

Holds the frozen config, the point models and cell averages (eqs. 7-8), the binary noisy-OR
likelihood (eqs. 2-6) and the finite-set enumeration it runs over (eq. 24), pixel grids and
regular grids, the ground truth (world), Alg. 1 (comms), eq. 23 (control), the metrics, the
size limits and the belief-kind registry.

May import: numpy, scipy and itself; never ``beliefs``, ``env``, ``scenarios``, ``vector``,
``agents`` or ``baselines``.
"""
