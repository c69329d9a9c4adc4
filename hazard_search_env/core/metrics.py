"""Multi-target estimation metrics: OSPA, GOSPA, cardinality error, entropy.

References
----------
D. Schuhmacher, B.-T. Vo, B.-N. Vo, "A Consistent Metric for Performance Evaluation of
Multi-Object Filters", IEEE Trans. Signal Processing 56(8), 2008 (OSPA).
A. S. Rahmathullah, A. F. Garcia-Fernandez, L. Svensson, "Generalized optimal sub-pattern
assignment metric", FUSION 2017 (GOSPA, with ``alpha = 2``).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from hazard_search_env.core._validation import as_float_array, check_scalar

__all__ = ["ospa", "gospa", "ospa_and_gospa", "cardinality_error", "entropy"]


def _points(name: str, x) -> np.ndarray:
    arr = np.asarray(x, dtype=np.float64)
    if arr.size == 0:
        return np.zeros((0, 2))
    return as_float_array(name, arr, ndim=2, last=2)


def _prepare(x, y, c, p) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Checked point sets, the smaller first, and checked ``c > 0``, ``p >= 1``."""
    c = check_scalar("c", c, low=0.0, low_open=True)
    p = check_scalar("p", p, low=1.0)
    x, y = _points("x", x), _points("y", y)
    return (y, x, c, p) if len(x) > len(y) else (x, y, c, p)


def _assignment(x: np.ndarray, y: np.ndarray, c: float, p: float) -> float:
    """``min_pi sum_i min(c, d(x_i, y_pi(i)))^p`` over injections of the smaller set."""
    d = np.linalg.norm(x[:, None, :] - y[None, :, :], axis=-1)
    cost = np.minimum(d, c) ** p
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].sum())


def ospa(x, y, c: float = 10.0, p: float = 1.0) -> float:
    """OSPA distance between point sets ``x (n, 2)`` and ``y (m, 2)`` (Schuhmacher et al. 2008).

    .. math::

        \\bar d_p^{(c)}(X, Y) = \\Big(\\frac{1}{m}\\big(\\min_{\\pi} \\sum_{i=1}^{n}
        d^{(c)}(x_i, y_{\\pi(i)})^p + c^p (m - n)\\big)\\Big)^{1/p}, \\quad n \\le m,

    with ``d^(c) = min(c, d)``; 0 when both sets are empty and ``c`` when exactly one is.
    """
    return ospa_and_gospa(x, y, c, p)[0]


def gospa(x, y, c: float = 10.0, p: float = 1.0) -> float:
    """GOSPA distance with ``alpha = 2`` (Rahmathullah et al. 2017), unnormalized.

    .. math::

        d_p^{(c, 2)}(X, Y) = \\Big(\\min_{\\pi} \\sum_i d^{(c)}(x_i, y_{\\pi(i)})^p
        + \\frac{c^p}{2} \\lvert m - n \\rvert\\Big)^{1/p},

    which equals localization error plus ``c^p / 2`` per missed or false target.
    """
    return ospa_and_gospa(x, y, c, p)[1]


def ospa_and_gospa(x, y, c: float = 10.0, p: float = 1.0) -> tuple[float, float]:
    """``(ospa(x, y, c, p), gospa(x, y, c, p))`` with one optimal assignment for both."""
    x, y, c, p = _prepare(x, y, c, p)
    n, m = len(x), len(y)
    if m == 0:
        return 0.0, 0.0
    best = _assignment(x, y, c, p) if n > 0 else 0.0
    o = c if n == 0 else float(((best + c**p * (m - n)) / m) ** (1.0 / p))
    g = float((best + 0.5 * c**p * (m - n)) ** (1.0 / p))
    return o, g


def cardinality_error(expected_count: float, true_count: int) -> float:
    """Absolute error of the expected number of targets, ``|E|X| - |X_true||``."""
    return float(abs(expected_count - true_count))


def entropy(probs) -> float:
    """Shannon entropy in nats of a discrete distribution (``0 log 0 = 0``)."""
    p = np.asarray(probs, dtype=np.float64)
    nz = p[p > 0]
    return float(-(nz * np.log(nz)).sum())
