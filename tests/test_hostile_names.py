"""Names, links and FIFOs a hostile (or unlucky) user puts where drillmc writes or reads
(issue 19, points 1, 2, 6, 16, 18 and 19): nothing the user did not name is ever overwritten,
no lock is written through a link, no reader blocks on a FIFO, every output name is checked
before any work, two plotters do not trip over each other, and no refused command leaves a
lock file behind."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from conftest import tmpfs

from drillmc import plots, sidecar
from drillmc.cli import main
from drillmc.errors import StoreError
from drillmc.files import sha256
from drillmc.lock import Lock, holder, lock_path

RIG = Path(__file__).parent / "data" / "rig_175_window.csv"
DRILLMC = [sys.executable, "-m", "drillmc"]
#: A small summary-only configuration (the issue's ``C``).
CONFIG = """\
[simulation]
t_end = 10.0
n_samples = 16

[output]
trajectories = false
chunk_samples = 8
"""
SWEEP = ["--grid", "parameters.Omega=10,20", "--samples", "4", "--quiet"]
SENSITIVITY = ["--samples", "2", "--quiet"]
#: Generous: a FIFO that blocks a reader blocks it forever; a sound command ends in seconds.
TIMEOUT = 300


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def _listing(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir())


@pytest.fixture(scope="module")
def made(tmp_path_factory) -> Path:
    """A directory with a result and an analysis of every kind: ``r.h5`` and ``r.post.h5``,
    the sweep ``m.h5`` and ``m.sweep.h5``, the sensitivity study ``s.h5`` and
    ``s.sensitivity.h5``, a fit ``fit.h5`` of the rig's record, and the configuration."""
    d = tmp_path_factory.mktemp("made")
    config = d / "C.toml"
    config.write_text(CONFIG)
    assert main(["run", str(config), "-o", str(d / "r.h5"), "--quiet"]) == 0
    assert main(["post", str(d / "r.h5"), "--quiet"]) == 0
    assert main(["sweep", str(config), "-o", str(d / "m.h5"), *SWEEP]) == 0
    assert main(["sensitivity", str(config), "-o", str(d / "s.h5"), *SENSITIVITY]) == 0
    x = sidecar.Variable(("x",), np.arange(3.0), "1", "x")
    sidecar.write_sidecar(
        d / "fit.h5", "fit", RIG, sha256(RIG), {"x": x}, {"source_path": str(RIG)}, replace=False
    )
    return d


@pytest.fixture
def config(made, tmp_path) -> Path:
    target = tmp_path / "C.toml"
    shutil.copyfile(made / "C.toml", target)
    return target


def _intruder(made: Path, what: str, target: Path) -> None:
    """Put ``what`` (a complete result, an analysis of a kind, a text file) at ``target``."""
    sources = {
        "result": "r.h5",
        "post": "r.post.h5",
        "sweep": "m.sweep.h5",
        "sensitivity": "s.sensitivity.h5",
        "fit": "fit.h5",
    }
    if what == "text":
        target.write_bytes(b"my only copy of a week's notes\n")
    else:
        shutil.copyfile(made / sources[what], target)


def _command(kind: str, config: Path, source: Path, *extra: str) -> list[str]:
    """The command that writes the ``kind`` analysis of ``source``."""
    if kind == "post":
        return ["post", str(source), "--quiet", *extra]
    if kind == "sweep":
        return ["sweep", str(config), "-o", str(source), *SWEEP, *extra]
    return ["sensitivity", str(config), "-o", str(source), *SENSITIVITY, *extra]


# --- point 1: an analysis replaces only an analysis of the same kind and source -----------

KINDS = ("post", "sweep", "sensitivity")
INTRUDERS = ("result", "post", "sweep", "sensitivity", "fit", "text")


#: (kind, mode): post has no --resume or --force; a study is refused with either too
NAME_CASES = [("post", "new")] + [(k, m) for k in KINDS[1:] for m in ("new", "resume", "force")]


