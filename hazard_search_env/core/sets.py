"""Finite sets of cell labels: enumeration, ranking, relabelling and projection (eqs. 13, 24).

A random finite set (RFS) ``X`` over ``m`` cells with at most ``k`` elements is one of the
``S = sum_{j <= k} C(m, j)`` subsets of the labels ``0 .. m-1`` with ``|X| <= k`` (eq. 24).  All
``S`` sets are stored as an integer array ``sets`` of shape ``(S, k)`` (labels ascending in a
row, ``-1`` padding at the end).  Rows are in the *canonical order* of :func:`enumerate_sets`: by
size, then lexicographically.  :func:`set_index` ranks any such row in that order (the
combinatorial number system), which is how every change of the label set (add / remove / split /
merge cells, projection onto a footprint) is remapped without a Python loop over sets.

Because ``-1`` pads, a lookup table of length ``m + 1`` whose last entry is the neutral element
(0 for sums of logs) gives ``table[sets]`` without masking.

A set array is *canonical* for ``m`` cells when it equals ``enumerate_sets(m, k)`` **by value**
(:func:`is_canonical`); the cached array itself is recognized first, at no cost, and an equal
copy takes exactly the same code paths, so results never depend on which object is passed.

References
----------
P. Dames, M. Schwager, V. Kumar, D. Rus, "A Decentralized Control Policy for Adaptive Information
Gathering in Hazardous Environments", IEEE CDC 2012: eqs. (13), (24), Theorem 1, Alg. 3 and 4.
"""

from __future__ import annotations

import weakref
from collections import OrderedDict
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from math import comb

import numpy as np
import scipy.sparse

from hazard_search_env.core._validation import check_scalar

__all__ = [
    "enumerate_sets",
    "n_sets",
    "set_index",
    "size_offsets",
    "is_canonical",
    "project_probs",
]

# ---------------------------------------------------------------------------------------------
# Enumeration and ranking
# ---------------------------------------------------------------------------------------------


def as_count(name: str, value) -> int:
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
    m = as_count("n_cells", n_cells)
    k = as_count("max_size", max_size)
    return sum(comb(m, j) for j in range(k + 1))


def size_offsets(n_cells: int, max_size: int) -> np.ndarray:
    """Row offsets of each cardinality in canonical order, shape ``(max_size + 2,)``.

    Sets of size ``s`` occupy rows ``offsets[s]:offsets[s + 1]`` of :func:`enumerate_sets`.
    """
    return get_enumeration(as_count("n_cells", n_cells), as_count("max_size", max_size)).offsets


# Row maps of an enumeration's projections (eq. 13) are kept on the enumeration, first in,
# first out, bounded in bytes per enumeration.  A robot's footprint changes only when it crosses
# a cell boundary, so the same few maps serve many steps.
PROJECTIONS_MAX_BYTES = 64 * 2**20


