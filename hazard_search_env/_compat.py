"""The flat module paths of hazard-search 0.1 (``hazard_search_env.factored``, ...), kept as
aliases of the modules that replaced them, with a ``DeprecationWarning`` on import."""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings

#: old module (under ``hazard_search_env.``) -> the module that holds it now
MOVED = {
    "_stamps": "core._stamps", "_validation": "core._validation", "config": "core.config",
    "models": "core.models", "likelihood": "core.likelihood", "sets": "core.sets",
    "world": "core.world", "comms": "core.comms", "control": "core.control",
    "metrics": "core.metrics", "limits": "core.limits", "grids": "core.grids",
    "belief": "beliefs.protocol", "estimator": "beliefs.exact.belief",
    "rfs": "beliefs.exact.rfs", "quadtree": "beliefs.exact.quadtree",
    "footprint": "beliefs.exact.footprint", "mi": "beliefs.exact.mi",
    "cliques": "beliefs.exact.cliques", "information": "beliefs.exact.information",
    "exact_sums": "beliefs.exact.exact_sums", "factored": "beliefs.factored.belief",
    "factored_mi": "beliefs.factored.information", "factored_tc": "beliefs.factored.tc",
    "factored_tc_bound": "beliefs.factored.tc_bound", "gym_env": "env.gym_env",
    "observation": "env.observation", "views": "env.views", "rendering": "env.rendering",
}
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


class MovedFinder(importlib.abc.MetaPathFinder):
    """Finds ``package.OLD`` for each ``OLD -> NEW`` of ``moved`` as ``package.NEW``."""

    def __init__(self, package: str, moved: dict[str, str]) -> None:
        self.package = package
        self.moved = dict(moved)

    def find_spec(self, fullname, path=None, target=None):
        parent, _, leaf = fullname.rpartition(".")
        if parent != self.package or leaf not in self.moved:
            return None
        return importlib.util.spec_from_loader(
            fullname, _AliasLoader(f"{self.package}.{self.moved[leaf]}"))


def install_aliases(package: str, moved: dict[str, str]) -> None:
    """Keep ``package``'s moved module paths importable (once per package)."""
    if not any(isinstance(f, MovedFinder) and f.package == package for f in sys.meta_path):
        sys.meta_path.insert(0, MovedFinder(package, moved))


def install() -> None:
    """The aliases of this package's 0.1 module paths."""
    install_aliases(_PKG, MOVED)
