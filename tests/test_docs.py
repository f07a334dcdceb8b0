"""The documentation site (issue 22): its references are generated from the code, so every
configuration key and every command is in it. The generated pages are checked directly
(``docs/gen/pages.py``, no mkdocs needed), and the built site where mkdocs is installed (its
figures as placeholders: they are drillmc runs, which CI's own build draws)."""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from drillmc import sensors
from drillmc.config import DEFAULTS, SENSORS_SECTION
from drillmc.laws import LAWS
from drillmc.models.chain import LAYERS
from drillmc.reference import commands, reference
from drillmc.tops import TOPS

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def _module(name: str):
    spec = importlib.util.spec_from_file_location(f"docs_gen_{name}", DOCS / "gen" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # neither mkdocs-gen-files' branch nor the script's runs
    return module


def configuration_keys() -> list[str]:
    """Every key a configuration may set, from the configuration's own defaults and the models'
    declarations (not from the reference's generator): ``section.key`` for every setting, the
    name of every parameter, every top's setting and every law's parameter, and the
    ``[sensors]`` table's keys, readings, instruments and every instrument's channel
    parameters (:mod:`drillmc.sensors`' registries)."""
    keys = [
        f"{section}.{key}"
        for section, values in DEFAULTS.items()
        if section != "parameters"
        for key in values
    ]
    keys += list(DEFAULTS["parameters"])
    keys += [spec.name for spec in LAYERS["WOB"]]
    for top in TOPS.values():
        for p in top.parameters or ():
            keys += [p.setting, p.name]
    keys += [p.name for law in LAWS.values() for p in law.parameters]
    keys += [f'"{name}"' for name in LAWS] + [f'"{kind}"' for kind in TOPS]
    keys += [f"{SENSORS_SECTION}.{key}" for key in sensors.KEYS]
    keys += [p.name for i in sensors.INSTRUMENTS.values() for p in i.channel_parameters()]
    keys += [f'"{name}"' for name in (*sensors.READINGS, *sensors.INSTRUMENTS)]
    return list(dict.fromkeys(keys))


def missing_keys(text: str, code: str = "`{}`") -> list[str]:
    """The configuration keys (and law and top names) ``text`` does not show as code."""
    found = []
    for key in configuration_keys():
        name = key.strip('"')
        if code.format(key) not in text and code.format(name) not in text:
            found.append(key)
    return found


def missing_options(text: str, command, code: str = "`{}`") -> list[str]:
    """The options of ``command`` (``--output``, ...) ``text`` does not show as code."""
    return [o for o in command.options if o not in ("-h", "--help") and code.format(o) not in text]


@pytest.fixture(scope="module")
def pages() -> dict[str, str]:
    return _module("pages").pages()


def test_the_configuration_page_holds_the_generated_reference_and_every_key(pages):
    page = pages["reference/configuration.md"]
    assert reference().strip() in page
    assert missing_keys(page) == []
    source = (DOCS / "reference" / "configuration.md").read_text()
    assert "<!-- configuration reference: generated -->" in source
    assert "| `simulation.dt` |" not in source  # generated at build time, never hand-copied


def test_a_key_left_out_is_found_missing(pages):
    page = pages["reference/configuration.md"]
    assert missing_keys(page.replace("`simulation.refine_speed`", "")) == [
        "simulation.refine_speed"
    ]
    assert missing_keys(page.replace("`stribeck`", "").replace("`w_s`", "")) == [
        "w_s",
        '"stribeck"',
    ]
    assert missing_keys(page.replace("`tau_speed`", "")) == ["tau_speed"]
    assert missing_keys(page.replace("`sensors.instrument`", "")) == ["sensors.instrument"]


def test_every_command_of_the_parser_has_a_page_with_every_option(pages):
    found = commands()
    assert {
        "run",
        "post",
        "plot",
        "reproduce",
        "sweep",
        "sensitivity",
        "calibrate",
        "modes",
        "verify",
        "info",
    } <= {c.name for c in found}
    for command in found:
        page = pages[f"commands/{command.name}.md"]
        assert page.startswith(f"# drillmc {command.name}")
        assert missing_options(page, command) == [], command.name
        assert f"({command.name}.md)" in pages["commands/index.md"]
    run = next(c for c in found if c.name == "run")
    assert missing_options(pages["commands/run.md"].replace("`--resume`", ""), run) == ["--resume"]


def test_a_command_added_to_the_parser_gets_a_page_and_a_nav_entry(monkeypatch):
    import argparse

    pages_module, hooks = _module("pages"), _module("hooks")
    parser = argparse.ArgumentParser(prog="drillmc")
    sub = parser.add_subparsers()
    sub.add_parser("run", help="run an ensemble").add_argument("--samples")
    # a command without a hand-written page (docs/commands/contrast.md does not exist)
    sub.add_parser("contrast", help="contrast models").add_argument("--against", help="a model")
    fake = commands(parser)
    monkeypatch.setattr(pages_module, "commands", lambda: fake)
    monkeypatch.setattr(hooks, "commands", lambda: fake)
    made = pages_module.pages()
    assert "`--against`" in made["commands/contrast.md"]
    assert made["commands/contrast.md"].startswith("# drillmc contrast\n\nContrast models.")
    nav = hooks.on_config({"nav": [{"Home": "index.md"}, {"Commands": ["commands/index.md"]}]})
    assert nav["nav"][1]["Commands"] == [
        "commands/index.md",
        {"run": "commands/run.md"},
        {"contrast": "commands/contrast.md"},
    ]


def test_the_built_site_has_every_key_and_every_command(tmp_path):
    if importlib.util.find_spec("mkdocs") is None:
        pytest.skip(
            "mkdocs is not installed (pip install '.[docs]'); the generated pages are "
            "checked above"
        )
    site = tmp_path / "site"
    # no switch of the notices either (issue 27 point 37: a plain build prints none of them)
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("NO_MKDOCS_2_WARNING", "DISABLE_MKDOCS_2_WARNING")
    }
    env["DRILLMC_DOCS_FIGURES"] = "off"
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT / "src"), env.get("PYTHONPATH")]))
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
    )  # fmt: skip  (not --quiet: strict mode then ignores warnings)
    assert proc.returncode == 0, proc.stderr
    assert "WARNING" not in proc.stderr, proc.stderr
    for notice in ("end of life", "MkDocs 2", "ProperDocs", "NO_MKDOCS_2_WARNING"):
        assert notice not in proc.stderr, proc.stderr  # Material's and a plugin's notices
    html = (site / "reference" / "configuration" / "index.html").read_text()
    assert missing_keys(html, "<code>{}</code>") == []
    nav = (site / "index.html").read_text()
    for command in commands():
        page = (site / "commands" / command.name / "index.html").read_text()
        assert missing_options(page, command, "<code>{}</code>") == [], command.name
        assert re.search(rf'href="commands/{command.name}/"', nav), command.name


