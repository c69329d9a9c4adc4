"""The shape of ``agents/`` and ``baselines/``: no import cycle, agents never import the scripts,
every module imports in a fresh interpreter in either order, modules stay short, and the policy
registry is the one place a kind is chosen."""

from __future__ import annotations

import ast
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("agents", "baselines")
MAX_LINES = 700


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for f in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(f.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = f
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """Every module ``name`` imports, at the top or inside a function (a lazy import still
    closes a cycle), resolved to the longest known module name."""
    is_pkg = path.name == "__init__.py"
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".")
                base = base if is_pkg else base[:-1]
                base = base[:len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            found.add(mod)
            found.update(f"{mod}.{a.name}" for a in node.names)  # from pkg import module
    out = set()
    for m in found:
        while m and m not in MODULES and "." in m:
            m = m.rpartition(".")[0]
        if m in MODULES and m != name:
            out.add(m)
        elif m.split(".")[0] in ("hazard_search_env",):
            out.add("hazard_search_env")
    return out


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _package_edges(graph):
    """Edges between modules, ignoring a package's ``__init__`` importing its own modules and a
    module importing its package's ``__init__`` (the package runs first either way)."""
    out = {}
    for v, ws in graph.items():
        out[v] = {w for w in ws if not (w.startswith(v + ".") or v.startswith(w + "."))}
    return out


def test_the_import_parser_sees_known_edges():
    assert "baselines.common" in GRAPH["baselines.evaluate"]
    assert "agents.registry" in GRAPH["baselines.common"]
    assert "agents.vec_env" in GRAPH["agents.subproc"]  # a lazy import inside a function
    assert "agents.learned.features" in GRAPH["agents.learned.policy"]  # relative, one level up
    assert "agents.base" in GRAPH["agents.learned.policy"]  # relative, two levels up
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycle_in_agents_and_baselines():
    assert _cycles(_package_edges(GRAPH)) == []


def test_agents_never_import_baselines_even_lazily():
    bad = {v: sorted(w for w in ws if w.startswith("baselines")) for v, ws in GRAPH.items()
           if v.startswith("agents")}
    assert {v: ws for v, ws in bad.items() if ws} == {}


def test_every_package_init_says_what_it_holds_and_may_import():
    for pkg in ("agents", "agents.learned", "baselines"):
        doc = ast.get_docstring(ast.parse(MODULES[pkg].read_text())) or ""
        assert "import" in doc and len(doc.splitlines()) >= 3, pkg


def test_modules_are_at_most_700_lines():
    long = {n: len(p.read_text().splitlines()) for n, p in MODULES.items()}
    assert {n: k for n, k in long.items() if k > MAX_LINES} == {}


def _import_all(order: list[str]) -> subprocess.CompletedProcess:
    code = ("import importlib, sys, warnings\n"
            "warnings.simplefilter('error', DeprecationWarning)\n"
            f"for m in {order!r}:\n"
            "    importlib.import_module(m)\n"
            "print('ok', len(sys.modules))\n")
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)


@pytest.mark.parametrize("order", ["forward", "reverse"])
def test_every_module_imports_in_a_fresh_interpreter_in_either_order(order):
    """Without a cycle the order cannot matter; this runs it.  The new paths raise no
    ``DeprecationWarning`` (an internal import of an old path would)."""
    names = sorted(MODULES)
    if order == "reverse":
        names = names[::-1]
    out = _import_all(names)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.startswith("ok")


def test_building_a_heuristic_imports_neither_the_scripts_nor_torch():
    code = ("import sys\n"
            "from agents.registry import make_policy\n"
            "for spec in ('random', 'lawnmower:2', 'mi_gradient:sn'):\n"
            "    make_policy(spec)\n"
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('baselines', 'torch', 'stable_baselines3', 'ray'))\n"
            "print(bad)\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.strip() == "[]"


# ---- the registry --------------------------------------------------------------------------
def test_baselines_common_re_exports_the_registry_objects():
    import baselines.common as common
    from agents import registry

    for name in ("make_policy", "check_policy_spec", "policy_specs_help", "POLICY_SPECS"):
        assert getattr(common, name) is getattr(registry, name), name


def test_registering_a_kind_is_one_entry():
    import numpy as np

    from agents import registry

    class Still:
        name = "still"

        def reset(self, seed=None):
            pass

        def act(self, views, observations):
            return {a: np.zeros(2, np.float32) for a in observations}

    kind = registry.PolicyKind("still_test", "still_test[:ANY]", "never moves",
                               build=lambda param, spec: Still())
    registry.register_policy(kind)
    try:
        assert isinstance(registry.make_policy("still_test:x"), Still)
        assert registry.POLICY_SPECS["still_test[:ANY]"] == "never moves"
        assert "still_test[:ANY]" in registry.policy_specs_help()
        assert list(registry.POLICY_SPECS)[-1] == registry.USER_SPEC[0]  # user spec stays last
        registry.check_policy_spec("still_test")  # no check: builds and drops it
        with pytest.raises(ValueError, match="already registered"):
            registry.register_policy(kind)
    finally:
        registry.POLICY_KINDS.pop("still_test")
        registry.POLICY_SPECS.pop("still_test[:ANY]")
    with pytest.raises(ValueError, match="unknown policy 'still_test'"):
        registry.make_policy("still_test")


def test_parse_spec_and_bad_specs():
    from agents.registry import make_policy, parse_spec

    assert parse_spec("ppo:models/x:y") == ("ppo", "models/x:y")
    assert parse_spec("random") == ("random", "")
    with pytest.raises(ValueError, match="is a string"):
        parse_spec(3)
    with pytest.raises(ValueError, match="takes no parameter"):
        make_policy("random:3")
    with pytest.raises(ValueError, match="finite"):
        make_policy("lawnmower:inf")


@pytest.mark.parametrize(("old", "new"), [("agents.learned_features", "agents.learned.features"),
                                          ("agents.learned_net", "agents.learned.net"),
                                          ("agents.learned_rl", "agents.learned.rl")])
def test_the_flat_learned_modules_are_deprecated_aliases(old, new):
    import importlib

    sys.modules.pop(old, None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mod = importlib.import_module(old)
    assert mod is importlib.import_module(new)
    assert any(issubclass(w.category, DeprecationWarning) and new in str(w.message)
               for w in caught)


def test_old_import_paths_of_moved_names_still_work():
    from agents.learned import LearnedPolicy
    from agents.learned.policy import LearnedPolicy as L2
    from agents.ppo import ParallelEnvVecEnv
    from agents.vec_env import ParallelEnvVecEnv as V2
    from baselines.evaluate import QUICK
    from baselines.ray_cluster import init_ray
    from baselines.train_rllib import init_ray as i2

    assert LearnedPolicy is L2 and ParallelEnvVecEnv is V2 and init_ray is i2
    assert QUICK["n_robots"] == 2