@dataclass(frozen=True)
class Enumeration:
    """Canonical enumeration of ``(m, k)`` and its recursive structure.

    In canonical order the sets of size ``d`` are, for each first label ``a = 0..m-1``, ``{a}``
    joined with the sets of size ``d - 1`` whose labels all exceed ``a`` -- the last
    ``C(m - 1 - a, d - 1)`` rows of the size ``d - 1`` block.  So each block is ``m``
    contiguous suffixes of the previous block, each with one label in front.  ``plan`` lists
    these copies as ``(a, src_lo, src_hi, dst_lo, dst_hi)`` row ranges; the enumeration itself
    and the per-set sums of :func:`~hazard_search_env.core.likelihood._log_sums` are built from it
    with contiguous slices only.

    ``projections`` holds the row maps of :meth:`projection`, which derive from this
    enumeration alone (keyed by the footprint's labels).
    """

    m: int
    k: int
    sets: np.ndarray
    offsets: np.ndarray
    sizes: np.ndarray
    plan: tuple
    projections: OrderedDict = field(default_factory=OrderedDict, compare=False, repr=False)

    @cached_property
    def columns(self) -> np.ndarray:
        """``sets.T``, contiguous: the label columns that ``_log_sums`` gathers (built on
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

    def projection(self, cells: np.ndarray) -> tuple[np.ndarray, int, int]:
        """``(idx, f_m, f_k)``: the row of each ``sets[r] ∩ cells`` in
        ``enumerate_sets(f_m, f_k)`` after relabelling ``cells[i] -> i`` (eq. 13).

        ``cells`` must be checked distinct labels in ``[0, m)``.  The map is cached on the
        enumeration and **read-only**.
        """
        key = np.asarray(cells, dtype=np.intp).tobytes()
        hit = self.projections.get(key)
        if hit is not None:
            return hit
        idx, f_m, f_k = _projection_rows(self.sets, self.m, self.k, cells)
        idx.setflags(write=False)
        hit = (idx, f_m, f_k)
        self.projections[key] = hit
        total = sum(v[0].nbytes for v in self.projections.values())
        while total > PROJECTIONS_MAX_BYTES and len(self.projections) > 1:
            _, old = self.projections.popitem(last=False)
            total -= old[0].nbytes
        return hit

    @property
    def nbytes(self) -> int:
        """Bytes held by the arrays built so far, projections included (what the cache budget
        counts)."""
        arrays = [self.sets, self.sizes]
        if "columns" in self.__dict__:
            arrays.append(self.columns)
        if "incidence" in self.__dict__:
            inc = self.incidence
            arrays += [inc.data, inc.indices, inc.indptr]
        arrays += [v[0] for v in self.projections.values()]
        return sum(a.nbytes for a in arrays)


# Enumerations are memoized by value: an enumeration is a pure function of ``(m, k)``, so the
# memo only saves time and never changes a result.  A strong LRU bounded in bytes, plus a weak
# map that returns the same object for as long as any distribution holds it (so a live
# distribution's ``sets`` stays the cached array after an LRU eviction, which keeps the
# by-value canonical test of :func:`canonical_entry` at its free identity shortcut).
_CACHE: OrderedDict = OrderedDict()
CACHE_MAX_BYTES = 256 * 2**20
_ALIVE_BY_KEY: weakref.WeakValueDictionary = weakref.WeakValueDictionary()


def get_enumeration(m: int, k: int) -> Enumeration:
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
    entry = Enumeration(m, k, sets, offsets, sizes, tuple(plan))
    _ALIVE_BY_KEY[key] = entry
    _remember(entry)
    return entry


def _remember(entry: Enumeration) -> None:
    """Put ``entry`` in the LRU cache and evict the oldest entries beyond the byte budget."""
    _CACHE[(entry.m, entry.k)] = entry
    _CACHE.move_to_end((entry.m, entry.k))
    total = sum(e.nbytes for e in _CACHE.values())
    while total > CACHE_MAX_BYTES and len(_CACHE) > 1:
        _, old = _CACHE.popitem(last=False)
        total -= old.nbytes


@lru_cache(maxsize=1024)
def _count(m: int, k: int) -> int:
    """``n_sets(m, k)`` for checked ints (memoized: a pure function of its arguments)."""
    return sum(comb(m, j) for j in range(k + 1))


@lru_cache(maxsize=1024)
def cells_for(n_rows: int, k: int) -> int | None:
    """The number of cells ``m`` with ``n_sets(m, k) == n_rows``, or ``None``.

    Unique for ``k >= 1`` (``n_sets`` grows strictly with ``m``, and ``n_sets(m, k) >= m + 1``
    bounds the bisection); for ``k = 0`` every ``m`` has one set, and 0 is returned for
    ``n_rows == 1``.
    """
    if k == 0:
        return 0 if n_rows == 1 else None
    lo, hi = 0, max(n_rows - 1, 0)
    while lo < hi:
        mid = (lo + hi) // 2
        if sum(comb(mid, j) for j in range(k + 1)) < n_rows:
            lo = mid + 1
        else:
            hi = mid
    return lo if sum(comb(lo, j) for j in range(k + 1)) == n_rows else None


def canonical_entry(sets, n_cells: int) -> Enumeration | None:
    """The enumeration of ``(n_cells, k)`` if ``sets`` equals it by value, else ``None``.

    ``sets`` is canonical iff it *is* the cached array (free) or it is an integer array of the
    same shape with the same values (one ``array_equal``).  An enumeration is only built when
    the shape matches, so a foreign array never triggers a large build.
    """
    if not isinstance(sets, np.ndarray) or sets.ndim != 2:
        return None
    key = (n_cells, sets.shape[1])
    entry = _CACHE.get(key)
    if entry is None:
        entry = _ALIVE_BY_KEY.get(key)
    if entry is not None and sets is entry.sets:
        return entry
    if sets.dtype.kind not in "iu" or sets.shape[0] != _count(*key):
        return None
    if entry is None:
        entry = get_enumeration(*key)
    return entry if np.array_equal(sets, entry.sets) else None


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
    return get_enumeration(as_count("n_cells", n_cells), as_count("max_size", max_size)).sets


def _binomial_table(m: int, k: int) -> np.ndarray:
    """``B[n, r] = C(n, r)`` for ``0 <= n <= m``, ``0 <= r <= k``; column ``k + 1`` is zero."""
    table = np.zeros((m + 1, k + 2), dtype=np.int64)
    for n in range(m + 1):
        for r in range(min(n, k) + 1):
            table[n, r] = comb(n, r)
    return table


def check_rows(name: str, sets: np.ndarray, n_cells: int) -> None:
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


def as_sets(name: str, sets, max_size: int | None = None) -> np.ndarray:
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
    m = as_count("n_cells", n_cells)
    k = as_count("max_size", max_size)
    arr = as_sets("sets", sets, k)
    if check:
        check_rows("sets", arr, m)
    entry = get_enumeration(m, k)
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


def remap_index(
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

def _projection_rows(sets: np.ndarray, m: int, k: int, cells: np.ndarray):
    """``(idx, f_m, f_k)``: the row of each ``sets[r] ∩ cells`` after ``cells[i] -> i``."""
    f_m = cells.size
    f_k = min(k, f_m)
    table = np.full(m + 1, -1, dtype=np.intp)
    table[cells] = np.arange(f_m, dtype=np.intp)
    return remap_index(sets, table, f_m, f_k), f_m, f_k


def _check_cells(cells, m: int | None) -> np.ndarray:
    """``cells`` as distinct ``intp`` labels in ``[0, m)`` (``m = None``: no upper bound)."""
    arr = np.asarray(cells)
    if arr.ndim != 1 or (arr.size and not np.issubdtype(arr.dtype, np.integer)):
        raise ValueError(f"cells must be a 1-D array of integer labels, got {arr!r}")
    arr = arr.astype(np.intp, copy=False)
    hi = np.inf if m is None else m
    if arr.size and (arr.min() < 0 or arr.max() >= hi or np.unique(arr).size != arr.size):
        raise ValueError(f"cells must be distinct labels in [0, {hi})")
    return arr


def _entry_of(sets) -> Enumeration | None:
    """The enumeration that ``sets`` equals by value, its number of cells inferred from the
    shape (:func:`cells_for`); ``None`` if ``sets`` is not canonical.  For ``k = 0`` (one
    empty set, whatever ``m``) the enumeration of 0 cells is returned."""
    if not isinstance(sets, np.ndarray) or sets.ndim != 2:
        return None
    m = cells_for(sets.shape[0], sets.shape[1])
    return None if m is None else canonical_entry(sets, m)


def is_canonical(sets, n_cells: int | None = None) -> bool:
    """Whether ``sets`` equals ``enumerate_sets(n_cells, k)`` by value (``k = sets.shape[1]``).

    Parameters
    ----------
    sets : object
        A candidate set array (a distribution's ``.sets`` or any copy of it is canonical).
    n_cells : int, optional
        The number of cells ``m``.  By default it is inferred from the number of rows
        (``n_sets(m, k)`` grows strictly with ``m`` for ``k >= 1``); for ``k = 0`` the single
        empty set is canonical for every ``m``.

    Returns
    -------
    bool
        ``True`` for the cached array itself (no work) and for an equal integer array of the
        same shape (one ``array_equal``); object identity never changes the answer.
    """
    if n_cells is None:
        return _entry_of(sets) is not None
    return canonical_entry(sets, as_count("n_cells", n_cells)) is not None


def project_entry(entry: Enumeration, probs: np.ndarray, cells: np.ndarray):
    """:func:`project_probs` on an enumeration, ``probs`` float64 and ``cells`` checked."""
    idx, f_m, f_k = entry.projection(cells)
    target = get_enumeration(f_m, f_k)
    return target.sets, np.bincount(idx, weights=probs, minlength=target.sets.shape[0])


def project_probs(
    sets: np.ndarray, probs, cells, *, check: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """The marginal on a footprint, eq. (13): ``phi(V) = sum_{X : X ∩ F = V} phi(X)``.

    Parameters
    ----------
    sets : numpy.ndarray
        A canonical enumeration (a distribution's ``.sets`` or an equal array; see
        :func:`is_canonical`).
    probs : array_like, shape (S,)
        ``phi`` on ``sets``.
    cells : array_like of int
        The footprint ``F``, distinct labels, relabelled ``cells[i] -> i``.
    check : bool
        Validate ``probs`` and ``cells`` (default).  ``check=False`` (internal callers with
        ``probs`` a float64 array and ``cells`` ascending ``intp`` labels, e.g. from
        ``flatnonzero``) skips it.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        The projection's canonical sets ``enumerate_sets(len(F), min(k, len(F)))`` and
        ``phi(V)`` on them.  The row map is cached on the enumeration, per ``F``, so repeated
        footprints cost one ``bincount``.

    Notes
    -----
    The number of cells ``m`` is inferred from the shape of ``sets``.  With ``k = 0`` it is not
    determined (one empty set for any ``m``); ``cells`` are then only checked to be distinct
    non-negative labels.
    """
    entry = _entry_of(sets)
    if entry is None:
        raise ValueError("sets must be a canonical enumerate_sets array (a distribution's .sets)")
    p, arr = probs, cells
    if check:
        p = np.asarray(probs, dtype=np.float64)
        if p.shape != (sets.shape[0],):
            raise ValueError(f"probs must have shape ({sets.shape[0]},), got {p.shape}")
        arr = _check_cells(cells, entry.m if entry.k else None)
    if entry.k == 0 and np.size(arr):  # any m: use the enumeration that holds every label
        entry = get_enumeration(int(np.max(arr)) + 1, 0)
    return project_entry(entry, p, arr)
