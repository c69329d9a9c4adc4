"""Argument checks shared by the math core: clear ``ValueError`` messages naming the argument."""

from __future__ import annotations

import numpy as np


def as_float_array(name: str, value, *, ndim: int | None = None, last: int | None = None):
    """Return ``value`` as a float64 array, raising ``ValueError`` naming ``name`` if it is bad.

    Checks the number of dimensions (``ndim``), the size of the last axis (``last``) and that
    every entry is finite.
    """
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array, got {type(value).__name__}") from exc
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"{name} must have {ndim} dimensions, got shape {arr.shape}")
    if last is not None and (arr.ndim == 0 or arr.shape[-1] != last):
        raise ValueError(f"{name} must have last axis of size {last}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return arr


def check_probability_array(name: str, arr: np.ndarray, *, upper_inclusive: bool = True) -> None:
    """Raise ``ValueError`` unless every entry of ``arr`` lies in [0, 1] (or [0, 1))."""
    if arr.size == 0:
        return
    hi = 1.0
    if np.any(arr < 0.0) or np.any(arr > hi) or (not upper_inclusive and np.any(arr >= hi)):
        rng = "[0, 1]" if upper_inclusive else "[0, 1)"
        raise ValueError(f"{name} must lie in {rng}, got values in [{arr.min()}, {arr.max()}]")


def check_scalar(name: str, value, *, low=None, high=None, low_open=False, high_open=False):
    """Return ``value`` as a float after checking it is finite and inside the stated range."""
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a number, got {value!r}") from exc
    if not np.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    bad = (
        (low is not None and (v <= low if low_open else v < low))
        or (high is not None and (v >= high if high_open else v > high))
    )
    if bad:
        lo = "-inf" if low is None else f"{low}"
        hi = "inf" if high is None else f"{high}"
        lb = "(" if low_open or low is None else "["
        rb = ")" if high_open or high is None else "]"
        raise ValueError(f"{name} must lie in {lb}{lo}, {hi}{rb}, got {value!r}")
    return v


def real_array(name: str, value) -> np.ndarray:
    """``value`` as a fresh float64 array if it holds real numbers only, else ``ValueError``.

    Refused: strings (even ones that look like numbers), bytes, bools, complex numbers,
    dicts and sets, object and masked arrays (a mask would be ignored).  Numpy scalars and
    nested lists or tuples of numbers are accepted.
    """
    def bad(what):
        return ValueError(f"{name} must hold real numbers, got {what}")

    if isinstance(value, np.ma.MaskedArray):
        raise bad("a masked array (its mask would be ignored)")
    stack = [value]
    while stack:  # bools and strings hide inside lists: np.asarray would convert them
        v = stack.pop()
        if isinstance(v, (str, bytes, bool, np.bool_, dict, set, frozenset)):
            raise bad(f"{type(v).__name__} {v!r}"[:120])
        if isinstance(v, (list, tuple)):
            stack.extend(v)
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise bad(type(value).__name__) from exc
    if arr.dtype.kind not in "iuf":
        raise bad(f"dtype {arr.dtype}")
    return np.array(arr, dtype=np.float64)
