"""Distributions over random finite sets of cell labels (Sec. II-A, III and V).

:class:`RFSDistribution` holds ``phi(X)`` over every set ``X`` of at most ``k`` of ``m`` cells,
stored in the canonical order of :func:`~hazard_search_env.sets.enumerate_sets`, with the Bayes
updates of eqs. (9)-(12), the projection onto a footprint (eq. 13, Theorem 1), the marginals of
eq. (14) and the changes of the cells of Sec. V (Alg. 3 and 4, splits and merges).

This module is also the historical home of the set enumeration (:mod:`~hazard_search_env.core.sets`)
and of the measurement likelihoods (:mod:`~hazard_search_env.core.likelihood`); their public names
are
re-exported here unchanged.

References
----------
P. Dames, M. Schwager, V. Kumar, D. Rus, "A Decentralized Control Policy for Adaptive Information
Gathering in Hazardous Environments", IEEE CDC 2012: eqs. (2), (3), (5), (6), (9)-(14), (24),
Theorem 1, Alg. 3 and Alg. 4.
"""

from __future__ import annotations

from math import comb

import numpy as np

from hazard_search_env.core._stamps import new_stamp
from hazard_search_env.core._validation import as_float_array, check_scalar
from hazard_search_env.core.likelihood import (
    detection_batch_likelihood,
    detection_likelihood,
    joint_detection_likelihood,
    joint_leak_likelihood,
    joint_survival_likelihood,
    survival_likelihood,
)
from hazard_search_env.core.sets import (
    as_count,
    as_sets,
    check_rows,
    enumerate_sets,
    get_enumeration,
    is_canonical,
    n_sets,
    project_entry,
    project_probs,
    remap_index,
    set_index,
    size_offsets,
)

__all__ = [
    "enumerate_sets",
    "n_sets",
    "set_index",
    "size_offsets",
    "detection_likelihood",
    "survival_likelihood",
    "joint_detection_likelihood",
    "joint_survival_likelihood",
    "split_weights",
    "is_canonical",
    "project_probs",
    "RFSDistribution",
]

#: Default share of a split parent's mass that the ``"conserving"`` rule gives to sets holding
#: two or more children.
DEFAULT_MULTI_SHARE = 0.05

# ---------------------------------------------------------------------------------------------
# Weights for appending child cells (Alg. 3 and the split rules)
# ---------------------------------------------------------------------------------------------


def split_weights(
    max_size: int, n_children: int, rule: str = "paper", multi_share: float = DEFAULT_MULTI_SHARE
) -> np.ndarray:
    """Weight ``W[s, a]`` given to each set ``V ∪ A`` (``|A| = a`` new children) from ``V``.

    ``V`` is a set of ``s`` old labels; ``A`` is a subset of the ``c = n_children`` appended
    labels.  For each ``s``, ``sum_a C(c, a) W[s, a] = 1`` over the allowed ``a``
    (``a <= min(c, max_size - s)``), so mass is conserved.  Shape ``(max_size + 1, c + 1)``.

    ``rule="paper"`` (Alg. 3 applied once per child, symmetrized): sequential Alg. 3 halves
    the mass of every set with room, so ``|A|`` is Binomial(c, 1/2) truncated at the capacity
    ``r = max_size - s`` (all the mass of the truncated tail lands on ``|A| = r``).  The result
    of one order is not symmetric in the children; averaging over all ``c!`` orders is, and
    spreads each size class uniformly:

    .. math::

        W[s, a] = 2^{-c} \\ (a < r), \\qquad
        W[s, r] = \\Bigl(1 - \\sum_{b < r} \\tbinom{c}{b} 2^{-c}\\Bigr) / \\tbinom{c}{r}
        \\ (r \\le c).

    With ``c = 1`` this is exactly Alg. 3.

    ``rule="conserving"`` (only for sets that held the split parent; see
    :meth:`RFSDistribution.split_cell`): ``W[s, 0] = 0``, ``W[s, 1] = (1 - multi_share) / c``
    and ``W[s, a >= 2] = multi_share / N2(s)``, where
    ``N2(s) = sum_{a=2}^{min(c, max_size - s)} C(c, a)`` is the number of allowed multi-child
    sets; if ``N2(s) = 0``, ``W[s, 1] = 1 / c``.  Here ``s = |V|`` counts the labels of the
    parent's set other than the parent, so ``s <= max_size - 1`` (row ``max_size`` is zero).
    """
    k = as_count("max_size", max_size)
    c = as_count("n_children", n_children)
    if c < 1:
        raise ValueError(f"n_children must be >= 1, got {n_children!r}")
    w = np.zeros((k + 1, c + 1), dtype=np.float64)
    if rule == "paper":
        for s in range(k + 1):
            r = k - s
            for a in range(min(r, c) + 1):
                if a < r:
                    w[s, a] = 0.5**c
                else:  # a == r <= c
                    below = sum(comb(c, b) for b in range(r)) * 0.5**c
                    w[s, a] = (1.0 - below) / comb(c, r)
    elif rule == "conserving":
        ms = check_scalar("multi_share", multi_share, low=0.0, high=1.0)
        for s in range(k):
            room = k - s
            n2 = sum(comb(c, a) for a in range(2, min(c, room) + 1))
            if n2 == 0:
                w[s, 1] = 1.0 / c
            else:
                w[s, 1] = (1.0 - ms) / c
                for a in range(2, min(c, room) + 1):
                    w[s, a] = ms / n2
    else:
        raise ValueError(f"rule must be 'paper' or 'conserving', got {rule!r}")
    return w


