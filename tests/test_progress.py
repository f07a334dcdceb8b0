"""No library module prints a progress bar (issue 29 point 3): a run, ``verify`` and ``compare``
report to the :class:`drillmc.progress.Progress` their caller hands them, and the command draws
it (:class:`drillmc.commands.common.Bar`). Counted with fakes, never timed."""

from __future__ import annotations

import ast
import shutil
from pathlib import Path

import h5py
import pytest

import drillmc
from drillmc import calibration as cal
from drillmc.cli import main
from drillmc.compare import FIGURES, compare
from drillmc.store import partial_path
from drillmc.verify import verify

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "drillmc"
PAPER = ROOT / "configs" / "paper_step.toml"
RIG = ROOT / "tests" / "data" / "rig_175_window.csv"
#: 6 samples in 3 blocks of 2: a tiny run whose counts are the blocks'.
RUN = ["--samples", "6", "--set", "simulation.t_end=2.0", "--set", "output.chunk_samples=2"]


class Tally:
    """A :class:`drillmc.progress.Progress` that keeps what it is told: ``("start", total,
    done)``, each count, ``("end",)``."""

    def __init__(self) -> None:
        self.events: list[tuple | int] = []

    def start(self, total: int, done: int = 0) -> None:
        self.events.append(("start", total, done))

    def __call__(self, n: int) -> None:
        self.events.append(n)

    def end(self) -> None:
        self.events.append(("end",))

    def pieces(self) -> list[tuple[int, int, list[int]]]:
        """Each piece of work as ``(total, done before, counts)``; every one started, then
        counted, then ended, one at a time."""
        out: list[tuple[int, int, list[int]]] = []
        open_ = False
        for event in self.events:
            if isinstance(event, int):
                assert open_, self.events
                out[-1][2].append(event)
            elif event[0] == "start":
                assert not open_, self.events
                out.append((event[1], event[2], []))
                open_ = True
            else:
                assert open_, self.events
                open_ = False
        assert not open_, self.events
        return out


class FakeTqdm:
    """A stand-in for ``tqdm.tqdm``: its options, its count and whether it was closed."""

    bars: list[FakeTqdm] = []

    def __init__(self, *, total: int, initial: int = 0, **options) -> None:
        self.total, self.n, self.initial, self.options = total, initial, initial, options
        self.closed = False
        FakeTqdm.bars.append(self)

    def update(self, n: int = 1) -> None:
        assert not self.closed
        self.n += n

    def close(self) -> None:
        self.closed = True


@pytest.fixture
def bars(monkeypatch) -> list[FakeTqdm]:
    monkeypatch.setattr("tqdm.tqdm", FakeTqdm)
    FakeTqdm.bars = []
    return FakeTqdm.bars


def _config() -> drillmc.Config:
    return drillmc.load_config(PAPER, overrides=RUN[3::2], samples=6)


def _interrupted(complete: Path, blocks: list[int]) -> Path:
    """``complete``'s run as if interrupted before ``blocks`` were written: its partial file
    beside it (``complete`` itself gone)."""
    partial = partial_path(complete)
    shutil.copyfile(complete, partial)
    complete.unlink()
    with h5py.File(partial, "r+") as f:
        f.attrs["complete"] = 0
        for i in blocks:
            f["progress/block_done"][i] = 0
    return partial


# --------------------------------------------------------------------------------------------
# the library: no tqdm, and reports that add up


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def test_no_module_outside_the_commands_and_the_cli_imports_tqdm():
    """At the top, inside a function or under TYPE_CHECKING: only ``drillmc.commands`` and
    ``drillmc.cli`` may draw a bar (and ``commands.common.Bar`` does)."""
    importers = {
        path.relative_to(SRC).as_posix()
        for path in SRC.rglob("*.py")
        if any(name.split(".")[0] == "tqdm" for name in _imports(path))
    }
    assert "commands/common.py" in importers  # the test sees an import where there is one
    outside = {p for p in importers if not (p.startswith("commands/") or p == "cli.py")}
    assert not outside, outside


def test_a_run_reports_its_samples_once_each(tmp_path):
    for path in (tmp_path / "a.h5", None):  # to a file, in memory
        tally = Tally()
        drillmc.run(_config(), path, progress=tally).close()
        ((total, done, counts),) = tally.pieces()
        assert total == 6 and done == 0 and counts == [2, 2, 2]


def test_a_resumed_run_reports_what_was_done_before(tmp_path):
    out = tmp_path / "a.h5"
    drillmc.run(_config(), out).close()
    _interrupted(out, [0, 2])
    tally = Tally()
    drillmc.run(_config(), out, resume=True, progress=tally).close()
    ((total, done, counts),) = tally.pieces()
    assert (total, done, counts) == (6, 2, [2, 2])  # block 1 done before; blocks 0 and 2 now
    tally = Tally()
    drillmc.run(_config(), out, resume=True, progress=tally).close()
    assert tally.events == []  # complete: nothing is run, nothing reported


