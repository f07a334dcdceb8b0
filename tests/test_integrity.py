"""Issue 27, what a hostile user still breaks in the files' integrity: a flipped bit in a
result's axes or attributes, or in a fit's attributes, is refused by ``verify`` naming it (and
by every reader); ``compare`` verifies its inputs, takes its output's lock first, decides "the
same comparison" by the fits' content and keeps its name rule on every file it writes; no
command writes over one of its own inputs."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from drillmc.cli import main

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper_step.toml"
NL4 = ROOT / "configs" / "navarro_lopez_4dof.toml"
SMALL = {
    "paper": (
        PAPER,
        ["--samples", "40", "--set", "simulation.t_end=10.0", "--set", "output.chunk_samples=16"],
    ),
    "chain": (NL4, ["--samples", "2", "--set", "simulation.t_end=2.0"]),
}


def describe(item: str) -> str:
    """How a refusal names an item (drillmc.checksums.describe)."""
    path, _, attr = item.partition("@")
    if not attr:
        return path
    return f"the attribute {attr!r}" if not path else f"{path}'s attribute {attr!r}"


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def flip_bit(path: Path, item: str, bit: int = 3) -> None:
    """Flip one bit of the item ``item`` (``/time``, ``@seed``, ``/time@units``: the names of
    :mod:`drillmc.checksums`) in place, through h5py."""
    where, _, attr = item.partition("@")
    with h5py.File(path, "r+") as f:
        obj = f[where] if where else f
        value = obj.attrs[attr] if attr else obj[()]
        if isinstance(value, (str, bytes)):
            raw = bytearray(value.encode() if isinstance(value, str) else value)
            raw[len(raw) // 2] ^= 1 << bit
            flipped = raw.decode("latin-1")
        else:
            a = np.array(value)
            view = a.reshape(-1).view(np.uint8)
            view[(len(view) // 2) | 7 if view.size > 8 else view.size - 1] ^= 1 << bit
            flipped = a if a.ndim else a[()]
        if attr:
            obj.attrs[attr] = flipped
        else:
            obj[()] = flipped


# --- point 3: a result's axes and attributes ---------------------------------------------


@pytest.fixture(scope="module", params=["paper", "chain"])
def result(request, tmp_path_factory) -> tuple[str, Path]:
    config, args = SMALL[request.param]
    out = tmp_path_factory.mktemp(request.param) / "run.h5"
    assert main(["run", str(config), "-o", str(out), "--quiet", *args]) == 0
    return request.param, out


def test_a_result_s_checksums_cover_every_item_no_block_covers(result):
    which, path = result
    with h5py.File(path) as f:
        table = json.loads(f.attrs["checksums"])
        expected = {
            "/time",
            "/sample",
            "@config",
            "@seed",
            "@n_times",
            "@drillmc_version",
            "/time@units",
        } | {f"/parameters/{n}" for n in f["parameters"]}
        if which == "chain":
            expected |= {"/inertia", "/speed@units"}
        assert expected <= set(table)
        assert "@complete" not in table and "/bit_speed" not in table  # a block's, or mutable
    assert main(["verify", str(path), "--quiet"]) == 0


@pytest.mark.parametrize(
    "item", ["/time", "/inertia", "/sample", "/parameters/c_b", "@config", "@seed", "/time@units"]
)
def test_a_flipped_bit_in_a_result_s_item_is_refused_naming_it(result, item, tmp_path, capsys):
    which, source = result
    if item == "/inertia" and which == "paper":
        pytest.skip("the paper's one inertia has no /inertia")
    path = tmp_path / "run.h5"
    shutil.copyfile(source, path)
    flip_bit(path, item)
    assert main(["verify", str(path), "--quiet"]) == 2
    line = one_line(capsys.readouterr().err)
    assert describe(item) in line and "CRC32" in line, line
    # and no reader copies it: post refuses it too
    assert main(["post", str(path), "--quiet"]) == 2
    assert describe(item) in one_line(capsys.readouterr().err)
    assert not (tmp_path / "run.post.h5").exists()


def test_a_result_written_before_the_checksums_is_verified_as_before(result, tmp_path, capsys):
    """No ``checksums`` (a file of 0.9.0): verified as before, and its axes against its
    configuration; a flipped /time is still found."""
    which, source = result
    path = tmp_path / "run.h5"
    shutil.copyfile(source, path)
    with h5py.File(path, "r+") as f:
        del f.attrs["checksums"]
    assert main(["verify", str(path)]) == 0
    assert "have no CRC32 (written before them)" in capsys.readouterr().out
    flip_bit(path, "/time")
    assert main(["verify", str(path), "--quiet"]) == 2
    assert "/time differ from what its configuration gives" in one_line(capsys.readouterr().err)


# --- points 4, 9, 10, 11, 18, 21: a fit's attributes, and compare -------------------------


@pytest.fixture(scope="module")
def fits(tmp_path_factory) -> dict[str, Path]:
    """Three validated fits of the excerpt on the same windows (two generations each)."""
    from test_compare import FIT, VALIDATE, calibrate, validated_fits

    where = tmp_path_factory.mktemp("fits")
    return validated_fits(where) | {
        "k": calibrate(where / "k.fit.h5", FIT, "--fit", "k", *VALIDATE)
    }


def digest(path: Path) -> str:
    from drillmc.files import sha256

    return sha256(path)


def sources(cmp_h5: Path) -> list[str]:
    with h5py.File(cmp_h5) as f:
        return [
            v.decode() if isinstance(v, bytes) else str(v)
            for v in np.atleast_1d(f.attrs["source_digests"])
        ]


@pytest.mark.parametrize(
    "item",
    [
        "@cost",
        "@validate_cost",
        "@fitted",
        "@config",
        "@sensors",
        "@cost_weights",
        "@cost_hold",
        "@search_costs",
        "/best/k@units",
    ],
)
def test_a_flipped_bit_in_a_fit_s_attribute_is_refused_by_verify_and_compare(
    fits, item, tmp_path, capsys
):
    bad = tmp_path / "paper.fit.h5"
    shutil.copyfile(fits["paper"], bad)
    flip_bit(bad, item, bit=0)
    assert main(["verify", str(bad), "--quiet"]) == 2
    line = one_line(capsys.readouterr().err)
    assert describe(item) in line and "CRC32" in line, line
    out = tmp_path / "cmp"
    assert main(["compare", str(bad), str(fits["chain"]), "-o", str(out), "--quiet"]) == 2
    line = one_line(capsys.readouterr().err)
    assert str(bad) in line and describe(item) in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["paper.fit.h5"]  # nothing written


def test_a_fit_whose_validate_cost_was_set_tiny_is_never_ranked(fits, tmp_path, capsys):
    bad = tmp_path / "paper.fit.h5"
    shutil.copyfile(fits["paper"], bad)
    with h5py.File(bad, "r+") as f:
        f.attrs["validate_cost"] = 1.3e-308
    assert (
        main(["compare", str(bad), str(fits["chain"]), "-o", str(tmp_path / "cmp"), "--quiet"])
        == 2
    )
    assert "the attribute 'validate_cost'" in one_line(capsys.readouterr().err)
    assert not (tmp_path / "cmp.h5").exists() and not (tmp_path / "cmp.md").exists()


def test_a_fit_written_before_attribute_checksums_is_refused_by_compare(fits, tmp_path, capsys):
    """Verified as before (its datasets' CRC32), but compare cannot trust its cost."""
    old = tmp_path / "old.fit.h5"
    shutil.copyfile(fits["paper"], old)
    with h5py.File(old, "r+") as f:
        del f.attrs["checksums"]
    assert main(["verify", str(old)]) == 0
    assert "its attributes are not covered" in capsys.readouterr().out
    assert (
        main(["compare", str(old), str(fits["chain"]), "-o", str(tmp_path / "cmp"), "--quiet"])
        == 2
    )
    assert "written before a fit's attributes had CRC32s" in one_line(capsys.readouterr().err)


def test_fit_names_with_commas_are_stored_as_arrays(fits, tmp_path, capsys):
    a, b = tmp_path / "a,1.fit.h5", tmp_path / "b,2.fit.h5"
    shutil.copyfile(fits["paper"], a)
    shutil.copyfile(fits["chain"], b)
    out = tmp_path / "cmp"
    assert main(["compare", str(a), str(b), "-o", str(out), "--quiet"]) == 0
    with h5py.File(tmp_path / "cmp.h5") as f:
        names = [v.decode() if isinstance(v, bytes) else v for v in f.attrs["sources"]]
        paths = [v.decode() if isinstance(v, bytes) else v for v in f.attrs["source_paths"]]
    assert names == ["a,1.fit.h5", "b,2.fit.h5"]
    assert paths == [str(a.resolve()), str(b.resolve())]
    assert main(["verify", str(tmp_path / "cmp.h5"), "--quiet"]) == 0
    assert main(["info", str(tmp_path / "cmp.h5")]) == 0
    assert "2 of its 2 fit files are the ones it compared" in capsys.readouterr().out


@pytest.mark.parametrize("stem", ["", ".", ".."])
def test_compare_into_no_name_is_one_line(fits, stem, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["compare", str(fits["paper"]), "-o", stem, "--quiet"]) == 2
    assert "-o:" in one_line(capsys.readouterr().err)
    assert list(tmp_path.iterdir()) == []


def test_the_same_comparison_is_decided_by_the_fits_content(fits, tmp_path, capsys):
    """Other fits under the same names are another comparison (refused); the same fits in
    another order, or copied elsewhere, are the same one (replaced)."""
    here, there = tmp_path / "here", tmp_path / "there"
    here.mkdir()
    there.mkdir()
    shutil.copyfile(fits["paper"], here / "a.fit.h5")
    shutil.copyfile(fits["chain"], here / "b.fit.h5")
    shutil.copyfile(fits["k"], there / "a.fit.h5")
    shutil.copyfile(fits["chain"], there / "b.fit.h5")
    out = tmp_path / "cmp"
    assert (
        main(
            ["compare", str(here / "a.fit.h5"), str(here / "b.fit.h5"), "-o", str(out), "--quiet"]
        )
        == 0
    )
    before = {p.name: digest(p) for p in tmp_path.glob("cmp*")}
    assert (
        main(
            [
                "compare",
                str(there / "a.fit.h5"),
                str(there / "b.fit.h5"),
                "-o",
                str(out),
                "--quiet",
            ]
        )
        == 2
    )
    assert "compare replaces only its own files of the same fits" in one_line(
        capsys.readouterr().err
    )
    assert {p.name: digest(p) for p in tmp_path.glob("cmp*")} == before
    # the same fits, in another order and from copies elsewhere: the same comparison
    shutil.copyfile(fits["paper"], there / "p.fit.h5")
    assert (
        main(
            ["compare", str(here / "b.fit.h5"), str(there / "p.fit.h5"), "-o", str(out), "--quiet"]
        )
        == 0
    )
    assert sorted(sources(tmp_path / "cmp.h5")) == sorted(
        digest(fits[k]) for k in ("paper", "chain")
    )
    assert main(["verify", str(tmp_path / "cmp.h5"), "--quiet"]) == 0


@pytest.mark.parametrize("name", ["cmp.cycles.png", "cmp.ranking.png", "cmp.md", "cmp.h5"])
def test_a_user_s_own_file_at_any_name_compare_writes_is_kept(fits, name, tmp_path, capsys):
    mine = tmp_path / name
    mine.write_bytes(b"my own file\n")
    assert (
        main(
            [
                "compare",
                str(fits["paper"]),
                str(fits["chain"]),
                "-o",
                str(tmp_path / "cmp"),
                "--quiet",
            ]
        )
        == 2
    )
    line = one_line(capsys.readouterr().err)
    assert name in line and "move it away" in line, line
    assert mine.read_bytes() == b"my own file\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]


def test_compare_s_own_figures_are_replaced_and_carry_its_identity(fits, tmp_path):
    out = tmp_path / "cmp"
    argv = ["compare", str(fits["paper"]), str(fits["chain"]), "-o", str(out), "--quiet"]
    assert main(argv) == 0
    first = (tmp_path / "cmp.cycles.png").read_bytes()
    assert b"drillmc compare " in first
    assert main(argv) == 0  # its own: replaced
    assert main([*argv[:-3], "-o", str(tmp_path / "pdf"), "--format", "pdf", "--quiet"]) == 0
    assert main([*argv[:-3], "-o", str(tmp_path / "pdf"), "--format", "pdf", "--quiet"]) == 0
    assert main([*argv[:-3], "-o", str(tmp_path / "svg"), "--format", "svg", "--quiet"]) == 0
    assert main([*argv[:-3], "-o", str(tmp_path / "svg"), "--format", "svg", "--quiet"]) == 0


PAUSE = """
import sys
import drillmc.plots as plots
from drillmc.cli import main

draw = plots.comparison_cycles


def paused(rows):  # the first figure: say so, then wait for the test's word
    sys.stdout.write("drawing\\n")
    sys.stdout.flush()
    sys.stdin.readline()
    return draw(rows)


plots.comparison_cycles = paused
sys.exit(main(sys.argv[1:]))
"""


def test_two_compares_racing_on_one_output_leave_one_comparison(fits, tmp_path):
    """The first holds the output's lock before it writes anything: the second, of other
    fits, is refused in one line having written nothing, and every file is the first's."""
    import subprocess
    import sys

    out = tmp_path / "cmp"
    first = subprocess.Popen(
        [
            sys.executable,
            "-c",
            PAUSE,
            "compare",
            str(fits["paper"]),
            str(fits["chain"]),
            "-o",
            str(out),
            "--quiet",
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert first.stdout.readline() == "drawing\n"  # it is past its checks, drawing
        second = subprocess.run(
            [
                sys.executable,
                "-m",
                "drillmc",
                "compare",
                str(fits["k"]),
                "-o",
                str(out),
                "--quiet",
            ],
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert second.returncode == 2, second.stderr
        assert "is being written by drillmc process" in one_line(second.stderr)
        assert sorted(p.name for p in tmp_path.iterdir()) == ["cmp.h5.lock"]
        first.stdin.write("go\n")
        first.stdin.flush()
        assert first.wait(timeout=600) == 0
    finally:
        first.kill()
        first.wait()
    mine = sorted(digest(fits[k]) for k in ("paper", "chain"))
    assert sorted(sources(tmp_path / "cmp.h5")) == mine
    from drillmc.compare import identity

    class E:  # an Entry's digest is all identity() reads
        def __init__(self, d: str) -> None:
            self.digest = d

    key = identity([E(d) for d in mine])
    assert key in (tmp_path / "cmp.md").read_text().splitlines()[0]
    for name in ("cycles", "signals", "ranking"):
        assert f"drillmc compare {key}".encode() in (tmp_path / f"cmp.{name}.png").read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "cmp.cycles.png",
        "cmp.h5",
        "cmp.md",
        "cmp.ranking.png",
        "cmp.signals.png",
    ]


# --- point 12: no output over an input ---------------------------------------------------


CHEAP = ["--samples", "2", "--set", "simulation.t_end=1.0", "--quiet"]


def refused_over_input(argv: list[str], keep: Path, capsys) -> None:
    before = digest(keep)
    assert main(argv) == 2, argv
    line = one_line(capsys.readouterr().err)
    assert "is the command's input" in line, line
    assert digest(keep) == before


@pytest.mark.parametrize("how", ["same", "symlink", "hardlink"])
def test_calibrate_never_writes_over_its_record_or_its_model(how, tmp_path, capsys):
    from test_compare import RIG, RIG_2DOF

    record, model = tmp_path / "rec.csv", tmp_path / "model.toml"
    shutil.copyfile(RIG, record)
    shutil.copyfile(RIG_2DOF, model)
    for source in (record, model):
        target = source if how == "same" else tmp_path / f"{how}.{source.name}.h5"
        if how == "symlink":
            target.symlink_to(source)
        elif how == "hardlink":
            os.link(source, target)
        refused_over_input(
            [
                "calibrate",
                str(record),
                "--model",
                str(model),
                "-o",
                str(target),
                "--window",
                "37",
                "39",
                "--force",
                "--quiet",
            ],
            source,
            capsys,
        )


@pytest.mark.parametrize(
    "command", [["run"], ["sweep", "--grid", "parameters.Omega=10,20"], ["sensitivity"]]
)
@pytest.mark.parametrize("how", ["same", "hardlink"])
def test_an_ensemble_never_writes_over_its_configuration(command, how, tmp_path, capsys):
    config = tmp_path / "paper.toml"
    shutil.copyfile(PAPER, config)
    target = config if how == "same" else tmp_path / "out.h5"
    if how == "hardlink":
        os.link(config, target)
    refused_over_input(
        [command[0], str(config), "-o", str(target), *command[1:], *CHEAP, "--force"],
        config,
        capsys,
    )


def test_post_plot_compare_and_modes_never_write_over_their_inputs(result, fits, tmp_path, capsys):
    which, source = result
    if which != "paper":
        pytest.skip("one result is enough")
    run = tmp_path / "run.h5"
    shutil.copyfile(source, run)
    os.link(run, tmp_path / "run.post.h5")  # post's output is its result, by another name
    refused_over_input(["post", str(run), "--quiet"], run, capsys)
    (tmp_path / "run.post.h5").unlink()
    figures = tmp_path / "figs"
    figures.mkdir()
    os.link(run, figures / "run_fig4_convergence.png")
    refused_over_input(["plot", str(run), "-o", str(figures), "--quiet"], run, capsys)
    fit = tmp_path / "a.fit.h5"
    shutil.copyfile(fits["paper"], fit)
    refused_over_input(
        ["compare", str(fit), "-o", str(tmp_path / "a.fit"), "--quiet"], fit, capsys
    )
    config = tmp_path / "paper.svg"  # a configuration under a figure's name: modes --plot's
    shutil.copyfile(PAPER, config)  # name check passes it, the input check refuses it
    refused_over_input(["modes", str(config), "--plot", str(config)], config, capsys)
