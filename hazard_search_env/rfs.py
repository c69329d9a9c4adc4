"""Distributions over random finite sets of cell labels (Sec. II-A, III and V).

A random finite set (RFS) ``X`` over ``m`` cells with at most ``k`` elements is one of the
``S = sum_{j <= k} C(m, j)`` subsets of the labels ``0 .. m-1`` with ``|X| <= k`` (eq. 24).  All
``S`` sets are stored, as an integer array ``sets`` of shape ``(S, k)`` (labels ascending in a
row, ``-1`` padding at the end), together with their probabilities ``phi(X)`` of shape ``(S,)``.
Rows are in the *canonical order* of :func:`enumerate_sets`: by size, then lexicographically.
:func:`set_index` ranks any such row in that order (the combinatorial number system), which is
how every change of the label set (add / remove / split / merge cells, projection onto a
footprint) is remapped without a Python loop over sets.

Because ``-1`` pads, a lookup table of length ``m + 1`` whose last entry is the neutral element
(0 for sums of logs) gives ``table[sets]`` without masking.

Measurement likelihoods (eqs. 2, 3, 5, 6) are computed as sums of ``log1p(-mu)`` over the
elements of each set, so many robots and measurements neither underflow nor lose precision; a
detection uses ``1 - (1 - p_fp) prod (1 - mu) = -expm1(log1p(-p_fp) + sum log1p(-mu))``.

References
----------
P. Dames, M. Schwager, V. Kumar, D. Rus, "A Decentralized Control Policy for Adaptive Information
Gathering in Hazardous Environments", IEEE CDC 2012: eqs. (2), (3), (5), (6), (9)-(14), (24),
Theorem 1, Alg. 3 and Alg. 4.
"""

from __future__ import annotations

import weakref
from collections import OrderedDict
from dataclasses import dataclass
from functools import cached_property
from math import comb

import numpy as np
import scipy.sparse

from ._validation import as_float_array, check_probability_array, check_scalar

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
# Enumeration and ranking
# ---------------------------------------------------------------------------------------------


def _as_count(name: str, value) -> int:
    """Return ``value`` as a non-negative ``int``, raising ``ValueError`` naming ``name``."""
    if isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
    v = check_scalar(name, value, low=0)
    if v != int(v):
        raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
    return int(v)


def n_sets(n_cells: int, max_size: int) -> int:
    """Number of sets of at most ``max_size`` labels out of ``n_cells``, eq. (24).

    ``S = sum_{j=0}^{max_size} C(n_cells, j)``.
    """
    m = _as_count("n_cells", n_cells)
    k = _as_count("max_size", max_size)
    return sum(comb(m, j) for j in range(k + 1))


def size_offsets(n_cells: int, max_size: int) -> np.ndarray:
    """Row offsets of each cardinality in canonical order, shape ``(max_size + 2,)``.

    Sets of size ``s`` occupy rows ``offsets[s]:offsets[s + 1]`` of :func:`enumerate_sets`.
    """
    return _enumeration(_as_count("n_cells", n_cells), _as_count("max_size", max_size)).offsets


