"""The documentation: the README's quickstart is two commands and its links resolve, every
page is in the site's navigation and every navigation entry exists; with the docs extra
installed, the site builds with warnings as errors (``make docs`` does it in ``make test``)."""

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _nav_pages() -> list[str]:
    text = (ROOT / "mkdocs.yml").read_text()
    nav = text[text.index("\nnav:"):text.index("\nmarkdown_extensions:")]
    return re.findall(r":\s*([\w/.-]+\.md)\s*$", nav, re.M)


def test_readme_quickstart_is_make_demo_and_make_test():
    text = (ROOT / "README.md").read_text()
    quick = text[text.index("## Quickstart"):]
    block = re.search(r"```bash\n(.*?)```", quick, re.S).group(1)
    commands = [line.split("#")[0].strip() for line in block.splitlines() if line.strip()]
    assert commands == ["make demo", "make test"]
    assert len(text.splitlines()) < 150  # what a visitor needs first; the rest is in docs/
    for placeholder in ("DEMO_TIME", "TEST_TIME", "DOCS_TIME", "MACHINE_NOTE"):
        assert placeholder not in text


def test_readme_links_resolve():
    text = (ROOT / "README.md").read_text()
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    local = [x for x in links if not re.match(r"\w+://", x)]
    assert local
    missing = [x for x in local if not (ROOT / x).exists()]
    assert not missing, missing


def test_every_page_is_in_the_nav_and_every_nav_entry_exists():
    nav = _nav_pages()
    assert len(nav) == len(set(nav))
    missing = [p for p in nav if not (ROOT / "docs" / p).is_file()]
    assert not missing, missing
    pages = {str(p.relative_to(ROOT / "docs")) for p in (ROOT / "docs").rglob("*.md")}
    assert pages == set(nav), pages ^ set(nav)
    for page in ("getting-started.md", "environment.md", "scenarios.md", "method.md",
                 "results.md", "limits.md", "security.md", "reference/env.md",
                 "reference/vector.md", "reference/beliefs.md", "reference/scenarios.md",
                 "reference/agents.md"):
        assert page in nav, page


def test_the_docs_extra_is_declared():
    tomllib = pytest.importorskip("tomllib")
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    docs = " ".join(meta["project"]["optional-dependencies"]["docs"])
    for pkg in ("mkdocs", "mkdocs-material", "mkdocstrings[python]"):
        assert pkg in docs
    assert re.search(r"^test: .*\bdocs\b", (ROOT / "Makefile").read_text(), re.M)


@pytest.mark.skipif(importlib.util.find_spec("mkdocs") is None,
                    reason="the docs extra is not installed (make docs installs it)")
def test_the_site_builds_strictly(tmp_path):
    out = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--quiet",
                          "--site-dir", str(tmp_path / "site")], cwd=ROOT, capture_output=True,
                         text=True, timeout=600, env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert out.returncode == 0, out.stderr[-3000:]
    assert (tmp_path / "site" / "reference" / "env" / "index.html").is_file()
    # the docstrings' Sphinx roles are rendered as code, not left raw (tools/mkdocs_roles.py)
    for page in (tmp_path / "site" / "reference").glob("*/index.html"):
        raw = re.findall(r":(?:func|class|meth|mod|attr|data):<code>", page.read_text())
        assert not raw, f"{page}: {len(raw)} raw Sphinx roles"


def test_the_roles_hook_keeps_the_target_as_code():
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        from mkdocs_roles import strip_roles
    finally:
        sys.path.pop(0)
    assert strip_roles("see :func:<code>.spec.check_config</code>.") == (
        "see <code>spec.check_config</code>.")
    assert strip_roles(":class:<code>~hazard_search_env.vector.env.VecEnv</code>") == (
        "<code>VecEnv</code>")
    assert strip_roles("a :ratio:<code>x</code> and <code>y</code>") == (
        "a :ratio:<code>x</code> and <code>y</code>")
