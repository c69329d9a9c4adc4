"""The gradient control law of eq. (23), in one place.

.. math::

    q_i(t + 1) = q_i(t) + k \\frac{\\nabla_{q_i} I}{\\lVert \\nabla_{q_i} I \\rVert + \\epsilon}

is split the way the environment applies it: the controller turns a gradient into an action
``a = g / (|g| + eps)`` (:func:`direction`, ``|a| < 1``), and the world moves every robot by
``k a / max(1, |a|)`` (:func:`displacement`), which is ``k a`` for such an action.
:func:`control_step` composes the two.

References
----------
P. Dames, M. Schwager, V. Kumar, D. Rus, "A Decentralized Control Policy for Adaptive Information
Gathering in Hazardous Environments", IEEE CDC 2012, eq. (23).
"""

from __future__ import annotations

import numpy as np

from hazard_search_env.core._validation import as_float_array, check_scalar

__all__ = ["direction", "displacement", "control_step"]


def direction(g: np.ndarray, eps: float) -> np.ndarray:
    """The action of eq. (23) for one gradient ``g (2,)``: ``g / (|g| + eps)``, shape ``(2,)``.

    Computed as ``norm = float(np.linalg.norm(g)); g / (norm + eps)``, the arithmetic of the
    reference controller, bit for bit.  Its length is below 1 for ``eps > 0`` and it is zero
    where ``g`` is.  No validation (a hot path): ``g`` is a float array and ``eps > 0``.
    """
    norm = float(np.linalg.norm(g))
    return g / (norm + eps)


def displacement(actions: np.ndarray, step_size: float) -> np.ndarray:
    """The move of each robot for actions ``(n, 2)``: ``step_size a / max(1, |a|)``, ``(n, 2)``.

    Actions longer than 1 are scaled to length 1, so no robot moves more than ``step_size``
    (``k`` of eq. 23).  Exactly the arithmetic of ``World.move`` (before clipping to the world):
    ``norm = max(1, |a|)`` row-wise, then ``step_size * a / norm``.
    """
    a = np.asarray(actions, dtype=np.float64)
    norm = np.maximum(1.0, np.linalg.norm(a, axis=1, keepdims=True))
    return step_size * a / norm


def control_step(q, gradient, *, k: float = 0.5, eps: float = 1e-6) -> np.ndarray:
    """The control law of eq. (23): ``q + k g / (|g| + eps)``, row-wise for ``(n, 2)`` arrays.

    ``k`` is the maximum step (m), ``eps`` avoids the singularity at critical points; the step is
    shorter than ``k`` and zero when ``g = 0``.  Computed as ``q + displacement(direction(g),
    k)``, the path a robot of the environment takes under the reference controller.
    """
    q = as_float_array("q", q, last=2)
    g = as_float_array("gradient", gradient, last=2)
    if q.shape != g.shape:
        raise ValueError(f"gradient must have the shape of q {q.shape}, got {g.shape}")
    k = check_scalar("k", k, low=0.0)
    eps = check_scalar("eps", eps, low=0.0, low_open=True)
    rows = g.reshape(-1, 2)
    actions = np.empty_like(rows)
    for i, row in enumerate(rows):
        actions[i] = direction(row, eps)
    return q + displacement(actions, k).reshape(q.shape)
