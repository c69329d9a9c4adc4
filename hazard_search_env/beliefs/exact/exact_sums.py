"""Batch-invariant Bayes updates: the posterior as a function of the *set* of readings.

Pure math on arrays (numpy only, no environment state).  Floating-point addition is not
associative, so an exact RFS filter that multiplies its weights batch by batch (eqs. 9-11)
holds, after the same readings, posteriors that differ in their last bits depending on how
the readings were grouped into batches (measured: relative differences below ``2e-13``).
:class:`EpochPosterior` removes that dependence: within an *epoch* (a fixed set of cells,
from a prior ``phi_0``), every reading's log-likelihood is rounded once, on its own, to a
fixed-point integer with ``2^-40``-nat resolution, and the integers are summed exactly
(integer addition is associative), so

.. math::

    \\phi(X) = \\phi_0(X) \\exp\\Big(2^{-40} \\sum_i \\operatorname{rint}(2^{40}
    \\log P(o_i \\mid X))\\Big) \\Big/ \\text{normalizer}

depends only on ``phi_0`` and the set of readings, bit for bit: not on their order, not on
how they were batched (eq. 11 exactly, rather than up to rounding).  The price is a rounding of
at most ``2^-41`` nats per reading in the log-weights (relative ``1e-9`` after 4000 readings).

The integer sums are kept relative to their maximum over the live sets (subtracting a common
integer is exact and commutes with later additions, so this too is independent of the
batching); a set whose likelihood is zero (``log P = -inf``) or whose prior is zero is dead for
the rest of the epoch.  The sums are checked against ``int64`` overflow (a
:class:`OverflowError` names the number of nats, about ``4e6`` per set).
"""

from __future__ import annotations

import numpy as np

__all__ = ["SCALE_BITS", "EpochPosterior", "quantize_log_likelihood"]

#: Fixed-point resolution of a log-likelihood: ``2^-SCALE_BITS`` nats.
SCALE_BITS = 40
_SCALE = float(2**SCALE_BITS)
#: One reading's ``|log P|`` above this (nats) is refused (the log of a double is above -745).
MAX_READING_NATS = 2.0**10
_MAX_BATCH = 2**12 - 1  # readings per batch: |batch sum| < 2^12 * 2^50 = 2^62
_FLOOR = -(2**62)  # the kept sums stay in [_FLOOR, 0], so adding a batch never wraps


def quantize_log_likelihood(log_likelihood) -> tuple[np.ndarray, np.ndarray]:
    """Fixed-point sum of readings' log-likelihoods, per set.

    Parameters
    ----------
    log_likelihood : array_like, shape (n, S)
        ``log P(o_i | X_s)`` of reading ``i`` for set ``s``; ``-inf`` where it is 0; at
        most ``2^12 - 1`` readings (:meth:`EpochPosterior.add` takes any number, in chunks).

    Returns
    -------
    total : ndarray of int64, shape (S,)
        ``sum_i rint(2^40 log P(o_i | X_s))`` over the finite entries (exact integer sum).
    dead : ndarray of bool, shape (S,)
        Sets for which some reading has likelihood 0.
    """
    ll = np.asarray(log_likelihood, dtype=np.float64)
    if ll.ndim != 2:
        raise ValueError(f"log_likelihood must have shape (n, S), got {ll.shape}")
    if ll.shape[0] > _MAX_BATCH:
        raise ValueError(f"at most {_MAX_BATCH} readings per batch, got {ll.shape[0]}")
    total = np.zeros(ll.shape[1], dtype=np.int64)
    dead = np.zeros(ll.shape[1], dtype=bool)
    q = np.empty(ll.shape[1])
    for row in ll:  # one reading at a time: no (n, S) temporaries
        hi = row.max(initial=-np.inf)  # NaN propagates
        if np.isnan(hi) or hi > MAX_READING_NATS:
            raise ValueError("log_likelihood must not contain NaN or +inf, nor values above "
                             f"{MAX_READING_NATS:g} nats")
        finite = np.isfinite(row)
        if row.min(initial=0.0, where=finite) < -MAX_READING_NATS:
            raise ValueError(f"a reading's log-likelihood is below -{MAX_READING_NATS:g} nats")
        np.multiply(row, _SCALE, out=q)
        np.rint(q, out=q)
        if not finite.all():
            q[~finite] = 0.0
            dead |= ~finite
        total += q.astype(np.int64)  # |q| <= 2^50: exact in float64 and in int64
    return total, dead


