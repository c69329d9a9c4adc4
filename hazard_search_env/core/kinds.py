"""The registry of belief kinds: each kind is one :class:`BeliefKind` object.

A kind brings everything the config, the env and the limits need to know about it: how to
build a belief and the memo its env shares, its field limits and memory estimate, its own
config checks, and its information dispatch (the whole team's rewards in one call).  The
config and the env look the kind up by ``config.belief`` and use only this object; nothing
outside a kind's folder tests the kind's name.

Adding a kind: a folder under ``beliefs/`` with a ``kind.py`` that calls :func:`register`, and
one import line in ``beliefs/__init__.py`` (the package imports ``beliefs`` on import, so the
kinds are registered before any config is built).  The builders are named as ``"module:attribute"``
strings and imported on first use, so this module (the core) never imports the beliefs.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

__all__ = ["BeliefKind", "register", "get", "names"]


def _resolve(ref: str):
    module, _, attr = ref.partition(":")
    return getattr(importlib.import_module(module), attr)


@dataclass(frozen=True)
class BeliefKind:
    """One belief kind.

    Attributes
    ----------
    name : str
        The value of ``config.belief``.
    summary : str
        One line for help texts and errors.
    belief : str
        ``"module:Class"``: the belief, built as ``Class(config, memo)``.
    memo : str
        ``"module:Class"``: the memo an env's beliefs share, built without arguments.
    field_limits : dict
        Upper bound (inclusive) of every size-like config field (``core.limits``).
    memory_estimate : callable
        ``config -> {part: bytes, ..., "total": bytes}``, an upper estimate of what an env of
        ``config`` allocates.
    part_fields : dict
        The config fields behind each part of the estimate (the over-budget message names them).
    budget_hint : str
        What to do when over budget, for this kind.
    check_config : callable or None
        ``(config, limits) -> None``: the kind's own field checks (raise ``ValueError``).
    team_information : str or None
        ``"module:function"``: ``(beliefs, q) -> (n,)`` the rewards' ``I[X; z_i]`` of all robots
        in one call; ``None``: one :meth:`Belief.information` call per robot.
    prefetch_rows : bool
        Whether the env asks one belief per grid for the step's model rows before the rewards
        (the exact belief's shared memo computes them in one call per grid).
    batch_invariant : bool
        Whether ``batch_invariant=True`` is supported.
    """

    name: str
    summary: str
    belief: str
    memo: str
    field_limits: dict[str, float]
    memory_estimate: Callable[[Any], dict[str, int]]
    part_fields: dict[str, tuple[str, ...]]
    budget_hint: str = ""
    check_config: Callable[[Any, dict], None] | None = None
    team_information: str | None = None
    prefetch_rows: bool = False
    batch_invariant: bool = False
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    def _get(self, key: str, ref: str):
        obj = self._cache.get(key)
        if obj is None:
            obj = self._cache[key] = _resolve(ref)
        return obj

    def new_memo(self):
        """A fresh memo for the beliefs of one env."""
        return self._get("memo", self.memo)()

    def new_belief(self, config, memo):
        """A prior belief of this kind for ``config`` sharing ``memo``."""
        return self._get("belief", self.belief)(config, memo)

    def team_informations(self, beliefs, q):
        """``I[X; z_i]`` of robot ``i`` at ``q[i]`` under ``beliefs[i]``, ``(n,)``."""
        import numpy as np

        if self.team_information is not None:
            return self._get("team", self.team_information)(beliefs, q)
        return np.array([b.information(q[i]) for i, b in enumerate(beliefs)])


_KINDS: dict[str, BeliefKind] = {}


def register(kind: BeliefKind) -> BeliefKind:
    """Add ``kind`` to the registry (a name registers once)."""
    if kind.name in _KINDS and _KINDS[kind.name] is not kind:
        raise ValueError(f"belief kind {kind.name!r} is registered already")
    _KINDS[kind.name] = kind
    return kind


def names() -> tuple[str, ...]:
    """The registered kinds, in registration order."""
    return tuple(_KINDS)


def get(name) -> BeliefKind:
    """The kind called ``name``; a ``ValueError`` listing the kinds otherwise."""
    kind = _KINDS.get(name) if isinstance(name, str) else None
    if kind is None:
        raise ValueError(f"belief must be one of {tuple(_KINDS)}, got {name!r}")
    return kind

