"""Modules of one concept (issue 29.5): no source file outside the two kernels over 800 lines,
and no function outside drillmc/kernel/ over 100 lines (where numba forces a long function in a
kernel, a comment there says so). Read from the source with ``ast``, nothing imported."""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "drillmc"
#: The two kernels (the paper's and the chain's), whose modules may be longer.
KERNEL_FILES = ("kernel/driver.py", "kernel/chain.py")
#: The kernels' package, whose functions may be longer: numba compiles them, and where it forces
#: a long function a comment beside it says so.
KERNEL = "kernel/"
MAX_FILE_LINES = 800
MAX_FUNCTION_LINES = 100


def _sources() -> list[tuple[str, str]]:
    """Every module of drillmc: its path relative to ``src/drillmc`` and its text."""
    files = sorted(SRC.rglob("*.py"))
    return [(p.relative_to(SRC).as_posix(), p.read_text(encoding="utf-8")) for p in files]


def _functions(text: str) -> list[tuple[str, int, int]]:
    """Every function of a module, nested ones and methods too: its dotted name, the line of
    its ``def`` and its length in lines (from the ``def`` to its last line, decorators aside)."""
    found: list[tuple[str, int, int]] = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                assert child.end_lineno is not None
                name = f"{prefix}{child.name}"
                found.append((name, child.lineno, child.end_lineno - child.lineno + 1))
                visit(child, f"{name}.")
            elif isinstance(child, ast.ClassDef):
                visit(child, f"{prefix}{child.name}.")
            else:
                visit(child, prefix)

    visit(ast.parse(text), "")
    return found


def test_the_walk_sees_the_package():
    paths = [path for path, _ in _sources()]
    assert {"cli.py", "resources.py", "store/layout.py", *KERNEL_FILES} <= set(paths)
    names = {name for _, text in _sources() for name, _, _ in _functions(text)}
    assert {"_parser", "check_layout", "_Parser.__init__"} <= names


def test_no_module_outside_the_kernels_is_over_800_lines():
    lengths = {path: len(text.splitlines()) for path, text in _sources()}
    long = [
        f"{path}: {n} lines"
        for path, n in lengths.items()
        if path not in KERNEL_FILES and n > MAX_FILE_LINES
    ]
    assert not long, f"modules over {MAX_FILE_LINES} lines (split by concept): {long}"


def test_no_function_outside_the_kernels_is_over_100_lines():
    long = [
        f"{path}:{line} {name}: {n} lines"
        for path, text in _sources()
        if not path.startswith(KERNEL)
        for name, line, n in _functions(text)
        if n > MAX_FUNCTION_LINES
    ]
    assert not long, (
        f"functions over {MAX_FUNCTION_LINES} lines (split into named pieces of "
        f"one purpose): {long}"
    )
