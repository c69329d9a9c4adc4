"""MkDocs hook: the Sphinx cross-reference roles of the docstrings as plain code in the API pages.

The docstrings are numpy-style and name other objects with Sphinx roles (``:func:`.spec.x```,
``:class:`~pkg.mod.Name```), which the docstrings' readers in an editor and ``help()`` read as
they are; mkdocstrings renders the backticks as code and leaves the role's name in front
(``:func:<code>.spec.x</code>``).  This hook drops the role, and for ``~`` targets keeps the
last component as Sphinx does, so the page shows ``spec.x`` or ``Name`` as code.
"""

from __future__ import annotations

import re

ROLES = "func|class|meth|mod|attr|data|obj|exc|const|ref|py:[a-z]+"
_ROLE = re.compile(rf":(?:{ROLES}):<code>(~?)([^<]*)</code>")


def _short(match: re.Match) -> str:
    tilde, target = match.group(1), match.group(2)
    if tilde:
        target = target.rsplit(".", 1)[-1]
    return f"<code>{target.lstrip('.')}</code>"


def strip_roles(html: str) -> str:
    """``html`` with every ``:role:<code>target</code>`` as ``<code>target</code>``."""
    return _ROLE.sub(_short, html)


def on_page_content(html: str, **kwargs) -> str:
    """MkDocs' page-content event: see the module docstring."""
    return strip_roles(html)
