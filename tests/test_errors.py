"""Issue 29 point 3b: the library raises typed errors naming the *setting* (a keyword argument,
a configuration's dotted key), never a command-line option; the command line shows each as the
option that gives it (:data:`drillmc.commands.common.FLAGS`), in the one line it printed
before."""

from __future__ import annotations

import argparse
import ast
import pickle
import re
from pathlib import Path

import pytest

import drillmc
from drillmc import calibration as cal
from drillmc.cli import build_parser, main
from drillmc.commands.common import FLAGS, one_line
from drillmc.errors import ConfigError, DrillmcError, StoreError
from drillmc.measurement import read_measurement

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "drillmc"
PAPER = ROOT / "configs" / "paper_step.toml"
RIG = ROOT / "tests" / "data" / "rig_175_window.csv"

#: A command-line option in a text: ``--fit``, ``--speed-unit``, ``-o`` (not ``non-linear``,
#: ``1e-o``, a negative number).
OPTION = re.compile(r"(?<![\w-])(--[a-z][a-z-]*|-o\b)")

#: The library's texts that may name an option, each for a reason: none is an error's.
ALLOWED = {
    # the generated command reference: it documents the commands' options
    "reference.py": {"--fit"},
    # the report's and the Sobol table's note, which name the command they advise
    "report.py": {"--samples"},
    "sensitivity.py": {"--samples"},
}


def _library_modules() -> list[Path]:
    """Every module below the command line: all of ``src/drillmc`` but ``cli.py`` and
    ``commands/``."""
    return [
        p
        for p in sorted(SRC.rglob("*.py"))
        if p.name != "cli.py" and "commands" not in p.relative_to(SRC).parts
    ]


def _docstrings(tree: ast.AST) -> set[int]:
    """The ``id`` of each docstring's node (a module's, a class's, a function's)."""
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                found.add(id(body[0].value))
    return found


