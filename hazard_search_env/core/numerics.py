"""Small numeric helpers shared by the beliefs, the policies and the features (one copy each)."""

from __future__ import annotations

import numpy as np

__all__ = ["binary_entropy", "clip_open_unit", "log_or_zero"]


def log_or_zero(p: np.ndarray) -> np.ndarray:
    """``log p`` where ``p > 0`` and 0 elsewhere (terms with ``p = 0`` carry no weight)."""
    out = np.zeros_like(p)
    np.log(p, out=out, where=p > 0.0)
    return out


def clip_open_unit(p: np.ndarray, eps: float) -> np.ndarray:
    """``p`` clipped into ``[eps, 1 - eps]``."""
    return np.minimum(np.maximum(p, eps), 1.0 - eps)


def binary_entropy(p, *, floor: float = 0.0, clip: float = 0.0) -> np.ndarray:
    """``h(p) = -p log p - (1 - p) log(1 - p)`` in nats, elementwise.

    The edge rule is a parameter because results depend on it bit for bit:

    - default: exact, with ``0 log 0 = 0`` (the exact belief's MI, eq. 15);
    - ``floor > 0``: the logarithms' arguments are floored at ``floor`` (the factored belief's
      per-cell entropies, ``floor = 1e-300``; differs from the default only below ``floor``);
    - ``clip > 0``: ``p`` is first clipped into ``[clip, 1 - clip]`` and ``log(1 - p)`` taken
      as ``log1p(-p)`` (the policies' and features' rule, whose derivative stays finite).
    """
    p = np.asarray(p, dtype=np.float64)
    if clip > 0.0:
        p = clip_open_unit(p, clip)
        return -(p * np.log(p) + (1.0 - p) * np.log1p(-p))
    if floor > 0.0:
        return -(p * np.log(np.clip(p, floor, 1.0)) + (1.0 - p) * np.log(np.clip(1.0 - p, floor,
                                                                                  1.0)))
    q = 1.0 - p
    a = p * log_or_zero(p)
    a += q * log_or_zero(q)
    return np.negative(a, out=a)