@dataclass(frozen=True)
class _Enumeration:
    """Canonical enumeration of ``(m, k)`` and its recursive structure.

    In canonical order the sets of size ``d`` are, for each first label ``a = 0..m-1``, ``{a}``
    joined with the sets of size ``d - 1`` whose labels all exceed ``a`` -- the last
    ``C(m - 1 - a, d - 1)`` rows of the size ``d - 1`` block.  So each block is ``m``
    contiguous suffixes of the previous block, each with one label in front.  ``plan`` lists
    these copies as ``(a, src_lo, src_hi, dst_lo, dst_hi)`` row ranges; the enumeration itself
    and the per-set sums of :func:`_log_sums` are built from it with contiguous slices only.
    """

    m: int
    k: int
    sets: np.ndarray
    offsets: np.ndarray
    sizes: np.ndarray
    plan: tuple

    @cached_property
    def columns(self) -> np.ndarray:
        """``sets.T``, contiguous: the label columns that :func:`_log_sums` gathers (built on
        first use, read-only)."""
        cols = np.ascontiguousarray(self.sets.T)
        cols.setflags(write=False)
        return cols

    @cached_property
    def incidence(self) -> scipy.sparse.csr_array:
        """The ``(m, S)`` 0/1 matrix of ``j in sets[r]``, CSR with each row's sets ascending
        (built on first use).

        ``incidence @ probs`` sums each label's sets in row order, the order in which
        ``bincount(sets.ravel() + 1, weights=repeat(probs, k))`` adds them, so the two agree
        bit for bit; the sparse product is several times faster.  Built as the transpose of the
        ``(S, m)`` matrix, whose CSR arrays are the sets themselves.
        """
        valid = self.sets >= 0
        indptr = np.zeros(self.sets.shape[0] + 1, dtype=np.int64)
        np.cumsum(valid.sum(axis=1), out=indptr[1:])
        by_set = scipy.sparse.csr_array(
            (np.ones(int(indptr[-1])), self.sets[valid], indptr),
            shape=(self.sets.shape[0], self.m))
        by_label = by_set.tocsc()  # a counting sort: each column's rows stay ascending
        return scipy.sparse.csr_array((by_label.data, by_label.indices, by_label.indptr),
                                      shape=(self.m, self.sets.shape[0]))

    @property
    def nbytes(self) -> int:
        """Bytes held by the arrays built so far (what the cache budget counts)."""
        arrays = [self.sets, self.sizes]
        if "columns" in self.__dict__:
            arrays.append(self.columns)
        if "incidence" in self.__dict__:
            inc = self.incidence
            arrays += [inc.data, inc.indices, inc.indptr]
        return sum(a.nbytes for a in arrays)


# Enumerations are cached: a strong LRU bounded in bytes, plus weak maps that keep one array per
# ``(m, k)`` for as long as any distribution holds it (so the fast, identity-keyed likelihood
# path keeps working for live distributions after an LRU eviction).
_CACHE: OrderedDict = OrderedDict()
_CACHE_MAX_BYTES = 256 * 2**20
_ALIVE_BY_KEY: weakref.WeakValueDictionary = weakref.WeakValueDictionary()
_ALIVE_BY_ID: weakref.WeakValueDictionary = weakref.WeakValueDictionary()


def _enumeration(m: int, k: int) -> _Enumeration:
    """Return the cached canonical enumeration of ``(m, k)``, building it if needed."""
    key = (m, k)
    hit = _CACHE.get(key)
    if hit is not None:
        _CACHE.move_to_end(key)
        return hit
    hit = _ALIVE_BY_KEY.get(key)
    if hit is not None:
        _remember(hit)
        return hit
    sizes_count = [comb(m, s) for s in range(k + 1)]
    offsets = np.zeros(k + 2, dtype=np.intp)
    offsets[1:] = np.cumsum(sizes_count)
    plan = []
    for d in range(1, k + 1):
        prev_hi = int(offsets[d])
        pos = prev_hi
        for a in range(m):
            n = comb(m - 1 - a, d - 1)
            if n == 0:
                break
            plan.append((a, prev_hi - n, prev_hi, pos, pos + n))
            pos += n
    sets = np.full((int(offsets[-1]), k), -1, dtype=np.intp)
    for a, s_lo, s_hi, d_lo, d_hi in plan:
        d = int(np.searchsorted(offsets, d_lo, side="right")) - 1  # size of the new rows
        sets[d_lo:d_hi, 0] = a
        sets[d_lo:d_hi, 1:d] = sets[s_lo:s_hi, : d - 1]
    sizes = np.repeat(np.arange(k + 1, dtype=np.intp), sizes_count)
    for arr in (sets, sizes, offsets):
        arr.setflags(write=False)
    entry = _Enumeration(m, k, sets, offsets, sizes, tuple(plan))
    _ALIVE_BY_KEY[key] = entry
    _ALIVE_BY_ID[id(sets)] = entry
    _remember(entry)
    return entry


