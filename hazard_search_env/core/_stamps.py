"""Version stamps: one process-wide counter for every stateful object that versions its state."""

from __future__ import annotations

import itertools

__all__ = ["new_stamp"]

_STAMPS = itertools.count(1)


def new_stamp() -> int:
    """A fresh integer for a newly created or just mutated state.

    Drawing every version from one counter means no two states share a version within a process,
    even across objects (a replaced distribution never reuses an old number), so a cache keyed
    on a version is never stale.  Such caches are dropped when pickled: another process counts
    on its own.
    """
    return next(_STAMPS)
