"""Griffe extension: render the docstrings' Sphinx roles (:func:`name`) as inline code on the site.

The docstrings use Sphinx cross-reference roles, which read well in ``help()``; Markdown has no
such syntax, so without this the site would show the role names literally.
"""

from __future__ import annotations

import re

from griffe import Extension

ROLE = re.compile(r":(?:func|class|mod|data|meth|attr|obj|exc):`~?([^`]+)`")


class SphinxRoles(Extension):
    def on_instance(self, *, obj, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = ROLE.sub(r"`\1`", obj.docstring.value)