class EpochPosterior:
    """Prior of an epoch and the exact integer sum of its readings' log-likelihoods.

    Parameters
    ----------
    prior : array_like, shape (S,)
        ``phi_0``, non-negative with a positive sum (copied).

    Notes
    -----
    Immutable (its arrays are read-only and :meth:`add` returns a new epoch), so copies of a
    belief may share one.  Which distribution an epoch belongs to is the owner's record.
    """

    __slots__ = ("prior", "sums", "dead")

    def __init__(self, prior) -> None:
        p = np.array(prior, dtype=np.float64)
        if p.ndim != 1 or not np.all(np.isfinite(p)) or np.any(p < 0) or not p.sum() > 0:
            raise ValueError("prior must be a 1-D array of finite non-negative weights with a "
                             "positive sum")
        p.flags.writeable = False
        self.prior = p
        self.sums = np.zeros(p.shape[0], dtype=np.int64)
        self.dead = p == 0
        self.dead.flags.writeable = False
        self.sums.flags.writeable = False

    def add(self, log_likelihood) -> EpochPosterior:
        """The epoch with readings of ``log_likelihood (n, S)`` added (see
        :func:`quantize_log_likelihood`).  Raises ``ValueError`` when no set stays alive (the
        update is undefined) and ``OverflowError`` before an integer sum could overflow."""
        ll = np.asarray(log_likelihood, dtype=np.float64)
        if ll.ndim != 2 or ll.shape[1] != self.sums.shape[0]:
            raise ValueError(f"log_likelihood must have shape (n, S), {self.sums.shape[0]} "
                             f"columns (sets), got shape {ll.shape}")
        epoch = self
        for lo in range(0, max(ll.shape[0], 1), _MAX_BATCH):  # chunks: the integers never wrap
            epoch = epoch._add(ll[lo:lo + _MAX_BATCH])
        return epoch

    def _add(self, log_likelihood) -> EpochPosterior:
        """:meth:`add` of at most ``_MAX_BATCH`` readings.  Subtracting the maximum after each
        chunk is exact and commutes with later additions, so chunking changes no bit."""
        total, dead = quantize_log_likelihood(log_likelihood)
        dead = self.dead | dead
        if dead.all():
            raise ValueError("the readings' likelihood is zero on every set with positive "
                             "prior probability: the update is undefined")
        sums = self.sums + total  # in (-2^63, 2^62): no wrap
        sums[dead] = 0  # dead for good: their sums are never used, so they never drift
        sums -= sums[~dead].max()
        sums[dead] = 0
        low = sums[~dead].min()
        if low < _FLOOR:
            raise OverflowError(
                f"the log-likelihood sums span {-low / _SCALE:.3g} nats, more than the "
                f"{-_FLOOR / _SCALE:.3g} that int64 fixed point holds; start a new epoch")
        new = object.__new__(EpochPosterior)
        new.prior = self.prior
        sums.flags.writeable = False
        dead.flags.writeable = False
        new.sums = sums
        new.dead = dead
        return new

    def probabilities(self) -> np.ndarray:
        """``phi`` (a new array, summing to 1): ``phi_0 exp(2^-40 sums)`` on the live sets,
        normalized; a deterministic function of ``(phi_0, sums, dead)``."""
        w = np.zeros(self.sums.shape[0])
        live = ~self.dead
        w[live] = np.exp(self.sums[live].astype(np.float64) * (1.0 / _SCALE)) * self.prior[live]
        tot = w.sum()
        if not tot > 0:  # the largest live weight is prior * 1 > 0 unless the prior underflows
            raise ValueError("the posterior underflows to zero on every live set")
        w *= 1.0 / tot
        return w