def _remember(entry: _Enumeration) -> None:
    """Put ``entry`` in the LRU cache and evict the oldest entries beyond the byte budget."""
    _CACHE[(entry.m, entry.k)] = entry
    _CACHE.move_to_end((entry.m, entry.k))
    total = sum(e.nbytes for e in _CACHE.values())
    while total > _CACHE_MAX_BYTES and len(_CACHE) > 1:
        _, old = _CACHE.popitem(last=False)
        total -= old.nbytes


def _canonical_of(sets: np.ndarray) -> _Enumeration | None:
    """The cached enumeration whose ``sets`` array *is* ``sets`` (identity), else ``None``."""
    entry = _ALIVE_BY_ID.get(id(sets))
    if entry is not None and entry.sets is sets:
        return entry
    return None


def enumerate_sets(n_cells: int, max_size: int) -> np.ndarray:
    """Every set of at most ``max_size`` labels out of ``0 .. n_cells - 1``, eq. (24).

    Parameters
    ----------
    n_cells : int
        Number of cells ``m >= 0``.
    max_size : int
        Maximum cardinality ``k >= 0`` (``k > m`` is allowed; the extra columns are all ``-1``).

    Returns
    -------
    numpy.ndarray
        ``(S, max_size)`` ``intp`` array, ``S = sum_{j <= k} C(m, j)``.  Rows are ordered by
        size, then lexicographically; labels ascend within a row; ``-1`` pads at the end.  The
        array is cached, shared and **read-only**; copy it before modifying.
    """
    return _enumeration(_as_count("n_cells", n_cells), _as_count("max_size", max_size)).sets


def _binomial_table(m: int, k: int) -> np.ndarray:
    """``B[n, r] = C(n, r)`` for ``0 <= n <= m``, ``0 <= r <= k``; column ``k + 1`` is zero."""
    table = np.zeros((m + 1, k + 2), dtype=np.int64)
    for n in range(m + 1):
        for r in range(min(n, k) + 1):
            table[n, r] = comb(n, r)
    return table


def _check_rows(name: str, sets: np.ndarray, n_cells: int) -> None:
    """Raise unless every row is ascending labels in ``[0, n_cells)`` followed by ``-1``."""
    if sets.size == 0:
        return
    if sets.min() < -1 or sets.max() >= n_cells:
        raise ValueError(
            f"{name} labels must lie in [0, {n_cells}) with -1 as padding, "
            f"got values in [{sets.min()}, {sets.max()}]"
        )
    valid = sets >= 0
    if np.any(valid[:, 1:] & ~valid[:, :-1]):
        raise ValueError(f"{name}: -1 padding must come after all labels in a row")
    if np.any((sets[:, 1:] <= sets[:, :-1]) & valid[:, 1:]):
        raise ValueError(f"{name}: labels must be strictly ascending within a row (no repeats)")


def _as_sets(name: str, sets, max_size: int | None = None) -> np.ndarray:
    """Return ``sets`` as a 2-D ``intp`` array, raising ``ValueError`` naming ``name``."""
    arr = np.asarray(sets)
    if arr.ndim != 2:
        raise ValueError(f"{name} must be a 2-D array of shape (S, max_size), got {arr.shape}")
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"{name} must hold integer labels, got dtype {arr.dtype}")
    if max_size is not None and arr.shape[1] != max_size:
        raise ValueError(f"{name} must have {max_size} columns (max_size), got {arr.shape[1]}")
    return arr.astype(np.intp, copy=False)