def test_a_run_ends_its_report_when_it_stops(tmp_path):
    class Stop(Exception):
        pass

    class Stopping(Tally):
        def __call__(self, n: int) -> None:
            super().__call__(n)
            raise Stop

    tally = Stopping()
    with pytest.raises(Stop):
        drillmc.run(_config(), tmp_path / "a.h5", progress=tally)
    assert tally.events == [("start", 6, 0), 2, ("end",)]
    assert partial_path(tmp_path / "a.h5").exists()  # left resumable


def test_verify_reports_every_block_recorded_or_not(tmp_path):
    out = tmp_path / "a.h5"
    drillmc.run(_config(), out).close()
    tally = Tally()
    assert verify(out, progress=tally).ok
    assert tally.pieces() == [(3, 0, [1, 1, 1])]
    partial = _interrupted(out, [1])
    tally = Tally()
    assert not verify(partial, progress=tally).ok  # incomplete
    assert tally.pieces() == [(3, 0, [1, 1, 1])]


@pytest.fixture(scope="module")
def fit(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("progress") / "k.fit.h5"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cal, "GENERATIONS", 2)
        mp.setattr(cal, "POLISH_ITERATIONS", 2)
        assert (
            main(
                [
                    "calibrate",
                    str(RIG),
                    "-o",
                    str(out),
                    "--window",
                    "37",
                    "39",
                    "--fit",
                    "k",
                    "--validate",
                    "39",
                    "41",
                    "--quiet",
                ]
            )
            == 0
        )
    return out


def test_compare_reports_each_of_its_steps(fit, tmp_path):
    tally = Tally()
    written = compare([fit], tmp_path / "cmp", progress=tally)
    assert tally.pieces() == [(len(FIGURES) + 3, 0, [1] * (len(FIGURES) + 3))]
    assert set(written) == {"md", "h5", *FIGURES}


def test_the_library_draws_no_bar_and_refuses_to_be_asked_for_one(tmp_path, capsys):
    config = _config()
    for progress in (None, False):  # False: what drillmc 0.9 took for no bar
        drillmc.run(config, progress=progress).close()
    assert capsys.readouterr().err == ""
    with pytest.raises(TypeError, match="draws no progress bar"):
        drillmc.run(config, tmp_path / "a.h5", progress=True)
    assert not list(tmp_path.iterdir())  # refused before any work
    with pytest.raises(TypeError, match="draws no progress bar"):
        verify(tmp_path / "a.h5", progress=True)


# --------------------------------------------------------------------------------------------
# the commands: their bars


def test_run_s_bar_counts_to_its_total_from_what_a_resume_found(tmp_path, bars, monkeypatch):
    out = tmp_path / "a.h5"
    assert main(["run", str(PAPER), "-o", str(out), *RUN]) == 0
    (bar,) = bars
    assert bar.options["disable"]  # stderr is not a terminal here
    assert (bar.initial, bar.n, bar.total, bar.closed) == (0, 6, 6, True)
    assert bar.options["desc"] == "drillmc" and bar.options["unit"] == "sample"
    _interrupted(out, [2])
    monkeypatch.setattr("sys.stderr.isatty", lambda: True)
    assert main(["run", str(PAPER), "-o", str(out), *RUN, "--resume"]) == 0
    bar = bars[-1]
    assert not bar.options["disable"]  # on a terminal
    assert (bar.initial, bar.n, bar.total, bar.closed) == (4, 6, 6, True)


def test_quiet_makes_no_bar(tmp_path, bars, fit, monkeypatch):
    monkeypatch.setattr("sys.stderr.isatty", lambda: True)
    out = tmp_path / "a.h5"
    assert main(["run", str(PAPER), "-o", str(out), *RUN, "--quiet"]) == 0
    assert main(["verify", str(out), "--quiet"]) == 0
    assert main(["compare", str(fit), "-o", str(tmp_path / "cmp"), "--quiet"]) == 0
    assert bars == []


def test_verify_s_and_compare_s_bars_end_at_their_totals(tmp_path, bars, fit):
    out = tmp_path / "a.h5"
    drillmc.run(_config(), out).close()
    assert main(["verify", str(out)]) == 0
    assert main(["compare", str(fit), "-o", str(tmp_path / "cmp")]) == 0
    checked, compared = bars
    assert checked.options["disable"]  # on a terminal only, as a run's
    assert (checked.n, checked.total, checked.closed) == (3, 3, True)
    assert checked.options["desc"] == "verify" and checked.options["unit"] == "block"
    assert not compared.options["disable"]  # shown on a pipe too
    assert (compared.n, compared.total, compared.closed) == (len(FIGURES) + 3,) * 2 + (True,)
    assert compared.options["desc"] == "compare" and compared.options["unit"] == "step"


def test_reproduce_hands_each_run_a_bar_of_its_own(tmp_path, bars):
    assert main(["reproduce", "-o", str(tmp_path / "r"), "--samples", "2", "--paper-only"]) == 0
    assert [(b.initial, b.n, b.total, b.closed) for b in bars] == [(0, 2, 2, True)] * 2