@pytest.mark.parametrize("what", INTRUDERS)
@pytest.mark.parametrize(("kind", "mode"), NAME_CASES)
def test_an_analysis_name_holding_anything_else_is_refused_untouched(
    made, config, tmp_path, capsys, kind, what, mode
):
    # a source whose name no analysis of `made` names: every analysis there is of another source
    source = tmp_path / {"post": "q.h5", "sweep": "map.h5", "sensitivity": "sobol.h5"}[kind]
    if kind == "post" or mode == "resume":  # a complete result to analyse
        shutil.copyfile(
            made / {"post": "r.h5", "sweep": "m.h5", "sensitivity": "s.h5"}[kind], source
        )
    target = sidecar.sidecar_path(source, kind)
    _intruder(made, what, target)
    before, listing = _sha(target), _listing(tmp_path)
    source_sha = _sha(source) if source.exists() else None
    extra = {"new": (), "resume": ("--resume",), "force": ("--force",)}[mode]
    assert main(_command(kind, config, source, *extra)) == 2
    line = _one_line(capsys.readouterr().err)
    assert f"cannot write the {kind} analysis of {source.name!r} into {str(target)!r}" in line
    assert "replaces only an earlier analysis of the same kind and source" in line
    assert _sha(target) == before  # not one byte changed
    assert _listing(tmp_path) == listing  # before any work: no run, no partial, no lock
    if source_sha is not None:
        assert _sha(source) == source_sha


@pytest.mark.parametrize("kind", KINDS)
def test_an_analysis_replaces_its_own_earlier_file(made, config, tmp_path, capsys, kind):
    source = tmp_path / {"post": "r.h5", "sweep": "m.h5", "sensitivity": "s.h5"}[kind]
    shutil.copyfile(made / source.name, source)
    target = sidecar.sidecar_path(source, kind)
    shutil.copyfile(made / target.name, target)
    os.utime(target, ns=(0, 0))
    extra = ("--levels", "1", "99") if kind == "post" else ("--resume",)
    assert main(_command(kind, config, source, *extra)) == 0
    assert os.stat(target).st_mtime_ns != 0  # written again, whole
    found = sidecar.read_sidecar(target, kind)
    assert found.attrs["source"] == source.name
    assert _listing(tmp_path) == sorted(["C.toml", source.name, target.name])


def test_the_issues_two_reproductions(made, config, tmp_path, capsys):
    # `run C -o m.sweep.h5; sweep C -o m.h5 --grid ...`
    assert main(["run", str(config), "-o", str(tmp_path / "m.sweep.h5"), "--quiet"]) == 0
    kept = _sha(tmp_path / "m.sweep.h5")
    assert main(["sweep", str(config), "-o", str(tmp_path / "m.h5"), *SWEEP]) == 2
    assert "holds a complete drillmc result" in _one_line(capsys.readouterr().err)
    assert _sha(tmp_path / "m.sweep.h5") == kept and not (tmp_path / "m.h5").exists()
    # `run C -o q.post.h5; run C -o q.h5; post q.h5`
    shutil.copyfile(made / "r.h5", tmp_path / "q.post.h5")
    shutil.copyfile(made / "r.h5", tmp_path / "q.h5")
    kept = _sha(tmp_path / "q.post.h5")
    assert main(["post", str(tmp_path / "q.h5"), "--quiet"]) == 2
    assert "holds a complete drillmc result" in _one_line(capsys.readouterr().err)
    assert _sha(tmp_path / "q.post.h5") == kept


def test_the_rule_holds_under_the_lock_too(made, tmp_path, monkeypatch):
    # a result put at the analysis's name after the entry check is still not replaced
    source = tmp_path / "r.h5"
    shutil.copyfile(made / "r.h5", source)
    target = sidecar.sidecar_path(source, "post")
    checks = []
    real = sidecar.check_output

    def intrude_after_the_first_check(*args, **kwargs):
        real(*args, **kwargs)
        checks.append(1)
        if len(checks) == 1:
            shutil.copyfile(made / "r.h5", target)

    monkeypatch.setattr(sidecar, "check_output", intrude_after_the_first_check)
    x = sidecar.Variable(("x",), np.arange(3.0), "1", "x")
    with pytest.raises(StoreError, match="holds a complete drillmc result"):
        sidecar.write_sidecar(target, "post", source, "digest", {"x": x}, {})
    assert len(checks) == 1 and _sha(target) == _sha(made / "r.h5")
    assert _listing(tmp_path) == ["r.h5", "r.post.h5"]