def set_index(sets, n_cells: int, max_size: int, *, check: bool = True) -> np.ndarray:
    """Row index of each set in :func:`enumerate_sets` order (combinatorial number system).

    For a set ``c_0 < ... < c_{s-1}`` the index is ``offset[s] + C(m, s) - 1 -
    sum_i C(m - 1 - c_i, s - i)``, the lexicographic rank among the sets of size ``s`` after all
    smaller sets.  Vectorized over rows.

    Parameters
    ----------
    sets : array_like of int, shape (N, max_size)
        Rows in canonical form (ascending labels in ``[0, n_cells)``, ``-1`` padding at the end).
    n_cells, max_size : int
        The enumeration ``(m, k)`` to rank in.
    check : bool
        Validate the row form (default).  Internal callers that build rows themselves skip it.

    Returns
    -------
    numpy.ndarray
        ``(N,)`` ``intp`` indices, so that ``enumerate_sets(m, k)[set_index(rows, m, k)] == rows``.
    """
    m = _as_count("n_cells", n_cells)
    k = _as_count("max_size", max_size)
    arr = _as_sets("sets", sets, k)
    if check:
        _check_rows("sets", arr, m)
    entry = _enumeration(m, k)
    binom = _binomial_table(m, k)
    valid = arr >= 0
    size = np.count_nonzero(valid, axis=1)
    kk = arr.shape[1]
    rank = np.zeros(arr.shape[0], dtype=np.int64)
    for i in range(kk):
        col = arr[:, i]
        r = size - i
        r = np.where(valid[:, i], r, k + 1)
        rank += binom[m - 1 - col, r]
    top = np.asarray([comb(m, s) for s in range(k + 1)], dtype=np.int64)
    out = entry.offsets[size] + top[size] - 1 - rank
    return out.astype(np.intp, copy=False)


def _canonical_rows(rows: np.ndarray, big: int, *, dedup: bool) -> np.ndarray:
    """Sort each row ascending with ``-1`` moved to the end; optionally drop repeated labels."""
    r = np.where(rows < 0, big, rows)
    r.sort(axis=1)
    if dedup and r.shape[1] > 1:
        dup = r[:, 1:] == r[:, :-1]
        if dup.any():
            tail = r[:, 1:]
            tail[dup] = big
            r.sort(axis=1)
    r[r == big] = -1
    return r


def _remap_index(
    sets: np.ndarray, table: np.ndarray, new_m: int, new_k: int, *, dedup: bool = False
) -> np.ndarray:
    """Index in ``enumerate_sets(new_m, new_k)`` of each row after relabelling by ``table``.

    ``table`` has length ``m + 1``; ``table[l]`` is the new label of ``l`` (``-1`` drops it) and
    ``table[-1] = -1`` keeps the padding.  Rows are re-sorted (and de-duplicated when several
    labels map to one); their sizes must not exceed ``new_k``.
    """
    mapped = table[sets]
    mapped = _canonical_rows(mapped, new_m + 1, dedup=dedup)
    if mapped.shape[1] > new_k:
        mapped = np.ascontiguousarray(mapped[:, :new_k])
    elif mapped.shape[1] < new_k:
        pad = np.full((mapped.shape[0], new_k - mapped.shape[1]), -1, dtype=np.intp)
        mapped = np.concatenate([mapped, pad], axis=1)
    return set_index(mapped, new_m, new_k, check=False)


# ---------------------------------------------------------------------------------------------
# Projection onto a footprint (eq. 13)
# ---------------------------------------------------------------------------------------------

# Row maps of the canonical enumerations' projections, shared by every distribution on the same
# ``(m, k)``.  A robot's footprint changes only when it crosses a cell boundary, so the same few
# maps serve many steps.  First in, first out, bounded in bytes.
_PROJECTIONS: OrderedDict = OrderedDict()
_PROJECTIONS_MAX_BYTES = 64 * 2**20


def _projection_rows(sets: np.ndarray, m: int, k: int, cells: np.ndarray):
    """``(idx, f_m, f_k)``: the row of each ``sets[r] ∩ cells`` after ``cells[i] -> i``."""
    f_m = cells.size
    f_k = min(k, f_m)
    table = np.full(m + 1, -1, dtype=np.intp)
    table[cells] = np.arange(f_m, dtype=np.intp)
    return _remap_index(sets, table, f_m, f_k), f_m, f_k