# ---------------------------------------------------------------------------------------------
# The distribution
# ---------------------------------------------------------------------------------------------


class RFSDistribution:
    """A distribution ``phi(X)`` over all sets of at most ``max_size`` of ``n_cells`` labels.

    Parameters
    ----------
    sets : array_like of int, shape (S, max_size)
        All ``S = sum_{j <= k} C(m, j)`` sets, each exactly once, in any row order (each row
        ascending labels, ``-1`` padding at the end).  They are stored in canonical order
        (:func:`enumerate_sets`), with ``probs`` permuted to match.
    probs : array_like, shape (S,)
        Finite, non-negative, summing to 1 within ``1e-9`` (then renormalized exactly).
    n_cells : int, optional
        Number of cells ``m``.  Inferred as ``max label + 1`` when omitted (which is exact when
        all sets are present and ``max_size >= 1``); required when ``max_size == 0``.

    Attributes
    ----------
    sets : numpy.ndarray
        ``(S, max_size)`` canonical, shared, read-only set array.
    probs : numpy.ndarray
        ``(S,)`` probabilities, normalized after every operation.
    n_cells, max_size : int
        ``m`` and ``k``.
    version : int
        Renewed by every in-place update (and fresh for a new distribution); a copy keeps it.
        Caches of anything derived from ``probs`` key on it.

    Notes
    -----
    :meth:`update`, :meth:`update_log` and :meth:`update_local` modify ``probs`` in place (the
    array itself).  Operations that change the cells (:meth:`add_cell`, :meth:`remove_cell`,
    :meth:`split_cell`, :meth:`merge_cells`, :meth:`project`) return a new distribution and
    leave this one unchanged.  Sets whose probability underflows to 0 after astronomically
    unlikely evidence stay at 0 (renormalization every update keeps the rest exact).
    """

    __slots__ = ("sets", "probs", "n_cells", "max_size", "_entry", "version")

    def __init__(self, sets, probs, n_cells: int | None = None):
        arr = as_sets("sets", sets)
        k = arr.shape[1]
        if n_cells is None:
            if arr.size == 0:
                raise ValueError("n_cells is required when the sets hold no labels (max_size 0)")
            m = int(arr.max()) + 1
        else:
            m = as_count("n_cells", n_cells)
        check_rows("sets", arr, m)
        entry = get_enumeration(m, k)
        size = entry.sets.shape[0]
        if arr.shape[0] != size:
            raise ValueError(
                f"sets must hold all {size} sets of at most {k} of {m} cells, got {arr.shape[0]}"
            )
        p = as_float_array("probs", probs, ndim=1)
        if p.shape[0] != size:
            raise ValueError(f"probs must have shape ({size},) to match sets, got {p.shape}")
        if np.any(p < 0):
            raise ValueError(f"probs must be non-negative, got minimum {p.min()}")
        total = p.sum()
        if abs(total - 1.0) > 1e-9:
            raise ValueError(f"probs must sum to 1 within 1e-9, got {total!r}")
        if arr is entry.sets:
            order = None
        else:
            idx = set_index(arr, m, k, check=False)
            if np.any(np.bincount(idx, minlength=size) != 1):
                raise ValueError("sets must contain every set exactly once (duplicates found)")
            order = None if np.array_equal(idx, np.arange(size)) else idx
        canon = np.empty(size, dtype=np.float64)
        if order is None:
            canon[:] = p
        else:
            canon[order] = p
        canon /= total
        self._entry = entry  # keeps the shared enumeration (and its fast paths) alive
        self.sets = entry.sets
        self.probs = canon
        self.version = new_stamp()
        self.n_cells = m
        self.max_size = k

    # -- construction -------------------------------------------------------------------------
    @classmethod
    def _from_canonical(cls, n_cells: int, max_size: int, probs: np.ndarray) -> RFSDistribution:
        """Wrap canonical-order ``probs`` without validation (internal)."""
        obj = cls.__new__(cls)
        obj._entry = get_enumeration(n_cells, max_size)
        obj.sets = obj._entry.sets
        obj.probs = probs
        obj.version = new_stamp()
        obj.n_cells = n_cells
        obj.max_size = max_size
        return obj

    @classmethod
    def uniform_prior(cls, n_cells: int, max_size: int, kind="cardinality") -> RFSDistribution:
        """A prior with no spatial preference.

        Parameters
        ----------
        n_cells, max_size : int
            ``m >= 0`` and ``k >= 0``.
        kind : {"cardinality", "sets"} or array_like of shape (max_size + 1,)
            ``"cardinality"`` (the default): uniform over the cardinality ``0..k``, then
            uniform over the sets of each cardinality.  ``"sets"``: uniform over all sets.  An
            array: non-negative weights of each cardinality (normalized), uniform within each.
            Cardinalities with no sets (``n > m``) get no mass; the others are renormalized.
        """
        m = as_count("n_cells", n_cells)
        k = as_count("max_size", max_size)
        entry = get_enumeration(m, k)
        counts = np.diff(entry.offsets).astype(np.float64)
        if isinstance(kind, str):
            if kind == "cardinality":
                weights = np.ones(k + 1)
            elif kind == "sets":
                weights = counts.copy()
            else:
                raise ValueError(f"kind must be 'cardinality', 'sets' or weights, got {kind!r}")
        else:
            weights = as_float_array("kind", kind, ndim=1)
            if weights.shape != (k + 1,):
                raise ValueError(f"kind weights must have shape ({k + 1},), got {weights.shape}")
            if np.any(weights < 0):
                raise ValueError("kind weights must be non-negative")
        weights = np.where(counts > 0, weights, 0.0)
        if weights.sum() <= 0:
            raise ValueError("kind weights must give positive mass to some available cardinality")
        weights = weights / weights.sum()
        per_set = np.divide(weights, counts, out=np.zeros_like(weights), where=counts > 0)
        probs = np.repeat(per_set, np.diff(entry.offsets))
        probs /= probs.sum()
        return cls._from_canonical(m, k, probs)

    def __reduce__(self):
        """Pickle ``probs`` only; unpickling re-attaches the shared canonical ``sets``, so a
        restored distribution takes the same (fast) code paths, bit for bit."""
        return (RFSDistribution._from_canonical, (self.n_cells, self.max_size, self.probs))

    def copy(self) -> RFSDistribution:
        """An exact, independent copy (``probs`` copied; the read-only ``sets`` are shared); it
        keeps the version, since it holds the same state."""
        new = RFSDistribution._from_canonical(self.n_cells, self.max_size, self.probs.copy())
        new.version = self.version
        return new

    def __repr__(self) -> str:
        return (
            f"RFSDistribution(n_cells={self.n_cells}, max_size={self.max_size}, "
            f"n_sets={self.probs.shape[0]}, E|X|={self.expected_cardinality():.4g})"
        )

    @property
    def n_sets(self) -> int:
        """Number of sets ``S``."""
        return int(self.probs.shape[0])

    # -- Bayes update (eqs. 9-12) -------------------------------------------------------------
    def update(self, likelihood) -> float:
        """Bayes update in place, eq. (9)/(10): ``phi <- L phi / sum(L phi)``.

        Parameters
        ----------
        likelihood : array_like, shape (S,)
            Finite, non-negative ``P(Z | X)`` for every set (canonical order), not all zero on
            the support of the prior.  Only ratios matter; very small scales are handled.

        Returns
        -------
        float
            The log-evidence ``log sum_X L(X) phi(X)``.

        Raises
        ------
        ValueError
            For a wrong shape, NaN/inf or negative entries, or a likelihood whose product with
            the prior is zero everywhere (the posterior would be 0/0); the distribution is then
            left unchanged.
        """
        self.version = new_stamp()  # in place: the state changes
        lik = np.asarray(likelihood, dtype=np.float64)
        if lik.shape != self.probs.shape:
            raise ValueError(f"likelihood must have shape {self.probs.shape}, got {lik.shape}")
        lo = lik.min()  # NaN propagates through min
        if np.isnan(lo):
            raise ValueError("likelihood must be finite (no NaN or inf)")
        if lo < 0:
            raise ValueError(f"likelihood must be non-negative (and finite), got minimum {lo}")
        tot = float(np.dot(self.probs, lik))
        if 1e-280 < tot < np.inf:
            self.probs *= lik
            self.probs *= 1.0 / tot
            return float(np.log(tot))
        hi = lik.max()
        if not np.isfinite(hi):
            raise ValueError("likelihood must be finite (no NaN or inf)")
        if hi <= 0:
            raise ValueError("likelihood is zero everywhere: the update is undefined")
        return self._apply_scaled(lik, hi)

    def update_log(self, log_likelihood) -> float:
        """Bayes update in place from a log-likelihood (``-inf`` allowed, meaning 0).

        Subtracting the maximum before exponentiating keeps any number of summed readings
        exact; this is the batch form of eq. (11).  Returns the log-evidence.  Raises
        ``ValueError`` for NaN, ``+inf``, a wrong shape, or an all ``-inf`` likelihood (or
        one that is ``-inf`` wherever the prior is positive).
        """
        self.version = new_stamp()  # in place: the state changes
        ll = np.asarray(log_likelihood, dtype=np.float64)
        if ll.shape != self.probs.shape:
            raise ValueError(f"log_likelihood must have shape {self.probs.shape}, got {ll.shape}")
        shift = ll.max()  # NaN propagates through max
        if np.isnan(shift) or shift == np.inf:
            raise ValueError("log_likelihood must not contain NaN or +inf")
        if shift == -np.inf:
            raise ValueError("log_likelihood is -inf everywhere: the update is undefined")
        lik = np.subtract(ll, shift)
        np.exp(lik, out=lik)
        tot = float(np.dot(self.probs, lik))
        if tot > 1e-280:
            self.probs *= lik
            self.probs *= 1.0 / tot
            return float(shift + np.log(tot))
        # the maximum sits where the prior is (nearly) zero: shift by the maximum on the support
        support = self.probs > 0
        shift = ll[support].max() if support.any() else -np.inf
        if not np.isfinite(shift):
            raise ValueError(
                "log_likelihood is -inf wherever the prior is positive: the update is undefined"
            )
        lik = np.exp(np.where(support, ll - shift, -np.inf))  # zero-prior sets stay at 0
        return float(shift + self._apply_scaled(lik, 1.0))

    def _apply_scaled(self, lik: np.ndarray, hi: float) -> float:
        """Multiply by ``lik / hi`` and normalize (``hi = max(lik) > 0``); return log-evidence."""
        scaled = lik / hi
        tot = float(np.dot(self.probs, scaled))
        if not tot > 0:
            raise ValueError(
                "likelihood is zero on every set with positive prior probability: "
                "the posterior would be 0/0"
            )
        self.probs *= scaled
        self.probs *= 1.0 / tot
        return float(np.log(hi) + np.log(tot))

    def update_detections(self, mu, z, p_fp: float, alive=None) -> float:
        """Bayes update in place with many robots' readings (eqs. 3, 5, 9).

        ``update(joint_detection_likelihood(sets, mu, z, p_fp, alive))`` for up to 16 robots,
        ``update_log(joint_detection_likelihood(..., log=True))`` for more (where the linear
        product could underflow).  Returns the log-evidence.
        """
        n = np.shape(mu)[0] if np.ndim(mu) == 2 else 0
        if n <= 16:
            return self.update(detection_batch_likelihood(self.sets, mu, z, p_fp, alive,
                                                          entry=self._entry))
        return self.update_log(detection_batch_likelihood(self.sets, mu, z, p_fp, alive, log=True,
                                          entry=self._entry))

    def update_survival(self, alpha, f, p_f: float) -> float:
        """Bayes update in place with many robots' failure statuses (eqs. 2, 4, 10)."""
        return self.update_log(joint_leak_likelihood(self.sets, alpha, f, p_f, log=True, check=True,
                                      names=("alpha", "f", "p_f"), entry=self._entry))

    def update_local(self, cells, likelihood) -> float:
        """Bayes update through the projection onto a footprint, Theorem 1 / eqs. (12)-(13).

        Parameters
        ----------
        cells : array_like of int
            The footprint ``F`` (distinct labels; the projection relabels ``cells[i]`` to ``i``).
        likelihood : array_like, shape (S_F,)
            ``P(z | V)`` for every set ``V`` of the projection, in the canonical order of
            ``enumerate_sets(len(cells), min(max_size, len(cells)))``.

        Returns
        -------
        float
            The log-evidence ``log sum_V P(z | V) phi(V)``.

        Notes
        -----
        Eq. (12): ``phi_t(X) = phi_t(V) / phi_{t-1}(V) * phi_{t-1}(X)`` with ``V = X ∩ F`` and
        ``phi_t(V) = P(z | V) phi_{t-1}(V) / sum_V' P(z | V') phi_{t-1}(V')``.  It is computed
        as ``phi_{t-1}(X) P(z | V(X)) / sum_V P(z | V) phi_{t-1}(V)`` (no ``0/0`` for empty
        ``V``), which equals the full update with the likelihood gathered to all sets.
        """
        self.version = new_stamp()  # in place: the state changes
        idx, f_m, f_k = self._projection(cells)
        lik = np.asarray(likelihood, dtype=np.float64)
        size = n_sets(f_m, f_k)
        if lik.shape != (size,):
            raise ValueError(f"likelihood must have shape ({size},), got {lik.shape}")
        if not np.all(np.isfinite(lik)):
            raise ValueError("likelihood must be finite (no NaN or inf)")
        if np.any(lik < 0):
            raise ValueError(f"likelihood must be non-negative, got minimum {lik.min()}")
        phi_v = np.bincount(idx, weights=self.probs, minlength=size)
        tot = float(np.dot(phi_v, lik))
        if not tot > 0:
            raise ValueError(
                "likelihood is zero on every projected set with positive probability: "
                "the posterior would be 0/0"
            )
        self.probs *= lik.take(idx)
        self.probs *= 1.0 / tot
        return float(np.log(tot))

    # -- projections (eq. 13) -----------------------------------------------------------------
    def _check_labels(self, name: str, labels, *, allow_empty: bool = True) -> np.ndarray:
        arr = np.asarray(labels)
        if arr.ndim != 1:
            raise ValueError(f"{name} must be a 1-D array of cell labels, got shape {arr.shape}")
        if arr.size and not np.issubdtype(arr.dtype, np.integer):
            raise ValueError(f"{name} must hold integer labels, got dtype {arr.dtype}")
        arr = arr.astype(np.intp, copy=False)
        if not allow_empty and arr.size == 0:
            raise ValueError(f"{name} must not be empty")
        if arr.size and (arr.min() < 0 or arr.max() >= self.n_cells):
            raise ValueError(
                f"{name} must lie in [0, {self.n_cells}), got values in [{arr.min()}, {arr.max()}]"
            )
        if np.unique(arr).size != arr.size:
            raise ValueError(f"{name} must be distinct labels")
        return arr

    def _projection(self, cells):
        arr = self._check_labels("cells", cells)
        return self._entry.projection(arr)

    def projection_index(self, cells) -> np.ndarray:
        """Row map ``X -> X ∩ F`` of the projection onto ``cells`` (eq. 13), shape ``(S,)``.

        ``out[r]`` is the row of ``sets[r] ∩ cells`` in ``enumerate_sets(len(cells),
        min(max_size, len(cells)))`` after relabelling ``cells[i] -> i`` (any order of distinct
        labels is accepted; pass them sorted to keep the relative order of labels).  The map
        depends only on ``(n_cells, max_size, cells)``; it is cached and **read-only**.
        """
        return self._projection(cells)[0]

    def project(self, cells) -> RFSDistribution:
        """The distribution of ``X ∩ F`` on the footprint ``F = cells``, eq. (13).

        ``phi(V) = sum_{X : X ∩ F = V} phi(X)``, over the labels ``cells[i] -> i`` with
        ``max_size = min(self.max_size, len(cells))``.  Returns a new distribution.
        """
        sets, probs = project_entry(self._entry, self.probs, self._check_labels("cells", cells))
        return RFSDistribution._from_canonical(len(cells), sets.shape[1], probs)

    # -- statistics (eq. 14) ------------------------------------------------------------------
    def occupancy(self) -> np.ndarray:
        """``phi(j in X) = sum_{X : j in X} phi(X)`` for every cell, eq. (14), shape ``(m,)``."""
        k = self.max_size
        if k == 0 or self.n_cells == 0:
            return np.zeros(self.n_cells)
        # a distribution's sets are the canonical enumeration of its (m, k)
        return self._entry.incidence @ self.probs

    def cardinality(self) -> np.ndarray:
        """``P(|X| = n)`` for ``n = 0..max_size``, shape ``(max_size + 1,)`` (Sec. III)."""
        off = self._entry.offsets
        return np.array([self.probs[off[s] : off[s + 1]].sum() for s in range(self.max_size + 1)])

    def expected_cardinality(self) -> float:
        """``E|X| = sum_n n P(|X| = n)`` (equivalently the sum of the occupancies)."""
        return float(np.dot(np.arange(self.max_size + 1), self.cardinality()))

    def entropy(self) -> float:
        """Shannon entropy ``-sum_X phi(X) log phi(X)`` in nats, with ``0 log 0 = 0``."""
        p = self.probs[self.probs > 0]
        return float(-np.dot(p, np.log(p)))

    def map_set(self) -> np.ndarray:
        """Labels of the most probable set (the first such row on ties), ascending."""
        row = self.sets[int(np.argmax(self.probs))]
        return row[row >= 0].copy()

    def marginal_map_set(self) -> np.ndarray:
        """Mahler's marginal multitarget (MaM) estimate: the most probable set of the most
        probable cardinality ``n* = argmax_n P(|X| = n)``, labels ascending.

        Unlike :meth:`map_set` it is not biased towards small sets when the mass of a
        cardinality is spread over neighbouring cells (one target near a corner shared by four
        leaves gives four sets of about 1/4 each, while the empty set is a single row).
        """
        off = self._entry.offsets
        n_star = int(np.argmax(self.cardinality()))
        block = self.probs[off[n_star] : off[n_star + 1]]
        row = self.sets[off[n_star] + int(np.argmax(block))]
        return row[row >= 0].copy()

    # -- changes of the cells (Sec. V, Alg. 3 and 4) ------------------------------------------
    @staticmethod
    def _append(base: RFSDistribution, n_children: int, weights: np.ndarray):
        """Sets ``V ∪ A`` over ``base.n_cells + c`` cells from ``base``, weighted by ``W[s, a]``."""
        m0, k, c = base.n_cells, base.max_size, n_children
        new_m = m0 + c
        entry = get_enumeration(new_m, k)
        new_sets = entry.sets
        is_child = new_sets >= m0
        a = np.count_nonzero(is_child, axis=1)
        s = entry.sizes - a
        v = np.where(is_child, -1, new_sets)  # children are the largest labels: already trailing
        vidx = set_index(v, m0, k, check=False)
        probs = base.probs.take(vidx) * weights[s, a]
        return RFSDistribution._from_canonical(new_m, k, probs)

    def add_cell(self) -> RFSDistribution:
        """Alg. 3: append a new cell with label ``n_cells``; returns a new distribution.

        Every set ``X`` with ``|X| < max_size`` gives half its mass to ``X`` and half to
        ``X ∪ {m}``; sets of size ``max_size`` keep their mass.
        """
        return self._append(self, 1, split_weights(self.max_size, 1, "paper"))

    def remove_cell(self, j: int) -> RFSDistribution:
        """Alg. 4: marginalize cell ``j`` out; returns a new distribution over ``m - 1`` cells.

        The mass of ``X ∪ {j}`` goes to ``X``; labels above ``j`` shift down by one.
        ``max_size`` is kept (even if it then exceeds the number of cells).
        """
        (jj,) = self._check_labels("j", [j], allow_empty=False)
        m, k = self.n_cells, self.max_size
        table = np.full(m + 1, -1, dtype=np.intp)
        keep = np.arange(m) != jj
        table[:m][keep] = np.arange(m - 1)
        idx = remap_index(self.sets, table, m - 1, k)
        probs = np.bincount(idx, weights=self.probs, minlength=n_sets(m - 1, k))
        return RFSDistribution._from_canonical(m - 1, k, probs)

    def split_cell(
        self,
        j: int,
        n_children: int = 4,
        rule: str = "paper",
        multi_share: float = DEFAULT_MULTI_SHARE,
    ) -> RFSDistribution:
        """Refine cell ``j`` into ``n_children`` cells (Sec. V, Fig. 3a); returns a new one.

        Labels: ``j`` is removed (labels above shift down by one) and the children are appended
        as the last ``n_children`` labels ``m - 1, ..., m - 2 + n_children``.

        Parameters
        ----------
        j : int
            The cell to split.
        n_children : int
            Number of children ``c >= 1`` (4 for a quadtree).
        rule : {"paper", "conserving"}
            ``"paper"``: Alg. 4 (marginalize ``j``) then Alg. 3 once per child, symmetrized:
            each set ``V`` of ``s`` labels after the removal spreads its mass over the sets
            ``V ∪ A`` (``A`` children, ``|A| <= max_size - s``) with weight ``W[s, |A|]`` of
            :func:`split_weights`, the exact average of sequential Alg. 3 over all orders of
            the children.  Like the paper, this resets the children towards uniform occupancy,
            all children getting the same occupancy.

            ``"conserving"``: sets not holding ``j`` keep their mass.  A set ``X = V ∪ {j}``
            gives ``(1 - multi_share) / c`` to each ``V ∪ {child}`` and ``multi_share`` in
            equal parts to the sets ``V ∪ A`` with ``2 <= |A| <= max_size - |V|`` (all to the
            single-child sets if there are none).  Thus ``P(some child in X)`` equals the
            parent's occupancy ``phi(j in X)`` before the split, and so do the joint
            probabilities with all other cells.
        multi_share : float
            In ``[0, 1]``; the ``"conserving"`` rule's share for multi-child sets.
        """
        (jj,) = self._check_labels("j", [j], allow_empty=False)
        c = as_count("n_children", n_children)
        if c < 1:
            raise ValueError(f"n_children must be >= 1, got {n_children!r}")
        m, k = self.n_cells, self.max_size
        if rule == "paper":
            base = self.remove_cell(jj)
            return self._append(base, c, split_weights(k, c, "paper"))
        if rule != "conserving":
            raise ValueError(f"rule must be 'paper' or 'conserving', got {rule!r}")
        w = split_weights(k, c, "conserving", multi_share)
        new_m = m - 1 + c
        entry = get_enumeration(new_m, k)
        new_sets = entry.sets
        # new label -> old label: l < j stays, j <= l < m-1 -> l+1, children -> j
        table = np.empty(new_m + 1, dtype=np.intp)
        table[:jj] = np.arange(jj)
        table[jj : m - 1] = np.arange(jj + 1, m)
        table[m - 1 : new_m] = jj
        table[new_m] = -1
        old_idx = remap_index(new_sets, table, m, k, dedup=True)
        a = np.count_nonzero(new_sets >= m - 1, axis=1)
        s = entry.sizes - a
        w_full = w.copy()
        w_full[:, 0] = 1.0
        probs = self.probs.take(old_idx) * w_full[s, a]
        return RFSDistribution._from_canonical(new_m, k, probs)

    def merge_cells(self, children_labels) -> RFSDistribution:
        """Merge sibling cells into their parent (Sec. V, Fig. 3b); returns a new distribution.

        Labels: the children are removed (the remaining labels keep their order, shifted down)
        and the parent is appended as the last label ``m - c``.  Mass is conserved: a set with
        one child maps to the same set with the parent in its place, a set with several children
        gives its mass to the set with the parent once (so ``phi(parent in X)`` is
        ``P(some child in X)``).  The same for both split rules.
        """
        ch = self._check_labels("children_labels", children_labels, allow_empty=False)
        m, k = self.n_cells, self.max_size
        c = ch.size
        new_m = m - c + 1
        is_child = np.zeros(m, dtype=bool)
        is_child[ch] = True
        table = np.full(m + 1, -1, dtype=np.intp)
        table[:m][~is_child] = np.arange(m - c)
        table[:m][is_child] = new_m - 1
        idx = remap_index(self.sets, table, new_m, k, dedup=True)
        probs = np.bincount(idx, weights=self.probs, minlength=n_sets(new_m, k))
        return RFSDistribution._from_canonical(new_m, k, probs)
