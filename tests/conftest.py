"""Test-wide settings: one thread everywhere (two threads on two cores make runs erratic)."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

try:  # torch is an optional (train) dependency
    import torch

    torch.set_num_threads(1)
except ImportError:  # pragma: no cover
    pass
