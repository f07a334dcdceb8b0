"""The site's generated pages, written at build time by mkdocs-gen-files (``mkdocs.yml``):

- ``commands/<name>.md`` for every subcommand of ``drillmc``'s argument parser: the hand-written
  prose of ``docs/commands/<name>.md`` where there is one, then the reference generated from the
  parser (usage, description, every argument); a command without prose gets a page all the same;
- ``commands/index.md``: the prose, then the table of every command;
- ``reference/configuration.md``: the prose, with the configuration reference generated from the
  declarations (:func:`drillmc.reference.reference`) in place of its marker.

``tests/test_docs.py`` checks these pages (and, where mkdocs is installed, the built site) for
every command and every configuration key. Run alone (``python docs/gen/pages.py DIR``) it
writes the pages into DIR, to read them without building the site.
"""

from __future__ import annotations

import sys
from pathlib import Path

from drillmc.reference import Command, command_reference, commands, reference

DOCS = Path(__file__).resolve().parents[1]
#: Where ``reference/configuration.md`` takes the generated reference.
MARKER = "<!-- configuration reference: generated -->"


def command_page(command: Command, docs: Path = DOCS) -> str:
    """One command's page: its prose (if any), then its generated reference."""
    prose = docs / "commands" / f"{command.name}.md"
    if prose.exists():
        head = prose.read_text().rstrip()
    else:
        head = f"# drillmc {command.name}\n\n{command.summary[:1].upper()}{command.summary[1:]}."
    return (
        f"{head}\n\n## Reference\n\nGenerated from the command's argument parser (what "
        f"`drillmc {command.name} --help` prints).\n\n{command_reference(command)}"
    )


def index_page(all_commands: tuple[Command, ...], docs: Path = DOCS) -> str:
    """The commands' index: its prose, then one row per command, linked to its page."""
    rows = ["| command | what it does |", "|---|---|"]
    rows += [f"| [`drillmc {c.name}`]({c.name}.md) | {c.summary} |" for c in all_commands]
    return (docs / "commands" / "index.md").read_text().rstrip() + "\n\n" + "\n".join(rows) + "\n"


def configuration_page(docs: Path = DOCS) -> str:
    """The configuration reference's page, the generated tables in place of :data:`MARKER`."""
    text = (docs / "reference" / "configuration.md").read_text()
    if MARKER not in text:
        raise ValueError(f"docs/reference/configuration.md has lost its marker {MARKER!r}")
    return text.replace(MARKER, reference().rstrip())


def pages(docs: Path = DOCS) -> dict[str, str]:
    """Every generated page by its path in the site's sources."""
    found = commands()
    out = {f"commands/{c.name}.md": command_page(c, docs) for c in found}
    out["commands/index.md"] = index_page(found, docs)
    out["reference/configuration.md"] = configuration_page(docs)
    return out


def main(argv: list[str]) -> None:
    if argv:  # standalone: into a directory
        for name, text in pages().items():
            target = Path(argv[0]) / name
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(text)
        return
    import mkdocs_gen_files  # noqa: PLC0415

    for name, text in pages().items():
        with mkdocs_gen_files.open(name, "w") as f:
            f.write(text)


if __name__ == "__main__":
    main(sys.argv[1:])
elif __name__ == "<run_path>":  # run by mkdocs-gen-files (runpy.run_path)
    main([])
