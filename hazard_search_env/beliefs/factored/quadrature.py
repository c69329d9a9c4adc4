"""The fixed quadrature rules of the factored belief's one-robot information (see
:mod:`~hazard_search_env.beliefs.factored.information` and ``docs/notes/factored-information.md``
for their error): an Abel-Plana rule for the sum over integer exponents, Gauss-Legendre panels
for its imaginary part, and a trapezoid rule on a vertical line of the Mellin-Barnes integral."""

from __future__ import annotations

import functools

import numpy as np

__all__ = ["AP_K", "AP_Y", "AP_YW", "INT_K", "MB_SIGMA", "ap_rule", "gl_panels", "mb_rule"]

AP_K = 8  # Abel-Plana start: sum_{k=2}^{K-1} directly
AP_H = 0.4
AP_TAU_END = 8.5  # enough for c <= 0.99 (c^t below e^-45 at the last node)
AP_T_CAP = 1e16  # beyond, int g <= E[a^T] / T <= 1e-16 whatever c


@functools.lru_cache(maxsize=16)
def ap_rule(c: float) -> tuple[np.ndarray, np.ndarray]:
    """Real nodes ``t`` and trapezoid weights ``dt/dtau h`` of ``int_K^inf g(t) dt`` after
    ``t = K + exp(tau - e^{-tau})``, ``tau`` from -3.5 in steps of 0.4 to 8.3, or further
    until ``c^t <= e^{-40}`` (``t ~ 40 / p_fp``) or ``t >= 1e16``: the integrand decays only
    like ``c^t / t^2``, so a small ``p_fp`` needs the longer range (``p_fp >= 0.01`` keeps the
    fixed one).  Without it the rule lost up to 1.5e-4 nats at ``p_fp = 1e-6``."""
    t_end = min(40.0 / max(-np.log(c), 1e-300), AP_T_CAP)
    tau = np.arange(-3.5, AP_TAU_END, AP_H)
    if AP_K + np.exp(tau[-1] - np.exp(-tau[-1])) < t_end:  # p_fp < 0.01: a longer range
        tau = np.arange(-3.5, max(AP_TAU_END, float(np.log(t_end)) + AP_H), AP_H)
    e = np.exp(tau - np.exp(-tau))
    return AP_K + e, AP_H * (1.0 + np.exp(-tau)) * e


def gl_panels(panels, n):
    x, w = np.polynomial.legendre.leggauss(n)
    ys, ws = [], []
    for a, b in panels:
        ys.append((a + b) / 2 + (b - a) / 2 * x)
        ws.append(w * (b - a) / 2)
    return np.concatenate(ys), np.concatenate(ws)


AP_Y, AP_YW = gl_panels([(0.0, 1.5), (1.5, 3.0), (3.0, 5.5)], 10)
AP_YW = AP_YW / np.expm1(2 * np.pi * AP_Y)

MB_SIGMA = 0.5


def mb_rule(l_max: float):
    """Trapezoid rule on ``Re s = -1 - sigma`` for ``lambda <= e^{l_max}``: nodes ``s``,
    weights (``h / pi`` times the Mellin transform, first node halved) and the alias period
    ``P = 2 pi / h``.  ``P >= max(8 pi, log lambda + 22)`` keeps the aliases' Taylor series
    (ratio ``lambda e^{-P} <= e^{-22}``) short; the cut ``|tau| <= 12 + sigma log(lambda) / pi``
    leaves ``|integrand| < 4e-17``."""
    P = max(8.0 * np.pi, l_max + 22.0)
    h = 2.0 * np.pi / P
    tmax = 12.0 + MB_SIGMA * max(l_max, 0.0) / np.pi
    tau = np.arange(0.0, tmax, h)
    s = -1.0 - MB_SIGMA + 1j * tau
    w = np.full(tau.shape, h / np.pi) * (np.pi / (s * (s + 1.0) * np.sin(np.pi * s)))
    w[0] *= 0.5
    return s, w, P


INT_K = np.arange(1, max(AP_K, 4) + 1, dtype=float)  # integer exponents 1..8