# --- point 2: no lock is ever written through a link ---------------------------------------

LINKS = ("symlink", "dangling", "hardlink")


def _link(how: str, lock: Path, keep: Path) -> Path | None:
    """A link at the lock name: to ``keep`` (a copy of a result), or dangling to a file that
    must never appear (returned)."""
    if how == "symlink":
        lock.symlink_to(keep.name)
    elif how == "hardlink":
        os.link(keep, lock)
    else:
        lock.symlink_to("never_made.h5")
        return lock.parent / "never_made.h5"
    return None


def _check_untouched(
    line: str, lock: Path, how: str, keep: Path, kept: str, nowhere: Path | None
) -> None:
    assert f"the lock {str(lock)!r} is" in line and "never writes a lock through it" in line
    assert ("hard link" if how == "hardlink" else "symbolic link") in line
    assert _sha(keep) == kept
    if how == "hardlink":
        assert os.stat(lock).st_ino == os.stat(keep).st_ino
    else:
        assert lock.is_symlink()
    if nowhere is not None:
        assert not os.path.lexists(nowhere)


# (command kind, which of its locks): a run's own lock, or its analysis's
LOCKS = [
    ("run", "run"),
    ("post", "analysis"),
    ("sweep", "run"),
    ("sweep", "analysis"),
    ("sensitivity", "run"),
    ("sensitivity", "analysis"),
]


@pytest.mark.parametrize("how", LINKS)
@pytest.mark.parametrize(("kind", "which"), LOCKS)
def test_no_lock_is_written_through_a_link(made, config, tmp_path, capsys, kind, which, how):
    keep = tmp_path / "keep.h5"
    shutil.copyfile(made / "r.h5", keep)
    kept = _sha(keep)
    if kind == "run":
        source = tmp_path / "out.h5"
        argv = ["run", str(config), "-o", str(source), "--quiet"]
    else:
        source = tmp_path / {"post": "r.h5", "sweep": "m.h5", "sensitivity": "s.h5"}[kind]
        if which == "analysis":  # a complete study: --resume writes only its analysis
            shutil.copyfile(made / source.name, source)
        argv = _command(kind, config, source, *(("--resume",) if kind != "post" else ()))
        if kind == "post":
            shutil.copyfile(made / "r.h5", source)
    lock = lock_path(source if which == "run" else sidecar.sidecar_path(source, kind))
    nowhere = _link(how, lock, keep)
    listing = _listing(tmp_path)
    assert main(argv) == 2
    _check_untouched(_one_line(capsys.readouterr().err), lock, how, keep, kept, nowhere)
    assert _listing(tmp_path) == listing


@pytest.mark.parametrize("how", LINKS)
def test_the_lock_mechanism_itself_never_follows_a_link(tmp_path, how):
    # every lock (a run's, an analysis's, calibrate's) is a drillmc.lock.Lock
    keep = tmp_path / "keep.h5"
    keep.write_bytes(b"\x89HDF precious")
    kept = _sha(keep)
    out = tmp_path / "out.h5"
    nowhere = _link(how, lock_path(out), keep)
    with pytest.raises(StoreError) as refused:
        Lock.acquire(out)
    _check_untouched(str(refused.value), lock_path(out), how, keep, kept, nowhere)
    assert "\n" not in str(refused.value)
    assert holder(out) is None


def test_calibrate_never_writes_its_lock_through_a_link(tmp_path, capsys):
    keep = tmp_path / "keep.h5"
    keep.write_bytes(b"\x89HDF the only copy")
    kept = _sha(keep)
    out = tmp_path / "f.h5"
    lock_path(out).symlink_to(keep.name)
    argv = ["calibrate", str(RIG), "-o", str(out), "--window", "37", "38", "--fit", "k", "--quiet"]
    assert main(argv) == 2
    _check_untouched(
        _one_line(capsys.readouterr().err), lock_path(out), "symlink", keep, kept, None
    )
    assert not out.exists()


