"""Set arrays of the array API and their projection onto a clique's footprint (eq. 13).

The mutual-information functions take any ``(S, k)`` integer array of cell labels padded with
``-1`` (rows in any order, labels in any order within a row) with probabilities ``(S,)``.  This
module validates them and projects them onto the labels a clique can see (Theorem 1, eq. 13),
aggregating the probabilities of sets that coincide on the footprint and dropping the projected
sets of zero probability.  Unlike :func:`~hazard_search_env.sets.project_probs`, which maps a
canonical enumeration through a cached row map, it works on arbitrary rows by ranking them in
the combinatorial number system of the footprint.

References
----------
P. Dames, M. Schwager, V. Kumar, D. Rus, "A Decentralized Control Policy for Adaptive Information
Gathering in Hazardous Environments", IEEE CDC 2012: eq. (13), Theorem 1, eq. (18).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from math import comb

import numpy as np

from hazard_search_env.core._validation import as_float_array

_PROB_TOL = 1e-6


@dataclass(frozen=True, eq=False)
class ProjectedSets:
    """A distribution projected onto a label subset (eq. 13).

    ``labels`` are the kept global labels ``(L,)``; ``sets`` are ``(G, k')`` *local* indices into
    ``labels`` padded with ``-1``, one row per distinct projected set with positive probability;
    ``probs`` are their aggregated probabilities ``(G,)``.
    """

    labels: np.ndarray
    sets: np.ndarray
    probs: np.ndarray


def check_sets(name: str, sets, n_labels: int) -> np.ndarray:
    arr = np.asarray(sets)
    if arr.ndim != 2:
        raise ValueError(f"{name} must be a 2-D (S, k) label array, got shape {arr.shape}")
    if arr.dtype.kind not in "iu":
        if arr.dtype.kind == "b" or arr.dtype.kind not in "f" and arr.size:
            raise ValueError(f"{name} must hold integer labels, got dtype {arr.dtype}")
        if arr.size and (not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr))):
            raise ValueError(f"{name} must hold integer labels (finite, integral values)")
    arr = arr.astype(np.intp, copy=False)
    if arr.size and (arr.min() < -1 or arr.max() >= n_labels):
        raise ValueError(
            f"{name} labels must lie in [-1, {n_labels - 1}] (-1 pads), "
            f"got values in [{arr.min()}, {arr.max()}]"
        )
    return arr


def check_probs(name: str, probs, n_sets: int) -> np.ndarray:
    p = as_float_array(name, probs, ndim=1)
    if p.shape[0] != n_sets:
        raise ValueError(f"{name} must have one entry per set ({n_sets}), got {p.shape[0]}")
    if np.any(p < 0.0):
        raise ValueError(f"{name} must be nonnegative")
    total = p.sum()
    if abs(total - 1.0) > _PROB_TOL:
        raise ValueError(f"{name} must sum to 1 (within {_PROB_TOL}), got {total!r}")
    return p / total


def project_sets(name: str, sets: np.ndarray, probs: np.ndarray, active: np.ndarray
                 ) -> ProjectedSets:
    """Project ``(S, k)`` sets onto the labels where ``active`` is True, aggregating ``probs``.

    Eq. (13): ``phi(V) = sum_{X : X cap F = V} phi(X)``.  A projected set ``c_0 < ... < c_{r-1}``
    of local labels is ranked by the combinatorial number system,
    ``offset(r) + sum_t C(c_t, t + 1)``, a dense index over all sets of at most ``r_max`` of the
    ``L`` kept labels, so aggregation is one ``bincount`` (no sort).  Rows whose kept labels are
    not ascending are sorted first; a repeated kept label raises.  Projected sets with zero
    probability are dropped: they contribute nothing.
    """
    labels = np.flatnonzero(active)
    n_kept = labels.size
    k = sets.shape[1]
    if n_kept == 0 or k == 0:  # everything projects onto the empty set
        return ProjectedSets(labels, np.zeros((1, 0), dtype=np.intp), np.ones(1))
    loc = np.full(active.shape[0] + 1, -1, dtype=np.intp)  # loc[-1] == -1 keeps the padding
    loc[labels] = np.arange(n_kept)
    ncol = k + 1
    table = _rank_table(n_kept, k)  # table[(c + 1) * ncol + p] = C(c, p), row c = -1 all zero
    n_sets = sets.shape[0]
    # column loops over the (few) slots of contiguous (k, S) arrays, in place where possible
    local = loc[sets.T]
    count = np.zeros(n_sets, dtype=np.intp)
    rank = np.zeros(n_sets, dtype=np.int64)
    last = np.full(n_sets, -1, dtype=np.intp)
    idx = np.empty(n_sets, dtype=np.intp)
    valid = np.empty(n_sets, dtype=bool)
    bad = np.empty(n_sets, dtype=bool)
    unsorted = False
    for t in range(k):
        col = local[t]
        np.greater_equal(col, 0, out=valid)
        if t:
            np.less_equal(col, last, out=bad)
            bad &= valid
            if bad.any():
                unsorted = True
                break
        np.add(col, 1, out=idx)
        idx *= ncol
        idx += count
        idx += 1
        rank += table[idx]
        count += valid
        if t + 1 < k:
            np.copyto(last, col, where=valid)
    if unsorted:
        return project_sets(name, _sorted_rows(name, sets), probs, active)
    width = int(count.max())
    if width == 0:
        return ProjectedSets(labels, np.zeros((1, 0), dtype=np.intp), np.ones(1))
    sizes = [comb(n_kept, j) for j in range(width + 1)]
    n_ranks = sum(sizes)
    if n_ranks > max(16 * sets.shape[0], 1 << 16):
        return _project_rows(labels, local.T, count, probs, width)
    rank += np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)[count]
    dense = np.bincount(rank, weights=probs, minlength=n_ranks)
    kept = np.flatnonzero(dense > 0.0)
    rep = np.empty(n_ranks, dtype=np.intp)
    rep[rank] = np.arange(rank.size)  # any member of each group represents it
    return ProjectedSets(labels, _compact(local[:, rep[kept]].T, width), dense[kept])


# memoized: a pure function of its arguments (the table is read-only)
@lru_cache(maxsize=64)
def _rank_table(n_labels: int, k: int) -> np.ndarray:
    """Flat ``C(c, p)`` for ``c = -1 .. n_labels - 1`` (``c = -1`` gives 0), ``p = 0 .. k``."""
    table = np.zeros((n_labels + 1, k + 1), dtype=np.int64)
    for c in range(n_labels):
        for p in range(1, k + 1):
            table[c + 1, p] = comb(c, p)
    table = table.ravel()
    table.flags.writeable = False
    return table


def _sorted_rows(name: str, sets: np.ndarray) -> np.ndarray:
    """Rows with labels ascending and ``-1`` padding at the end; ``ValueError`` on repeats."""
    big = np.iinfo(np.intp).max
    srt = np.sort(np.where(sets < 0, big, sets), axis=1)
    if np.any((srt[:, 1:] == srt[:, :-1]) & (srt[:, 1:] != big)):
        raise ValueError(f"{name}: a set repeats a label")
    srt[srt == big] = -1
    return srt


def _compact(local: np.ndarray, width: int) -> np.ndarray:
    """Move the kept (``>= 0``) labels of each row to the front, in order; ``-1`` padded."""
    out = np.full((local.shape[0], width), -1, dtype=np.intp)
    count = np.zeros(local.shape[0], dtype=np.intp)
    rows = np.arange(local.shape[0])
    for t in range(local.shape[1]):
        col = local[:, t]
        valid = col >= 0
        out[rows[valid], count[valid]] = col[valid]
        count += valid
    return out


def _project_rows(labels, local, count, probs, width) -> ProjectedSets:
    """:func:`project_sets` when the rank space is too large: ``np.unique`` over compacted rows."""
    rows, inverse = np.unique(_compact(local, width), axis=0, return_inverse=True)
    agg = np.bincount(inverse.reshape(-1), weights=probs, minlength=rows.shape[0])
    keep = agg > 0.0
    return ProjectedSets(labels, np.ascontiguousarray(rows[keep]), agg[keep])


def reproject(proj: ProjectedSets, active: np.ndarray) -> ProjectedSets:
    """Project an already projected distribution further; labels stay local to the parent."""
    sub = project_sets("sets", proj.sets, proj.probs, active)
    return ProjectedSets(sub.labels, sub.sets, sub.probs)