def _options_in_literals(path: Path) -> list[tuple[int, str]]:
    """Each option named in a string literal of ``path`` that is no docstring (an error's key,
    its message or a piece of it, a key's default, a hint kept for a message), by line."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skip = _docstrings(tree)
    hits = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skip:
            hits += [(node.lineno, m) for m in OPTION.findall(node.value)]
    return hits


def test_no_library_module_names_an_option_in_its_errors():
    """No string of a library module but a docstring names a command-line option (the few
    texts that document a command's own options, :data:`ALLOWED`, aside): an error's key, its
    message and any piece of one name the setting; the command line translates."""
    modules = _library_modules()
    assert len(modules) > 50 and SRC / "errors.py" in modules
    found = {}
    for path in modules:
        allowed = ALLOWED.get(str(path.relative_to(SRC)), set())
        hits = [(line, o) for line, o in _options_in_literals(path) if o not in allowed]
        if hits:
            found[str(path.relative_to(SRC))] = hits
    assert not found, found


def test_the_scan_sees_an_option_where_one_is(tmp_path):
    """The check above finds an option in a key, an f-string's piece and a default, and none
    in a docstring."""
    path = tmp_path / "probe.py"
    path.write_text(
        'def f(key="--window"):\n'
        '    """Keyed ``--grid``."""\n'
        '    raise ConfigError("--fit", f"{x} use -o or --set, not non-linear or 1e-3")\n'
    )
    assert sorted(o for _, o in _options_in_literals(path)) == ["--fit", "--set", "--window", "-o"]


def test_a_config_error_names_its_setting_and_renders_its_references():
    exc = ConfigError(
        "names", "fit it ({names}) or name its wob ({columns} wob=NAME)", refers=("names",)
    )
    assert exc.setting == exc.key == "names" and isinstance(exc, DrillmcError)
    # only the settings in `refers` are references: {columns} here is text
    assert str(exc) == "names: fit it (names) or name its wob ({columns} wob=NAME)"
    assert exc.render(FLAGS) == "--fit: fit it (--fit) or name its wob ({columns} wob=NAME)"
    assert exc.render({}) == str(exc)
    again = pickle.loads(pickle.dumps(exc))  # a worker's error crosses processes whole
    assert (again.setting, again.message, again.refers) == (exc.setting, exc.message, ("names",))
    assert str(again) == str(exc)


def test_a_store_error_renders_its_references_and_leaves_other_braces():
    exc = StoreError("'{force}.h5' exists; use {force} to overwrite it", refers=("force",))
    assert str(exc) == "'force.h5' exists; use force to overwrite it"  # a reference is a name
    plain = StoreError("'{force}.h5' exists")  # no reference: every brace is the file's
    assert str(plain) == one_line(plain) == "'{force}.h5' exists"
    assert one_line(StoreError("use {resume}", refers=("resume",))) == "use --resume"
    assert one_line(ConfigError("simulation.dt", "is 0")) == "simulation.dt: is 0"  # as it is


def test_every_option_of_the_table_is_a_commands_option():
    """:data:`FLAGS` names options the command line has, and one per setting."""
    (commands,) = (
        a
        for a in build_parser()._actions
        if isinstance(a, argparse._SubParsersAction)  # noqa: SLF001
    )
    options = {
        o
        for parser in commands.choices.values()
        for action in parser._actions  # noqa: SLF001
        for o in action.option_strings
    }
    assert set(FLAGS.values()) <= options, set(FLAGS.values()) - options
    assert all(re.fullmatch(r"[a-z_]+", s) for s in FLAGS)  # settings, not options


def test_the_library_names_the_setting_and_the_command_line_its_option(tmp_path, capsys):
    """One library error of each kind, raised by the library function itself (naming the
    setting) and by the command that calls it (naming the option, in one line, exit 2)."""
    with pytest.raises(ConfigError) as info:
        drillmc.load_config(PAPER, overrides=["parameters.c_b"])
    assert info.value.setting == "overrides"
    assert str(info.value) == (
        "overrides: 'parameters.c_b' is not KEY=VALUE (e.g. parameters.c_b=0.003)"
    )
    out = tmp_path / "run.h5"
    assert main(["run", str(PAPER), "-o", str(out), "--set", "parameters.c_b"]) == 2
    err = capsys.readouterr().err
    assert err == (
        "drillmc: error: --set: 'parameters.c_b' is not KEY=VALUE (e.g. parameters.c_b=0.003)\n"
    )
    assert not out.exists()

    out.write_bytes(b"mine")  # an existing output: refused naming force / --force
    config = drillmc.load_config(PAPER, overrides=["simulation.t_end=6.0"])
    with pytest.raises(StoreError) as info:
        drillmc.run(config, out)
    assert str(info.value) == f"{str(out)!r} exists; use force to overwrite it"
    args = ["run", str(PAPER), "-o", str(out), "--set", "simulation.t_end=6.0", "--quiet"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err == f"drillmc: error: {str(out)!r} exists; use --force to overwrite it\n"
    assert out.read_bytes() == b"mine"


def test_a_bad_fit_names_the_setting_and_the_command_line_its_option(tmp_path, capsys):
    record = read_measurement(RIG)
    with pytest.raises(ConfigError) as info:
        cal.problem(record, (37.0, 39.0), ("k", "nope"))
    assert info.value.setting == "names"
    assert str(info.value).startswith("names: 'nope' cannot be fitted; choose among J_b, ")
    with pytest.raises(ConfigError) as info:
        cal.problem(record, (39.0, 37.0), ("k",))
    assert str(info.value) == "window: [39.0, 37.0] is empty; need T0 < T1"
    for argv, line in (
        (
            ["--fit", "k,nope"],
            "drillmc: error: --fit: 'nope' cannot be fitted; choose among J_b, ",
        ),
        (
            ["--window", "39", "37"],
            "drillmc: error: --window: [39.0, 37.0] is empty; need T0 < T1",
        ),
    ):
        out = tmp_path / "f.h5"
        code = main(["calibrate", str(RIG), "-o", str(out), "--window", "37", "39", *argv])
        err = capsys.readouterr().err
        assert code == 2 and err.startswith(line) and err.count("\n") == 1, err
        assert not out.exists()
