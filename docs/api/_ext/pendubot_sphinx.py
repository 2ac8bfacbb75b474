"""The env's Gymnasium-style page from its docstring.

``PendubotTrackEnv``'s docstring is written as Gymnasium's env docstrings are: ``## Title``
sections and pipe tables (Markdown, so that ``help()`` reads well), with reStructuredText
inside (roles, ``.. math::``). :func:`markdown_to_rst` turns the two Markdown constructs into
reStructuredText (sections, ``list-table``) and leaves the rest as it is;

* the directive ``.. pendubot-env-docstring:: DOTTED.NAME`` puts the converted docstring on
  the page as sections (Description, Action Space, Observation Space, Rewards, ...);
* on the class itself (``autoclass``) the docstring is replaced by its first line and a
  pointer to those sections, so that the page does not hold it twice.
"""

from __future__ import annotations

import importlib
import inspect
import re
from typing import Any

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.application import Sphinx
from sphinx.util.docutils import SphinxDirective
from sphinx.util.nodes import nested_parse_with_titles

#: the docstrings written with Markdown sections and tables
MARKDOWN_DOCSTRINGS = ("pendubot_env.env.PendubotTrackEnv",)

_HEADING = re.compile(r"^(#{2,4}) +(.+?) *$")
_RULE = re.compile(r"^\s*\|(\s*:?-+:?\s*\|)+\s*$")


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def _cell(text: str) -> str:
    """A cell's text as a list-table item: empty is a space, and a leading ``-``, ``*`` or
    ``+`` is escaped (alone it would start a bullet list: the unit ``-``)."""
    if not text:
        return " "
    return "\\" + text if text[0] in "-*+" else text


def _table(rows: list[str], indent: str) -> list[str]:
    """A Markdown pipe table (header, rule, rows) as a ``list-table``."""
    header, body = _cells(rows[0]), [_cells(r) for r in rows[2:]]
    for r in body:
        if len(r) != len(header):
            raise ValueError(f"a table row has {len(r)} cells, its header {len(header)}: {r}")
    out = [f"{indent}.. list-table::", f"{indent}   :header-rows: 1", ""]
    for row in [header, *body]:
        out += [f"{indent}   * - {_cell(row[0])}"]
        out += [f"{indent}     - {_cell(c)}" for c in row[1:]]
    return [*out, ""]


def markdown_to_rst(text: str) -> list[str]:
    """``text`` with its ``## Title`` lines as section titles (``-``; ``###``: ``~``) and its
    pipe tables as ``list-table`` directives; every other line as it is."""
    lines = text.splitlines()
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        heading = _HEADING.match(line)
        if heading:
            title = heading.group(2)
            out += [title, ("-" if len(heading.group(1)) == 2 else "~") * len(title), ""]
            i += 1
            continue
        if line.lstrip().startswith("|") and i + 1 < len(lines) and _RULE.match(lines[i + 1]):
            j = i
            while j < len(lines) and lines[j].lstrip().startswith("|"):
                j += 1
            indent = line[: len(line) - len(line.lstrip())]
            out += _table(lines[i:j], indent)
            i = j
            continue
        out.append(line)
        i += 1
    return out


def _resolve(name: str) -> Any:
    module, _, attr = name.rpartition(".")
    return getattr(importlib.import_module(module), attr)


class EnvDocstring(SphinxDirective):
    """``.. pendubot-env-docstring:: DOTTED.NAME``: the object's docstring, converted by
    :func:`markdown_to_rst`, without its first line (the summary), as sections."""

    required_arguments = 1

    def run(self) -> list[nodes.Node]:
        doc = inspect.getdoc(_resolve(self.arguments[0])) or ""
        summary, _, rest = doc.partition("\n")
        content = StringList()
        source = f"docstring of {self.arguments[0]}"
        for k, line in enumerate([summary, "", *markdown_to_rst(rest)]):
            content.append(line, source, k)
        container = nodes.container()
        nested_parse_with_titles(self.state, content, container)
        return container.children


def _short_class_docstring(
    app: Sphinx, what: str, name: str, obj: Any, options: Any, lines: list[str]
) -> None:
    """The class's autodoc docstring: its summary and where the rest is."""
    del app, obj, options
    if what == "class" and name in MARKDOWN_DOCSTRINGS and lines:
        summary = lines[0]
        lines[:] = [
            summary,
            "",
            "Its description, spaces, rewards, starting state, episode end, info, arguments "
            "and version history are the sections above.",
        ]


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_directive("pendubot-env-docstring", EnvDocstring)
    # before numpydoc's own handler (priority 500): numpydoc then sees a plain docstring
    app.connect("autodoc-process-docstring", _short_class_docstring, priority=100)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