@pytest.mark.parametrize("name", ["out.h5.creating", "out.h5.partial"])
def test_a_runs_own_scratch_names_are_never_written_through_a_link(
    made, config, tmp_path, capsys, name
):
    keep = tmp_path / "keep.h5"
    shutil.copyfile(made / "r.h5", keep)
    kept = _sha(keep)
    (tmp_path / name).symlink_to(keep.name)
    argv = [
        "run",
        str(config),
        "-o",
        str(tmp_path / "out.h5"),
        "--quiet",
        "--set",
        "simulation.seed=7",
    ]
    if name.endswith(".partial"):  # --resume would write the run into the link's target
        assert main([*argv, "--resume"]) == 2
        line = _one_line(capsys.readouterr().err)
        assert "cannot resume" in line and "symbolic link" in line
        assert (tmp_path / name).is_symlink()
    else:  # scratch: the link is removed, never followed
        assert main(argv) == 0
    assert _sha(keep) == kept


def test_an_analysis_partial_is_never_written_through_a_link(made, tmp_path):
    source = tmp_path / "r.h5"
    shutil.copyfile(made / "r.h5", source)
    keep = tmp_path / "keep.h5"
    shutil.copyfile(made / "r.h5", keep)
    kept = _sha(keep)
    partial = tmp_path / "r.post.h5.partial"
    partial.symlink_to(keep.name)
    assert main(["post", str(source), "--quiet"]) == 0
    assert _sha(keep) == kept and not os.path.lexists(partial)
    assert sidecar.read_sidecar(tmp_path / "r.post.h5", "post").attrs["source"] == "r.h5"


# --- point 6: no reader blocks on a FIFO ---------------------------------------------------


