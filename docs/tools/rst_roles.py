"""Docstring roles as the API pages show them: ``:func:`~a.b.c``` becomes ```c``` (code).

The docstrings cross-reference with Sphinx roles (``:func:``, ``:class:``, ``:meth:``, ``:mod:``,
``:attr:``, ``:data:``), which Markdown does not know; this griffe extension, loaded by
mkdocs.yml, rewrites them to inline code before the pages are rendered. A leading ``~`` keeps
only the last dotted name, as Sphinx does.
"""

from __future__ import annotations

import re

import griffe

ROLE = re.compile(r":(?:py:)?(?:func|meth|class|mod|attr|data|obj|exc):`(~?)([^`]+)`")


def plain(text: str) -> str:
    """``text`` with every role replaced by inline code of its (shortened) target."""
    return ROLE.sub(lambda m: "`" + (m.group(2).rsplit(".", 1)[-1] if m.group(1) else m.group(2)) + "`", text)


class RstRoles(griffe.Extension):
    """Rewrite the roles of every docstring as it is loaded."""

    def on_instance(self, *, obj: griffe.Object, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = plain(obj.docstring.value)