def _canonical_projection(m: int, k: int, cells: np.ndarray):
    """:func:`_projection_rows` of ``enumerate_sets(m, k)``, cached (checked ``cells``)."""
    key = (m, k, np.asarray(cells, dtype=np.intp).tobytes())
    hit = _PROJECTIONS.get(key)
    if hit is not None:
        return hit
    idx, f_m, f_k = _projection_rows(_enumeration(m, k).sets, m, k, cells)
    idx.setflags(write=False)
    hit = (idx, f_m, f_k)
    _PROJECTIONS[key] = hit
    total = sum(v[0].nbytes for v in _PROJECTIONS.values())
    while total > _PROJECTIONS_MAX_BYTES and len(_PROJECTIONS) > 1:
        _, old = _PROJECTIONS.popitem(last=False)
        total -= old[0].nbytes
    return hit


def is_canonical(sets) -> bool:
    """Whether ``sets`` is a cached :func:`enumerate_sets` array (a distribution's ``.sets``)."""
    return isinstance(sets, np.ndarray) and _canonical_of(sets) is not None


def project_probs(
    sets: np.ndarray, probs, cells, *, check: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """The marginal on a footprint, eq. (13): ``phi(V) = sum_{X : X ∩ F = V} phi(X)``.

    Parameters
    ----------
    sets : numpy.ndarray
        A canonical enumeration (a distribution's ``.sets``; see :func:`is_canonical`).
    probs : array_like, shape (S,)
        ``phi`` on ``sets``.
    cells : array_like of int
        The footprint ``F``, distinct labels, relabelled ``cells[i] -> i``.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        The projection's canonical sets ``enumerate_sets(len(F), min(k, len(F)))`` and
        ``phi(V)`` on them.  The row map is cached per ``(m, k, F)``, so repeated footprints
        cost one ``bincount``.  ``check=False`` (internal callers with ``probs`` a float64
        array and ``cells`` ascending ``intp`` labels, e.g. from ``flatnonzero``) skips
        validation.
    """
    entry = _canonical_of(sets) if isinstance(sets, np.ndarray) else None
    if entry is None:
        raise ValueError("sets must be a canonical enumerate_sets array (a distribution's .sets)")
    p, arr = probs, cells
    if check:
        p = np.asarray(probs, dtype=np.float64)
        if p.shape != (sets.shape[0],):
            raise ValueError(f"probs must have shape ({sets.shape[0]},), got {p.shape}")
        arr = np.asarray(cells)
        if arr.ndim != 1 or (arr.size and not np.issubdtype(arr.dtype, np.integer)):
            raise ValueError(f"cells must be a 1-D array of integer labels, got {arr!r}")
        arr = arr.astype(np.intp, copy=False)
        if arr.size and (arr.min() < 0 or arr.max() >= entry.m
                         or np.unique(arr).size != arr.size):
            raise ValueError(f"cells must be distinct labels in [0, {entry.m})")
    idx, f_m, f_k = _canonical_projection(entry.m, entry.k, arr)
    target = _enumeration(f_m, f_k)
    return target.sets, np.bincount(idx, weights=p, minlength=target.sets.shape[0])


# ---------------------------------------------------------------------------------------------
# Likelihoods (eqs. 2, 3, 5, 6)
# ---------------------------------------------------------------------------------------------


# One slice addition of the plan costs about as much as gathering this many table entries
# (measured on numpy 2.x: at m = 64, k = 2 the gather takes 15 us, the plan 113 us; at
# m = 22, k = 4 both take about 85 us).
_GATHER_PER_PLAN_STEP = 200


def _log_sums(sets: np.ndarray, tables: np.ndarray, init: np.ndarray | None = None) -> np.ndarray:
    """``out[c, r] = init[c] + sum_{j in sets[r]} tables[c, j]``, shape ``(C, S)``.

    On a canonical (cached) ``sets`` array the sums follow the recursive structure of the
    enumeration (``_Enumeration.plan``): about ``m k`` contiguous slice additions that touch every
    output once, with no gather.  That costs one numpy call per slice, so where the gather is
    cheaper (few sets, e.g. the 8 x 8 hazard grid at ``k = 2``) the label columns are gathered
    instead, last label first: the plan adds ``tables[c, a_0]`` last, so both give the same bits
    (up to the sign of a zero sum).
    On any other array a padded table is gathered.
    """
    n_col, m = tables.shape
    init = np.zeros(n_col) if init is None else init
    entry = _canonical_of(sets)
    out = np.empty((n_col, sets.shape[0]), dtype=np.float64)
    if entry is not None and entry.m == m:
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


def _joint_log_terms(sets, probs, outcomes, p_other, names):
    """Log-likelihood pieces shared by the detection and survival models.

    ``probs[i, j]`` is the per-element probability of the event (detection / failure),
    ``outcomes[i]`` is True for the event, ``p_other`` the element-free event probability.
    Returns ``(log_zero, ones, S)``: ``log_zero`` (S,) the summed log-likelihood of all
    non-event readings (``None`` if there are none), and ``ones`` (n1, S) the values
    ``log1p(-p_other) + sum_j log1p(-p_ij)`` of each event reading (whose likelihood is
    ``-expm1`` of it).  The constants enter as the value of the empty set, so the recursion of
    :func:`_log_sums` propagates them at no extra cost.
    """
    sets_name, probs_name, _ = names
    entry = _canonical_of(sets) if isinstance(sets, np.ndarray) else None
    arr = sets if entry is not None else _as_sets(sets_name, sets)
    entry = entry or _canonical_of(arr)
    if entry is not None and entry.m != probs.shape[1]:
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
    sums = _log_sums(arr, tables, init)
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
    if not check:
        o = np.asarray(outcome) == 1
        return np.asarray(probs), o, float(p_other), np.ones(o.shape[0], dtype=bool)
    probs_name, outcome_name, p_name, mask_name = names
    p = as_float_array(probs_name, probs, ndim=2)
    check_probability_array(probs_name, p)
    n = p.shape[0]
    o = _check_binary(outcome_name, outcome, n)
    pf = check_scalar(p_name, p_other, low=0.0, high=1.0)
    keep = np.ones(n, dtype=bool) if mask is None else _check_binary(mask_name, mask, n)
    return p, o, pf, keep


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
        Sets of cell labels in ``[0, m)`` padded with ``-1``.  Passing a distribution's ``.sets``
        (a canonical array from :func:`enumerate_sets`) takes a faster path.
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
        :meth:`RFSDistribution.update_log`) when very many readings are combined: the linear
        value can underflow to 0, the log cannot.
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
    if not check and alive is not None:
        raise ValueError("check=False requires alive=None (every robot alive)")
    mu_a, z_a, pfp, alive_a = _prep_joint(mu, z, p_fp, alive, ("mu", "z", "p_fp", "alive"),
                                          check)
    if alive is None:
        log_zero, ones, n_rows = _joint_log_terms(sets, mu_a, z_a, pfp, ("sets", "mu", "z"))
        return _combine(log_zero, ones, n_rows, log)
    if np.any(z_a & ~alive_a):
        raise ValueError("z must be 0 for failed robots (alive=False): P(z=1 | f=1) = 0")
    mu_a = mu_a[alive_a]
    z_a = z_a[alive_a]
    log_zero, ones, n_rows = _joint_log_terms(sets, mu_a, z_a, pfp, ("sets", "mu", "z"))
    return _combine(log_zero, ones, n_rows, log)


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
    a, f_a, pf, _ = _prep_joint(alpha, f, p_f, None, ("alpha", "f", "p_f", "alive"), check)
    log_zero, ones, n_rows = _joint_log_terms(sets, a, f_a, pf, ("sets", "alpha", "f"))
    return _combine(log_zero, ones, n_rows, log)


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
    k = _as_count("max_size", max_size)
    c = _as_count("n_children", n_children)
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

    Notes
    -----
    :meth:`update`, :meth:`update_log` and :meth:`update_local` modify ``probs`` in place (the
    array itself).  Operations that change the cells (:meth:`add_cell`, :meth:`remove_cell`,
    :meth:`split_cell`, :meth:`merge_cells`, :meth:`project`) return a new distribution and
    leave this one unchanged.  Sets whose probability underflows to 0 after astronomically
    unlikely evidence stay at 0 (renormalization every update keeps the rest exact).
    """

    __slots__ = ("sets", "probs", "n_cells", "max_size", "_entry")

    def __init__(self, sets, probs, n_cells: int | None = None):
        arr = _as_sets("sets", sets)
        k = arr.shape[1]
        if n_cells is None:
            if arr.size == 0:
                raise ValueError("n_cells is required when the sets hold no labels (max_size 0)")
            m = int(arr.max()) + 1
        else:
            m = _as_count("n_cells", n_cells)
        _check_rows("sets", arr, m)
        entry = _enumeration(m, k)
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
        self.n_cells = m
        self.max_size = k

    # -- construction -------------------------------------------------------------------------
    @classmethod
    def _from_canonical(cls, n_cells: int, max_size: int, probs: np.ndarray) -> RFSDistribution:
        """Wrap canonical-order ``probs`` without validation (internal)."""
        obj = cls.__new__(cls)
        obj._entry = _enumeration(n_cells, max_size)
        obj.sets = obj._entry.sets
        obj.probs = probs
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
            ``"cardinality"`` (the DESIGN default): uniform over the cardinality ``0..k``, then
            uniform over the sets of each cardinality.  ``"sets"``: uniform over all sets.  An
            array: non-negative weights of each cardinality (normalized), uniform within each.
            Cardinalities with no sets (``n > m``) get no mass; the others are renormalized.
        """
        m = _as_count("n_cells", n_cells)
        k = _as_count("max_size", max_size)
        entry = _enumeration(m, k)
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
        """An exact, independent copy (``probs`` copied; the read-only ``sets`` are shared)."""
        return RFSDistribution._from_canonical(self.n_cells, self.max_size, self.probs.copy())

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
            return self.update(joint_detection_likelihood(self.sets, mu, z, p_fp, alive))
        return self.update_log(joint_detection_likelihood(self.sets, mu, z, p_fp, alive, log=True))

    def update_survival(self, alpha, f, p_f: float) -> float:
        """Bayes update in place with many robots' failure statuses (eqs. 2, 4, 10)."""
        return self.update_log(joint_survival_likelihood(self.sets, alpha, f, p_f, log=True))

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
        return _canonical_projection(self.n_cells, self.max_size, arr)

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
        sets, probs = project_probs(self.sets, self.probs, self._check_labels("cells", cells),
                                    check=False)
        return RFSDistribution._from_canonical(len(cells), sets.shape[1], probs)

    # -- statistics (eq. 14) ------------------------------------------------------------------
    def occupancy(self) -> np.ndarray:
        """``phi(j in X) = sum_{X : j in X} phi(X)`` for every cell, eq. (14), shape ``(m,)``."""
        k = self.max_size
        if k == 0 or self.n_cells == 0:
            return np.zeros(self.n_cells)
        # a distribution's sets are the canonical enumeration of its (m, k)
        return _enumeration(self.n_cells, k).incidence @ self.probs

    def cardinality(self) -> np.ndarray:
        """``P(|X| = n)`` for ``n = 0..max_size``, shape ``(max_size + 1,)`` (Sec. III)."""
        off = _enumeration(self.n_cells, self.max_size).offsets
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
        off = _enumeration(self.n_cells, self.max_size).offsets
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
        entry = _enumeration(new_m, k)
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
        idx = _remap_index(self.sets, table, m - 1, k)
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
        c = _as_count("n_children", n_children)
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
        entry = _enumeration(new_m, k)
        new_sets = entry.sets
        # new label -> old label: l < j stays, j <= l < m-1 -> l+1, children -> j
        table = np.empty(new_m + 1, dtype=np.intp)
        table[:jj] = np.arange(jj)
        table[jj : m - 1] = np.arange(jj + 1, m)
        table[m - 1 : new_m] = jj
        table[new_m] = -1
        old_idx = _remap_index(new_sets, table, m, k, dedup=True)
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
        idx = _remap_index(self.sets, table, new_m, k, dedup=True)
        probs = np.bincount(idx, weights=self.probs, minlength=n_sets(new_m, k))
        return RFSDistribution._from_canonical(new_m, k, probs)
