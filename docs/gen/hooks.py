"""mkdocs hooks: the nav's *Commands* section lists one page per subcommand of drillmc's argument
parser (the pages themselves are written by ``docs/gen/pages.py``), so a command added to
``drillmc.cli`` is in the site's navigation without an edit here or in ``mkdocs.yml``; and the
API pages show the docstrings' Sphinx roles as plain code."""

from __future__ import annotations

import re

from drillmc.reference import commands


def on_config(config):
    for item in config["nav"]:
        if isinstance(item, dict) and "Commands" in item:
            pages = [
                p
                for p in item["Commands"]
                if not str(p).startswith("commands/") or p == "commands/index.md"
            ]
            item["Commands"] = pages + [{c.name: f"commands/{c.name}.md"} for c in commands()]
            return config
    raise ValueError("mkdocs.yml's nav has no 'Commands' section for the command pages")


#: A Sphinx cross-reference role left in a docstring (``:func:`run```), as mkdocstrings renders it.
_ROLE = re.compile(r":(?:func|mod|class|data|meth|attr|exc|obj):(?=<code>)")


def on_page_content(html, page, config, files):
    """The API pages: drop the Sphinx roles of the docstrings (numpydoc style, read by Sphinx
    users too), keeping the name they mark as code."""
    return _ROLE.sub("", html)