def _subprocess(argv: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    try:
        return subprocess.run(
            [*DRILLMC, *argv], cwd=cwd, capture_output=True, text=True, timeout=TIMEOUT, env=env
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"drillmc {' '.join(argv)} blocked on a FIFO")


FIFO_CASES = [
    # (FIFO's name, command, exit status)
    ("f.h5", ["verify", "f.h5"], 2),
    ("f.h5", ["info", "f.h5"], 2),
    ("f.h5", ["plot", "f.h5", "-o", "figs"], 2),
    ("link.h5", ["info", "link.h5"], 2),  # a link to the FIFO
    ("gone.h5.partial", ["info", "gone.h5"], 2),
    ("gone.h5.partial", ["verify", "gone.h5.partial"], 2),
    ("gone.h5.partial", ["plot", "gone.h5.partial", "-o", "figs"], 2),
    ("r.post.h5", ["verify", "r.post.h5"], 2),
    ("r.post.h5", ["plot", "r.h5", "-o", "figs"], 2),
    ("r.post.h5", ["info", "r.h5"], 0),  # describes the result, says the analysis is refused
    ("m.sweep.h5", ["verify", "m.sweep.h5"], 2),
    ("m.sweep.h5", ["plot", "m.h5", "-o", "figs"], 2),
    ("m.sweep.h5", ["info", "m.h5"], 0),
    ("s.sensitivity.h5", ["plot", "s.h5", "-o", "figs"], 2),
    ("s.sensitivity.h5", ["info", "s.sensitivity.h5"], 2),
]


@pytest.mark.parametrize(
    ("fifo", "argv", "status"), FIFO_CASES, ids=[f"{c[0]}-{c[1][0]}" for c in FIFO_CASES]
)
def test_a_fifo_never_blocks_a_reader(made, tmp_path, fifo, argv, status):
    for name in ("r.h5", "m.h5", "s.h5"):
        shutil.copyfile(made / name, tmp_path / name)
    if fifo == "link.h5":
        os.mkfifo(tmp_path / "f.h5")
        (tmp_path / "link.h5").symlink_to("f.h5")
    else:
        os.mkfifo(tmp_path / fifo)
    done = _subprocess(argv, tmp_path)
    assert done.returncode == status, done.stderr
    if status == 2:
        line = _one_line(done.stderr)
        assert "FIFO" in line, line
    else:
        assert "FIFO" in done.stdout and "Traceback" not in done.stderr, done.stdout
    assert not (tmp_path / "figs").exists() or not list((tmp_path / "figs").iterdir())


# --- point 16: every output name is checked before any work --------------------------------

LONG = "x" * 243  # `LONG.h5` fits, `LONG.sweep.h5.partial` does not (255 bytes)


def _blocker(how: str, path: Path) -> None:
    if how == "fifo":
        os.mkfifo(path)
    else:
        path.mkdir()


@pytest.mark.parametrize("kind", ["sweep", "sensitivity"])
@pytest.mark.parametrize(
    "where", ["long", "fifo:", "fifo:.partial", "fifo:.lock", "dir:", "dir:.partial", "dir:.lock"]
)
def test_a_study_checks_its_analysis_names_before_running(config, tmp_path, capsys, kind, where):
    source = tmp_path / (f"{LONG}.h5" if where == "long" else "map.h5")
    if where != "long":
        how, suffix = where.split(":")
        _blocker(
            how,
            sidecar.sidecar_path(source, kind).with_name(
                sidecar.sidecar_path(source, kind).name + suffix
            ),
        )
    listing = _listing(tmp_path)
    assert main(_command(kind, config, source)) == 2
    line = _one_line(capsys.readouterr().err)
    assert ("too long" in line) if where == "long" else ("FIFO" in line or "directory" in line)
    assert _listing(tmp_path) == listing  # no MAP.h5, no partial, no lock: no work was done


@pytest.mark.parametrize("where", ["long", "fifo:", "fifo:.partial", "fifo:.lock", "dir:"])
def test_post_checks_its_names_before_computing(made, tmp_path, capsys, monkeypatch, where):
    from drillmc import post

    source = tmp_path / (f"{LONG}.h5" if where == "long" else "r.h5")
    shutil.copyfile(made / "r.h5", source)
    if where != "long":
        how, suffix = where.split(":")
        target = post.analysis_path(source)
        _blocker(how, target.with_name(target.name + suffix))

    def no_work(*args, **kwargs):
        raise AssertionError("the analysis was computed before its names were checked")

    monkeypatch.setattr(post, "analyse", no_work)
    listing, kept = _listing(tmp_path), _sha(source)
    assert main(["post", str(source), "--quiet"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert ("too long" in line) if where == "long" else ("FIFO" in line or "directory" in line)
    assert _listing(tmp_path) == listing and _sha(source) == kept


@pytest.mark.parametrize(
    "where",
    ["long", "fifo:.creating", "fifo:.partial", "fifo:.lock", "dir:.creating", "dir:.lock"],
)
def test_a_run_checks_its_names_before_running(config, tmp_path, capsys, where):
    out = tmp_path / ("x" * 244 + ".h5" if where == "long" else "out.h5")  # .creating: 256
    if where != "long":
        how, suffix = where.split(":")
        _blocker(how, out.with_name(out.name + suffix))
    listing = _listing(tmp_path)
    assert main(["run", str(config), "-o", str(out), "--quiet"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert ("too long" in line) if where == "long" else ("FIFO" in line or "directory" in line)
    assert _listing(tmp_path) == listing


# --- point 18: figures are written whole; two plotters do not trip over each other ---------


def _is_whole_png(path: Path) -> bool:
    from PIL import Image

    data = path.read_bytes()
    if not (data.startswith(b"\x89PNG\r\n\x1a\n") and data.endswith(b"IEND\xaeB`\x82")):
        return False
    with Image.open(path) as image:
        image.load()  # decodes every row
    return True


def test_two_savers_of_one_figure_at_once_both_write_it_whole(tmp_path):
    # both are inside the drawing together (a barrier after each has drawn), then both rename
    from matplotlib.figure import Figure

    target = tmp_path / "r_fig4_convergence.png"
    barrier = threading.Barrier(2, timeout=TIMEOUT)
    errors = []

    class Meeting(Figure):
        def savefig(self, *args, **kwargs):
            super().savefig(*args, **kwargs)
            barrier.wait()

    def save(colour: str) -> None:
        fig = Meeting()
        fig.subplots().plot([0, 1], [0, 1], color=colour)
        try:
            plots.save(fig, target, "png")
        except BaseException as exc:  # noqa: BLE001  (reported below)
            errors.append(exc)

    threads = [threading.Thread(target=save, args=(c,)) for c in ("C0", "C3")]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=TIMEOUT)
    assert not errors, errors
    assert _is_whole_png(target) and _listing(tmp_path) == [target.name]


def test_two_plot_processes_into_one_directory(made, tmp_path):
    for name in ("r.h5", "r.post.h5", "m.h5", "m.sweep.h5"):
        shutil.copyfile(made / name, tmp_path / name)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    argv = [*DRILLMC, "plot", "r.h5", "m.h5", "-o", "figs", "--quiet"]
    procs = [
        subprocess.Popen(argv, cwd=tmp_path, env=env, stderr=subprocess.PIPE, text=True)
        for _ in range(2)
    ]
    outcomes = [(p.wait(timeout=TIMEOUT), p.stderr.read()) for p in procs]
    for rc, err in outcomes:
        assert rc == 0 or (rc == 2 and len(err.strip().splitlines()) == 1), err
    assert any(rc == 0 for rc, _ in outcomes)
    figures = sorted((tmp_path / "figs").iterdir())
    assert [p.name for p in figures] == sorted(
        ["m_stick_slip_map.png", "r_distributions.png", "r_fig4_convergence.png"]
    )
    assert all(_is_whole_png(p) for p in figures)


# --- point 19: info tells what --resume does; no refused command leaves a lock ------------


@pytest.mark.parametrize("kind", ["sweep", "sensitivity"])
def test_info_says_resume_writes_a_missing_study_analysis(made, config, tmp_path, capsys, kind):
    source = tmp_path / {"sweep": "m.h5", "sensitivity": "s.h5"}[kind]
    shutil.copyfile(made / source.name, source)
    target = sidecar.sidecar_path(source, kind)
    assert main(["info", str(source)]) == 0
    said = capsys.readouterr().out.strip().splitlines()[-1]
    assert said == (
        f"--resume would: write its missing analysis {target.name} (the run is complete)"
    )
    assert main(_command(kind, config, source, "--resume")) == 0
    assert sidecar.read_sidecar(target, kind).attrs["source"] == source.name
    capsys.readouterr()
    assert main(["info", str(source)]) == 0
    said = capsys.readouterr().out.strip().splitlines()[-1]
    assert said == f"--resume would: write its analysis {target.name} again (the run is complete)"
    assert main(["info", str(made / "r.h5")]) == 0  # a plain run: nothing to write
    assert capsys.readouterr().out.strip().endswith("--resume would: nothing: the run is complete")


@pytest.mark.parametrize("kind", ["run", "post", "sweep", "sensitivity"])
def test_a_lock_whose_pid_cannot_be_written_is_removed(
    made, config, tmp_path, capsys, monkeypatch, kind
):
    # the lock file is created, then the disk refuses its 28 bytes (ENOSPC)
    import drillmc.lock

    def full(fd: int, name: Path) -> None:
        raise StoreError(f"cannot write the lock {str(name)!r}: No space left on device")

    monkeypatch.setattr(drillmc.lock, "_write_owner", full)
    if kind == "run":
        argv = ["run", str(config), "-o", str(tmp_path / "out.h5"), "--quiet"]
    else:
        source = tmp_path / {"post": "r.h5", "sweep": "m.h5", "sensitivity": "s.h5"}[kind]
        if kind == "post":
            shutil.copyfile(made / "r.h5", source)
        argv = _command(kind, config, source)
    listing = _listing(tmp_path)
    assert main(argv) == 2
    assert "No space left on device" in _one_line(capsys.readouterr().err)
    assert _listing(tmp_path) == listing  # no lock file, empty or not, left behind


@pytest.fixture
def full_disk(tmp_path):
    with tmpfs(tmp_path / "disk", "size=1m") as mount:
        yield mount


def test_no_refused_command_on_a_full_disk_leaves_a_lock(made, config, full_disk, capsys):
    shutil.copyfile(made / "r.h5", full_disk / "r.h5")
    fd = os.open(full_disk / "filler", os.O_WRONLY | os.O_CREAT)
    try:
        while os.write(fd, b"\0" * 65536):
            pass
    except OSError:
        pass  # full
    finally:
        os.close(fd)
    listing = _listing(full_disk)
    for argv in (
        ["run", str(config), "-o", str(full_disk / "out.h5"), "--quiet"],
        ["post", str(full_disk / "r.h5"), "--quiet"],
        _command("sweep", config, full_disk / "m.h5"),
        _command("sensitivity", config, full_disk / "s.h5"),
    ):
        assert main(argv) == 2, argv
        assert "space" in _one_line(capsys.readouterr().err).lower()
        assert _listing(full_disk) == listing, argv
