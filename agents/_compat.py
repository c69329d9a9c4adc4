"""The flat module paths of agents 0.1 (``agents.learned_features``, ...), kept as aliases of
the modules that replaced them, with a ``DeprecationWarning`` on import."""

from __future__ import annotations

from hazard_search_env._compat import install_aliases

#: old module (under ``agents.``) -> the module that holds it now
MOVED = {"learned_features": "learned.features", "learned_net": "learned.net",
         "learned_rl": "learned.rl"}


def install() -> None:
    """Put the alias finder on ``sys.meta_path`` (once)."""
    install_aliases(__name__.rpartition(".")[0], MOVED)
