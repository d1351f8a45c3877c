"""The fixed text of an exported C controller, kept as template files in ``c_templates/``.

``example.c``, ``NAME.h`` and ``README.md`` of an export are these files with
their ``${placeholder}`` fields filled by :class:`string.Template` (the text is
C and Markdown, full of braces, so not :meth:`str.format`); everything that
varies with the export is computed in :mod:`.export_c_sources` and
:mod:`.export_c_example`.  The files are package data (``pyproject.toml``), so
an installed toolkit finds them through :mod:`importlib.resources`.
"""

from __future__ import annotations

from functools import cache
from importlib import resources
from string import Template

PACKAGE = "acm_design.outputs"
FOLDER = "c_templates"
#: the template files, by the name of the file of the export each one becomes
TEMPLATES = ("example.c", "NAME.h", "README.md")


@cache
def template(name: str) -> Template:
    """The template file ``c_templates/<name>``, read once.

    Parameters
    ----------
    name : str
        One of :data:`TEMPLATES`.

    Returns
    -------
    string.Template
    """
    if name not in TEMPLATES:
        raise ValueError(f"{name!r}: no such template (known: {', '.join(TEMPLATES)})")
    path = resources.files(PACKAGE).joinpath(FOLDER).joinpath(name)
    return Template(path.read_text(encoding="utf-8"))


def render(name: str, /, **values) -> str:
    """The template ``name`` with every ``${placeholder}`` replaced by ``str(values[...])``.

    Parameters
    ----------
    name : str
        One of :data:`TEMPLATES` (positional: ``name`` is a placeholder too).
    **values
        One value per placeholder; a missing one is a ``KeyError`` (no silent gap).

    Returns
    -------
    str
    """
    return template(name).substitute(values)