def readme_tour() -> list[str]:
    """The README's short tour: the commands of its first ``bash`` block, in order (a line
    ending in a backslash joined to the next)."""
    text = (ROOT / "README.md").read_text()
    block = text.split("## A short tour", 1)[1].split("```bash\n", 1)[1].split("```", 1)[0]
    return [line for line in block.replace("\\\n", " ").splitlines() if line.strip()]


def tour_files(args) -> tuple[list[Path], list[Path]]:
    """What a tour line reads and what it writes (``args`` parsed by drillmc's own parser)."""
    from drillmc import post, sensitivity, sweep  # noqa: PLC0415

    command = args.func.__name__.lstrip("_")
    names = {
        "run": ("config", "parameters"),
        "sweep": ("config",),
        "sensitivity": ("config",),
        "info": ("file",),
        "verify": ("file",),
        "post": ("file",),
        "plot": ("files",),
        "calibrate": ("data", "model"),
        "compare": ("fits",),
        "modes": ("config",),
    }
    reads = []
    for name in names.get(command, ()):
        value = getattr(args, name, None)
        reads += value if isinstance(value, list) else [value]
    out = getattr(args, "output", None)
    writes = [out] if command in ("run", "plot", "calibrate", "reproduce") else []
    if command == "sweep":
        writes = [out, sweep.analysis_path(out)]
    elif command == "sensitivity":
        writes = [out, sensitivity.analysis_path(out)]
    elif command == "post":
        writes = [post.analysis_path(args.file)]
    elif command == "compare":
        writes = [out.with_name(out.name + ".md"), out.with_name(out.name + ".h5")]
    elif command == "modes" and args.plot:
        writes = [Path(args.plot)]
    return [p for p in reads if p is not None], writes


def test_every_file_a_readme_tour_line_reads_is_in_the_repository_or_made_before_it():
    """Issue 27 point 32: the tour's ``drillmc compare rig1.fit.h5 rig2.fit.h5`` read two fits
    no line before it made. Every line parses with drillmc's parser, run from the checkout in
    order (each line was also run so, from a fresh copy, when the tour was last changed)."""
    import shlex  # noqa: PLC0415

    from drillmc.cli import build_parser  # noqa: PLC0415

    made: set[Path] = set()
    lines = readme_tour()
    assert len(lines) >= 10 and all(line.startswith("drillmc ") for line in lines), lines
    for line in lines:
        args = build_parser().parse_args(shlex.split(line, comments=True)[1:])
        reads, writes = tour_files(args)
        for path in reads:
            assert path in made or (ROOT / path).is_file(), (
                f"{line!r} reads {path}, which no line before it writes"
            )
        made.update(writes)


def test_the_specification_is_inside_the_repository():
    """Issue 29 point 6: the code and docs cite the specification page of the site
    (``docs/spec.md``, sections numbered as cited), and no tracked file points outside the
    clone, where a reader has nothing."""
    tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if tracked.returncode != 0:
        pytest.skip("not a git checkout")
    outside = ("MODEL" + ".md", "../" + "shared")  # not written whole: this file is tracked too
    found = []
    for name in tracked.stdout.splitlines():
        path = ROOT / name
        if path.suffix in (".png", ".mat", ".csv") or not path.is_file():
            continue
        text = path.read_text(errors="replace")
        found += [f"{name}: {needle}" for needle in outside if needle in text]
    assert not found, found
    spec = (DOCS / "spec.md").read_text()
    for section in range(1, 11):  # every section the code cites by number is there
        assert re.search(rf"^## {section}\. ", spec, re.MULTILINE), section
