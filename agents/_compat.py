"""The flat module paths of agents 0.1 (``agents.learned_features``, ...), kept as aliases of
the modules that replaced them, with a ``DeprecationWarning`` on import."""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings

#: old module (under ``agents.``) -> the module that holds it now
MOVED = {"learned_features": "learned.features", "learned_net": "learned.net",
         "learned_rl": "learned.rl"}
_PKG = __name__.rpartition(".")[0]


class _AliasLoader(importlib.abc.Loader):
    def __init__(self, target: str) -> None:
        self.target = target

    def create_module(self, spec):
        warnings.warn(f"{spec.name} moved to {self.target}; the old path will be removed",
                      DeprecationWarning, stacklevel=3)
        module = importlib.import_module(self.target)
        sys.modules[spec.name] = module
        return module

    def exec_module(self, module) -> None:  # the target module is already executed
        pass


class _MovedFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path=None, target=None):
        parent, _, leaf = fullname.rpartition(".")
        if parent != _PKG or leaf not in MOVED:
            return None
        return importlib.util.spec_from_loader(fullname, _AliasLoader(f"{_PKG}.{MOVED[leaf]}"))


def install() -> None:
    """Put the alias finder on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _MovedFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, _MovedFinder())
