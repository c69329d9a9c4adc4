"""The binary noisy-OR measurement model of eqs. (2), (3), (5) and (6), in one place.

Both readings of a robot are binary and share one model: a detection (eq. 3, the *event* of the
target sensor) and a failure (eq. 2, the *event* of the failure model).  For a set ``S`` of
cells (targets ``X`` or hazards ``H``) and per-cell event probabilities ``p_s`` (``mu_ij`` of
eq. 8, ``alpha_ik`` of eq. 7), the event is a noisy OR with a leak (``p_fp``, ``p_f``):

.. math::

    P(\\text{no event} \\mid S) = (1 - \\text{leak}) \\prod_{s \\in S} (1 - p_s), \\qquad
    P(\\text{event} \\mid S) = 1 - P(\\text{no event} \\mid S).

:class:`BinaryModel` holds one such model (its point kernel ``g_s`` or ``g_h`` and its leak) and
writes the formula once, in linear form (:meth:`BinaryModel.quiet`, :meth:`BinaryModel.event`)
and, for many readings over many sets, in log form (:meth:`BinaryModel.joint_likelihood`):
likelihoods are sums of ``log1p(-p)`` over the elements of each set, so many robots and
measurements neither underflow nor lose precision; an event reading is
``1 - (1 - leak) prod (1 - p) = -expm1(log1p(-leak) + sum log1p(-p))``.

The functions of the array API (:func:`joint_detection_likelihood`,
:func:`joint_survival_likelihood` and their one-robot forms) take the leak as a float and run
the same code.

References
----------
P. Dames, M. Schwager, V. Kumar, D. Rus, "A Decentralized Control Policy for Adaptive Information
Gathering in Hazardous Environments", IEEE CDC 2012: eqs. (2)-(8).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from hazard_search_env.core._validation import as_float_array, check_probability_array, check_scalar
from hazard_search_env.core.models import (
    CellSamples,
    TruncatedGaussian,
    cell_average,
    cell_average_and_gradient,
)
from hazard_search_env.core.sets import Enumeration, as_sets, canonical_entry, cells_for

__all__ = [
    "BinaryModel",
    "detection_likelihood",
    "survival_likelihood",
    "joint_detection_likelihood",
    "joint_survival_likelihood",
]


# ---------------------------------------------------------------------------------------------
# The model
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class BinaryModel:
    """A binary reading whose *event* (a detection, eq. 3; a failure, eq. 2) is a noisy OR.

    ``P(no event | S) = (1 - leak) * prod_{s in S} (1 - p_s)``, with ``p_s`` the cell average of
    ``kernel`` over cell ``s`` (eqs. 7-8) or, over true points, ``kernel(q, x)``.

    Parameters
    ----------
    kernel : TruncatedGaussian or None
        The point model ``g_s`` (detections) or ``g_h`` (failures); ``None`` where only the
        likelihood methods are used.
    leak : float
        The event probability whatever the set, in ``[0, 1]``: ``p_fp`` for detections, ``p_f``
        for failures.

    Notes
    -----
    Frozen and hashable by value (equal kernel and leak, equal models), so it can name the model
    in memo keys; the hash is computed once, since memo lookups hash it on every step.  Every
    method keeps the floating-point operations, and their order, of the code it replaces.
    """

    kernel: TruncatedGaussian | None
    leak: float

    def __post_init__(self) -> None:
        if self.kernel is not None and not isinstance(self.kernel, TruncatedGaussian):
            raise ValueError(f"kernel must be a TruncatedGaussian or None, got {self.kernel!r}")
        object.__setattr__(self, "leak", check_scalar("leak", self.leak, low=0.0, high=1.0))
        object.__setattr__(self, "_hash", hash((self.kernel, self.leak)))

    def __eq__(self, other) -> bool:
        if other is self:
            return True
        if not isinstance(other, BinaryModel):
            return NotImplemented
        return self.kernel == other.kernel and self.leak == other.leak

    def __hash__(self) -> int:
        return self._hash

    def quiet(self, product):
        """``P(no event | S) = (1 - leak) * product`` given ``product = prod_s (1 - p_s)``.

        Linear in ``product``, so it is also its own adjoint (the chain rule of a gradient).
        """
        return (1.0 - self.leak) * product

    def event(self, product):
        """``P(event | S) = leak + (1 - leak) (1 - product)``, the form without cancellation
        (``1 - quiet(product)`` loses the low bits when ``product`` is near 1)."""
        return self.leak + (1.0 - self.leak) * (1.0 - product)

    def joint_likelihood(self, sets, probs, outcomes, *, log: bool = False,
                         check: bool = True) -> np.ndarray:
        """``prod_i P(o_i | S)`` of many readings for every set, shape ``(S,)`` (eqs. 2-5).

        Parameters
        ----------
        sets : array_like of int, shape (S, k)
            Sets of cell labels in ``[0, m)`` padded with ``-1``; a canonical enumeration (see
            :func:`~hazard_search_env.sets.is_canonical`) takes a faster path.
        probs : array_like, shape (n, m)
            ``probs[i, s]``: reading ``i``'s event probability from cell ``s``.
        outcomes : array_like of {0, 1}, shape (n,)
            1 for an event.
        log : bool
            Return the log-likelihood (``-inf`` where the likelihood is 0).
        check : bool
            Validate the arguments (default).
        """
        return joint_leak_likelihood(sets, probs, outcomes, self.leak, log=log, check=check,
                      names=("probs", "outcomes", "leak"))

    def event_probability(self, q, points) -> np.ndarray:
        """``1 - (1 - leak) prod_x (1 - kernel(q_i, x))`` over true points ``x``, shape ``(n,)``.

        The ground-truth probability of a detection (targets) or a failure (hazards) of robots
        at ``q (n, 2)``, exactly the arithmetic of ``World.detection_probability`` /
        ``World.failure_probability``.  With no points the product is 1 (the world returns the
        scalar; this returns it for every robot).
        """
        kernel = self._kernel()
        q = np.asarray(q, dtype=np.float64)
        product = np.prod(1.0 - kernel(q, points), axis=1) if len(points) else np.ones(len(q))
        return 1.0 - self.quiet(product)

    def cell_average(self, q, samples: CellSamples) -> np.ndarray:
        """``p_s`` of every robot and cell, ``(n, m)``: eq. (8) for ``g_s``, eq. (7) for ``g_h``
        (:func:`~hazard_search_env.models.cell_average`)."""
        return cell_average(self._kernel(), q, samples)

    def cell_average_and_gradient(self, q, samples: CellSamples
                                  ) -> tuple[np.ndarray, np.ndarray]:
        """Cell averages ``(n, m)`` and their gradients ``(n, m, 2)`` with respect to ``q_i``
        (:func:`~hazard_search_env.models.cell_average_and_gradient`)."""
        return cell_average_and_gradient(self._kernel(), q, samples)

    def _kernel(self) -> TruncatedGaussian:
        if self.kernel is None:
            raise ValueError("this BinaryModel has no kernel (built for likelihoods only)")
        return self.kernel


@lru_cache(maxsize=64)
def leak_model(leak: float) -> BinaryModel:
    """``BinaryModel(None, leak)``, memoized by value (immutable, so sharing is safe).

    The array API passes ``p_fp`` / ``p_f`` as floats; this gives the model of the likelihood
    formula at the cost of a dictionary lookup.
    """
    return BinaryModel(None, leak)


# ---------------------------------------------------------------------------------------------
# Sums over sets
# ---------------------------------------------------------------------------------------------


# One slice addition of the plan costs about as much as gathering this many table entries
# (measured on numpy 2.x: at m = 64, k = 2 the gather takes 15 us, the plan 113 us; at
# m = 22, k = 4 both take about 85 us).
_GATHER_PER_PLAN_STEP = 200


def _log_sums(sets: np.ndarray, tables: np.ndarray, init: np.ndarray | None = None,
              entry: Enumeration | None = None) -> np.ndarray:
    """``out[c, r] = init[c] + sum_{j in sets[r]} tables[c, j]``, shape ``(C, S)``.

    On a canonical ``sets`` array (equal by value to ``enumerate_sets(m, k)``, ``m`` the number
    of columns of ``tables``; ``entry`` is its enumeration when the caller knows it) the sums
    follow the recursive structure of the enumeration (``Enumeration.plan``): about ``m k``
    contiguous slice additions that touch every output once, with no gather.  That costs one
    numpy call per slice, so where the gather is cheaper (few sets, e.g. the 8 x 8 hazard grid
    at ``k = 2``) the label columns are gathered instead, last label first: the plan adds
    ``tables[c, a_0]`` last, so both give the same bits (up to the sign of a zero sum).
    On any other array a padded table is gathered.
    """
    n_col, m = tables.shape
    init = np.zeros(n_col) if init is None else init
    if entry is None:
        entry = canonical_entry(sets, m)
    out = np.empty((n_col, sets.shape[0]), dtype=np.float64)
    if entry is not None:
        if sets.size * n_col > _GATHER_PER_PLAN_STEP * len(entry.plan):
            out[:, 0] = init
            cols = np.ascontiguousarray(tables.T)[:, :, None]  # (m, C, 1)
            for a, s_lo, s_hi, d_lo, d_hi in entry.plan:
                np.add(out[:, s_lo:s_hi], cols[a], out=out[:, d_lo:d_hi])
            return out
        padded = np.zeros(m + 1, dtype=np.float64)
        for c in range(n_col):
            padded[:m] = tables[c]
            row = out[c]
            row.fill(init[c])
            for col in entry.columns[::-1]:
                row += padded.take(col)  # label -1 takes the padding 0.0
        return out
    if sets.size and (sets.min() < -1 or sets.max() >= m):
        raise ValueError(
            f"sets labels must lie in [0, {m}) (the length of the per-cell probabilities) "
            f"with -1 padding, got values in [{sets.min()}, {sets.max()}]"
        )
    padded = np.zeros(m + 1, dtype=np.float64)
    for c in range(n_col):
        padded[:m] = tables[c]
        if sets.shape[1]:
            np.sum(padded.take(sets), axis=1, out=out[c])
        else:
            out[c] = 0.0
        out[c] += init[c]
    return out


# ---------------------------------------------------------------------------------------------
# Likelihoods of many readings (log form)
# ---------------------------------------------------------------------------------------------


def _check_binary(name: str, value, n: int | None = None) -> np.ndarray:
    """Return ``value`` as a bool array of 0/1 readings, raising ``ValueError`` naming ``name``."""
    arr = np.asarray(value)
    if arr.dtype == bool:
        out = arr
    else:
        try:
            f = np.asarray(arr, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{name} must hold 0/1 readings") from exc
        if not np.all((f == 0) | (f == 1)):
            raise ValueError(f"{name} must hold 0/1 readings, got {arr!r}")
        out = f == 1
    if n is not None and out.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {out.shape}")
    return out


def _resolve_sets(sets, m: int, names) -> tuple[np.ndarray, Enumeration | None]:
    """``(arr, entry)``: ``sets`` as an integer array and its enumeration when it is canonical
    for ``m`` cells (by value).  A canonical enumeration of another number of cells raises."""
    sets_name, probs_name, _ = names
    entry = canonical_entry(sets, m)
    if entry is not None:
        return sets, entry
    arr = as_sets(sets_name, sets)
    if arr is not sets:
        entry = canonical_entry(arr, m)
        if entry is not None:
            return arr, entry
    other = cells_for(arr.shape[0], arr.shape[1])
    if other is not None and other != m and canonical_entry(arr, other) is not None:
        raise ValueError(
            f"{probs_name} has {m} cells (columns) but {sets_name} enumerates {other} cells"
        )
    return arr, None


def _joint_log_terms(sets, probs, outcomes, p_other, names, entry=None):
    """Log-likelihood pieces shared by the detection and survival models.

    ``probs[i, j]`` is the per-element probability of the event (detection / failure),
    ``outcomes[i]`` is True for the event, ``p_other`` the element-free event probability (the
    leak).  Returns ``(log_zero, ones, S)``: ``log_zero`` (S,) the summed log-likelihood of all
    non-event readings (``None`` if there are none), and ``ones`` (n1, S) the values
    ``log1p(-p_other) + sum_j log1p(-p_ij)`` of each event reading (whose likelihood is
    ``-expm1`` of it).  The constants enter as the value of the empty set, so the recursion of
    :func:`_log_sums` propagates them at no extra cost.  ``entry`` is the enumeration of
    ``sets`` when the caller knows it (a distribution's own).
    """
    sets_name, probs_name, _ = names
    if entry is None:
        arr, entry = _resolve_sets(sets, probs.shape[1], names)
    else:
        arr = entry.sets
        if entry.m != probs.shape[1]:
            raise ValueError(
                f"{probs_name} has {probs.shape[1]} cells (columns) but {sets_name} enumerates "
                f"{entry.m} cells"
            )
    with np.errstate(divide="ignore", invalid="ignore"):
        logq = np.log1p(-probs)  # (n, m); -inf where the probability is 1
        log_bar = np.log1p(-p_other)
        n0 = int(np.count_nonzero(~outcomes))
        one_rows = logq[outcomes]
        if n0:
            tables = np.concatenate([logq[~outcomes].sum(axis=0, keepdims=True), one_rows])
            init = np.full(tables.shape[0], log_bar)
            init[0] = n0 * log_bar
        else:
            tables, init = one_rows, np.full(one_rows.shape[0], log_bar)
    sums = _log_sums(arr, tables, init, entry)
    if n0:
        return sums[0], sums[1:], arr.shape[0]
    return None, sums, arr.shape[0]


def _combine(log_zero, ones, n_rows, log):
    """Combine the pieces of :func:`_joint_log_terms` into a (log-)likelihood of shape (S,)."""
    with np.errstate(divide="ignore"):
        if log:
            out = log_zero if log_zero is not None else np.zeros(n_rows)
            for row in ones:
                np.expm1(row, out=row)
                np.negative(row, out=row)
                np.log(row, out=row)
                out += row
            return out
        out = np.exp(log_zero, out=log_zero) if log_zero is not None else np.ones(n_rows)
        if ones.shape[0] > 16:
            # many detections: accumulate in log space so the product cannot underflow early
            acc = np.zeros(n_rows)
            for row in ones:
                np.expm1(row, out=row)
                np.negative(row, out=row)
                acc += np.log(row, out=row)
            out *= np.exp(acc, out=acc)
            return out
        # prod_i (-expm1(x_i)) = (-1)^n1 prod_i expm1(x_i): one sign flip at the end
        for row in ones:
            out *= np.expm1(row, out=row)
        if ones.shape[0] % 2:
            np.negative(out, out=out)
        return out


def _prep_joint(probs, outcome, p_other, mask, names, check=True):
    """Validated ``(probs, outcomes, leak, mask)`` (or the unchecked arrays, ``check=False``)."""
    if not check:
        o = np.asarray(outcome) == 1
        return np.asarray(probs), o, float(p_other), np.ones(o.shape[0], dtype=bool)
    probs_name, outcome_name, p_name, mask_name = names
    p = _unit_rows(probs_name, probs)
    n = p.shape[0]
    o = _check_binary(outcome_name, outcome, n)
    pf = check_scalar(p_name, p_other, low=0.0, high=1.0)
    keep = np.ones(n, dtype=bool) if mask is None else _check_binary(mask_name, mask, n)
    return p, o, pf, keep


def _unit_rows(name: str, probs) -> np.ndarray:
    """``probs`` as a 2-D float64 array with every entry in ``[0, 1]`` (so finite), or a
    ``ValueError`` naming ``name``; two reductions, since this runs on every batch."""
    try:
        p = np.asarray(probs, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array, got {type(probs).__name__}") from exc
    if p.ndim != 2:
        raise ValueError(f"{name} must have 2 dimensions, got shape {p.shape}")
    if p.size and not (p.min() >= 0.0 and p.max() <= 1.0):  # False for NaN as well
        if not np.all(np.isfinite(p)):
            raise ValueError(f"{name} must be finite (no NaN or inf)")
        check_probability_array(name, p)
    return p


def joint_leak_likelihood(sets, probs, outcomes, leak, *, log, check, names, entry=None
                          ) -> np.ndarray:
    """The likelihood of many readings of one model: the core of every function here.

    ``names`` = ``(probs, outcomes, leak)`` argument names for the error messages.
    """
    p, o, pf, _ = _prep_joint(probs, outcomes, leak, None, (*names, "alive"), check)
    log_zero, ones, n_rows = _joint_log_terms(sets, p, o, pf, ("sets", *names[:2]), entry)
    return _combine(log_zero, ones, n_rows, log)


def detection_batch_likelihood(sets, mu, z, p_fp, alive=None, *, log=False, check=True, entry=None):
    """:func:`joint_detection_likelihood`; ``entry`` is the enumeration of ``sets`` if known."""
    if not check and alive is not None:
        raise ValueError("check=False requires alive=None (every robot alive)")
    if alive is None:
        return joint_leak_likelihood(sets, mu, z, p_fp, log=log, check=check,
                                     names=("mu", "z", "p_fp"), entry=entry)
    mu_a, z_a, pfp, alive_a = _prep_joint(mu, z, p_fp, alive, ("mu", "z", "p_fp", "alive"))
    if np.any(z_a & ~alive_a):
        raise ValueError("z must be 0 for failed robots (alive=False): P(z=1 | f=1) = 0")
    return joint_leak_likelihood(sets, mu_a[alive_a], z_a[alive_a], pfp, log=log, check=False,
                  names=("mu", "z", "p_fp"), entry=entry)


def joint_detection_likelihood(
    sets, mu, z, p_fp: float, alive=None, *, log: bool = False, check: bool = True
) -> np.ndarray:
    """Likelihood of the readings of many robots, ``prod_i P(z_i | f_i, X)``, eqs. (3), (5).

    Robot ``i`` is alive (``f_i = 0``) or failed (``f_i = 1``), and the failure status is
    observed.  An alive robot contributes eq. (3):

    .. math::

        P(z_i = 0 | f_i = 0, X) = (1 - p_{fp}) \\prod_{j \\in X} (1 - \\mu_{ij}), \\qquad
        P(z_i = 1 | f_i = 0, X) = 1 - P(z_i = 0 | f_i = 0, X).

    A failed robot reads ``z = 0`` with probability one whatever ``X`` (``P(z=1 | f=1) = 0``),
    so it contributes the factor 1: it carries no target information.

    Parameters
    ----------
    sets : array_like of int, shape (S, k)
        Sets of cell labels in ``[0, m)`` padded with ``-1``.  A canonical enumeration of the
        ``m`` cells (a distribution's ``.sets`` or an equal array, see
        :func:`~hazard_search_env.sets.is_canonical`) takes a faster path.
    mu : array_like, shape (n, m)
        ``mu[i, j] = P(z_i = 1 | f_i = 0, j in X)`` (eq. 8), in ``[0, 1]``.
    z : array_like of {0, 1}, shape (n,)
        Readings.
    p_fp : float
        False-positive probability in ``[0, 1]``.
    alive : array_like of bool, shape (n,), optional
        ``True`` where ``f_i = 0``.  Default: all alive.  A failed robot must read ``z = 0``.
    log : bool
        Return the natural log of the likelihood (``-inf`` where it is 0).  Use it (with
        :meth:`~hazard_search_env.beliefs.exact.rfs.RFSDistribution.update_log`) when very many
        readings are
        combined: the linear value can underflow to 0, the log cannot.
    check : bool
        Validate the arguments (default).  Internal callers whose ``mu`` comes from
        :func:`~hazard_search_env.models.cell_average`, with ``alive`` unset (all alive), skip
        it; the result is the same.

    Returns
    -------
    numpy.ndarray
        ``(S,)`` likelihood (or log-likelihood).  All non-detections are summed in log space
        into one table, each detection is ``-expm1(log1p(-p_fp) + sum_j log1p(-mu_ij))``.
    """
    return detection_batch_likelihood(sets, mu, z, p_fp, alive, log=log, check=check)


def joint_survival_likelihood(
    sets, alpha, f, p_f: float, *, log: bool = False, check: bool = True
) -> np.ndarray:
    """Likelihood of many robots' failure statuses, ``prod_i P(f_i | H)``, eqs. (2), (4).

    .. math::

        P(f_i = 0 | H) = (1 - p_f) \\prod_{k \\in H} (1 - \\alpha_{ik}), \\qquad
        P(f_i = 1 | H) = 1 - P(f_i = 0 | H).

    Parameters
    ----------
    sets : array_like of int, shape (S, k)
        Sets of hazard-cell labels in ``[0, m)`` padded with ``-1``.
    alpha : array_like, shape (n, m)
        ``alpha[i, k] = P(f_i = 1 | k in H)`` (eq. 7), in ``[0, 1]``.
    f : array_like of {0, 1}, shape (n,)
        Failure statuses (1 = failed).
    p_f : float
        Probability of failure from other causes, in ``[0, 1]``.
    log : bool
        Return the log-likelihood (see :func:`joint_detection_likelihood`).
    check : bool
        Validate the arguments (default); internal callers with checked arrays skip it.

    Returns
    -------
    numpy.ndarray
        ``(S,)`` likelihood (or log-likelihood).
    """
    return joint_leak_likelihood(sets, alpha, f, p_f, log=log, check=check,
                                 names=("alpha", "f", "p_f"))


def detection_likelihood(sets, mu_i, z_i, p_fp: float, *, log: bool = False) -> np.ndarray:
    """One alive robot's detection likelihood ``P(z_i | f_i = 0, X)``, eq. (3).

    ``P(z=0 | f=0, X) = (1 - p_fp) prod_{j in X} (1 - mu_ij)`` and ``P(z=1 | f=0, X)`` its
    complement.  ``mu_i`` has shape ``(m,)``; see :func:`joint_detection_likelihood` for the
    other arguments.  Returns the ``(S,)`` likelihood (log-likelihood if ``log``).
    """
    mu_a = as_float_array("mu_i", mu_i, ndim=1)
    z_a = _check_binary("z_i", np.reshape(np.asarray(z_i), (-1,)), 1)
    return joint_detection_likelihood(sets, mu_a[None, :], z_a, p_fp, log=log)


def survival_likelihood(sets, alpha_i, f_i, p_f: float, *, log: bool = False) -> np.ndarray:
    """One robot's failure likelihood ``P(f_i | H)``, eq. (2).

    ``P(f=0 | H) = (1 - p_f) prod_{k in H} (1 - alpha_ik)`` and ``P(f=1 | H)`` its complement.
    ``alpha_i`` has shape ``(m,)``.  Returns the ``(S,)`` likelihood (log-likelihood if ``log``).
    """
    a = as_float_array("alpha_i", alpha_i, ndim=1)
    f_a = _check_binary("f_i", np.reshape(np.asarray(f_i), (-1,)), 1)
    return joint_survival_likelihood(sets, a[None, :], f_a, p_f, log=log)
