"""The factored belief's :class:`~hazard_search_env.beliefs.approximations.CliqueTerms`: the
clique, own-reading and pair quantities of Sec. VI's approximations from the product-Bernoulli
formulas of :mod:`~hazard_search_env.beliefs.factored.information`."""

from __future__ import annotations

import numpy as np

from hazard_search_env.beliefs.factored import information as fmi


class FactoredTerms:
    """Terms of the robots ``robots`` (rows of the union-window arrays ``mu, alpha, dmu,
    dalpha``) under cell marginals ``p`` (targets) and ``r`` (hazards) on that window.

    The robot's own information ``I[X; z]`` (the second value of ``information_gradient``) is
    :attr:`here`: the value computed with the own gradient when that was asked for, else
    :func:`~.information.reading_information` alone.
    """

    def __init__(self, p, r, mu, alpha, dmu, dalpha, robots, *, p_fp: float, p_f: float,
                 tc_max_robots: int | None = None) -> None:
        self.p, self.r = p, r
        self.mu, self.alpha, self.dmu, self.dalpha = mu, alpha, dmu, dalpha
        self.robots = np.asarray(robots, dtype=np.intp)
        self.kw = {"p_fp": p_fp, "p_f": p_f}
        self.tc_kw = {} if tc_max_robots is None else {"tc_max_robots": tc_max_robots}
        self._here: dict[int, float] = {}

    def _rows(self, sel):
        return (self.mu[sel], self.alpha[sel], self.dmu[sel], self.dalpha[sel])

    def clique_gradient(self, k: int) -> np.ndarray:
        """``d/dq I[X; Z_R]`` (the robot's own term for a clique of one)."""
        if len(self.robots) == 1:
            return self.own_gradient(k)
        _, g = fmi.clique_information_and_gradient(self.p, self.r, *self._rows(self.robots),
                                                   **self.kw, **self.tc_kw)
        return g[k]

    def own_gradient(self, k: int) -> np.ndarray:
        """``d/dq I[X; z]`` of robot ``robots[k]`` alone."""
        j = int(self.robots[k])
        mu, al, dmu, dal = self._rows(slice(j, j + 1))
        here, g = fmi.reading_information_and_gradient(self.p[None], self.r[None], mu, al, dmu,
                                                       dal, **self.kw)
        self._here[j] = float(here[0])
        return g[0].copy()

    def pair_gradient(self, k: int, j: int) -> np.ndarray:
        """``d/dq_{R[k]} I[z_{R[k]}; z_{R[j]}]``."""
        sel = [int(self.robots[k]), int(self.robots[j])]
        _, g = fmi.pair_correlation_and_gradient(self.p, self.r, *self._rows(sel), **self.kw)
        return g[0]

    def here(self, j: int = 0) -> float:
        """``I[X; z_j]`` of robot row ``j``."""
        if j not in self._here:
            self._here[j] = float(fmi.reading_information(
                self.p[None], self.r[None], self.mu[j:j + 1], self.alpha[j:j + 1],
                **self.kw)[0])
        return self._here[j]
