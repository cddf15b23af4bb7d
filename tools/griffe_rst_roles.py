"""Griffe extension for the API pages: Sphinx roles in ffspace's docstrings as Markdown code.

ffspace's numpy-style docstrings cross-reference with Sphinx roles (``:func:`solve```,
``:class:`~ffspace.ocp.Solution```), which Markdown would print as they are
(":func:" followed by code).  Each becomes an inline code span of the name a reader would
see: the last component with ``~``, the full name otherwise, the title of ``title <target>``.
"""

from __future__ import annotations

import re
from typing import Any

from griffe import Extension

_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|mod|attr|data|exc|obj|const|ref|term):`([^`]+)`")


def _shown(target: str) -> str:
    match = re.match(r"^(.*?)\s*<([^>]+)>$", target)
    if match:
        return match.group(1)
    if target.startswith("~"):
        return target[1:].split(".")[-1]
    return target


def markdown_roles(text: str) -> str:
    """``text`` with each Sphinx role replaced by a code span."""
    return _ROLE.sub(lambda m: f"`{_shown(m.group(1))}`", text)


class RstRoles(Extension):
    """Rewrite the docstring of every object griffe loads, before it is parsed."""

    def on_instance(self, *, obj: Any, **kwargs: Any) -> None:
        """Griffe hook: called for each object loaded."""
        if obj.docstring is not None:
            obj.docstring.value = markdown_roles(obj.docstring.value)
