"""The layering of docs/design.md, checked on the imports: no module imports a layer above its
own, the belief kinds never import each other, and design.md lists every module."""

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: layer -> the layers it may import (itself included)
ALLOWED = {
    "core": {"core"},
    "beliefs": {"core", "beliefs"},
    "scenarios": {"core", "scenarios"},
    "env": {"core", "beliefs", "scenarios", "env"},
    "vector": {"core", "beliefs", "scenarios", "env", "vector"},
    "package": {"core", "beliefs", "scenarios", "env", "vector", "package"},
    "agents": {"core", "beliefs", "scenarios", "env", "vector", "package", "agents"},
    "baselines": {"core", "beliefs", "scenarios", "env", "vector", "package", "agents",
                  "baselines"},
}
#: function-level imports that reach up on purpose, with the reason
EXCEPTIONS = {
    # a convenience constructor of the config from a registered scenario's fields
    ("hazard_search_env.core.config", "hazard_search_env.scenarios.presets"),
}


def _layer(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] == "hazard_search_env":
        if len(parts) > 1 and parts[1] in ("core", "beliefs", "scenarios", "env", "vector"):
            return parts[1]
        return "package"  # __init__, _compat, hazard_search_v0
    if parts[0] in ("agents", "baselines"):
        return parts[0]
    return None  # third party


def _modules():
    for top in ("hazard_search_env", "agents", "baselines"):
        for path in sorted((ROOT / top).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            name = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
            yield name, path


def _imports(name: str, path: Path):
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod != "hazard_search_env":  # the root package: its names are checked below
                yield mod
            for a in node.names:  # from pkg import submodule
                yield f"{mod}.{a.name}"


def test_no_module_imports_a_layer_above_its_own():
    bad = []
    for name, path in _modules():
        own = _layer(name)
        for mod in _imports(name, path):
            other = _layer(mod)
            if other is None or other in ALLOWED[own]:
                continue
            if any(name == a and mod.startswith(b) for a, b in EXCEPTIONS):
                continue
            bad.append(f"{name} ({own}) imports {mod} ({other})")
    assert not bad, "upward imports:\n" + "\n".join(sorted(set(bad)))


def test_belief_kinds_do_not_import_each_other():
    bad = []
    for name, path in _modules():
        for kind, other in (("exact", "factored"), ("factored", "exact")):
            if name.startswith(f"hazard_search_env.beliefs.{kind}"):
                bad += [f"{name} imports {m}" for m in _imports(name, path)
                        if m.startswith(f"hazard_search_env.beliefs.{other}")]
    assert not bad, "\n".join(bad)


def test_agents_never_import_the_scripts():
    bad = [f"{n} imports {m}" for n, p in _modules() if n.startswith("agents")
           for m in _imports(n, p) if m.startswith("baselines")]
    assert not bad, "\n".join(bad)


def test_design_md_lists_every_module_of_the_package():
    text = (ROOT / "docs" / "design.md").read_text()
    listed = set(re.findall(r"`((?:core|beliefs|env|scenarios|vector)/[\w/]+\.py)`", text))
    missing = []
    for name, path in _modules():
        rel = path.relative_to(ROOT / "hazard_search_env").as_posix() if name.startswith(
            "hazard_search_env.") else None
        if rel is None or path.name == "__init__.py" or "/" not in rel:
            continue
        if rel not in listed:
            missing.append(rel)
    assert not missing, f"docs/design.md does not list: {missing}"


def test_the_checker_sees_an_upward_import():
    # the parser itself: a relative import from core into env is found and classified
    got = list(_imports("hazard_search_env.core.x", ROOT / "hazard_search_env/core/config.py"))
    assert any(_layer(m) == "scenarios" for m in got)  # config's documented exception
    assert "env" not in ALLOWED["core"] and "agents" not in ALLOWED["package"]


def test_a_fresh_interpreter_can_build_a_config_from_the_package_alone():
    # the belief kinds register on `import hazard_search_env`, whatever is imported first
    import subprocess
    import sys

    for stmt in ("from hazard_search_env import HazardSearchConfig as C",
                 "from hazard_search_env.core.config import HazardSearchConfig as C"):
        code = f"{stmt}; print(C().belief, C(belief='factored').belief)"
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             cwd=ROOT, check=True).stdout.split()
        assert out == ["exact", "factored"]
