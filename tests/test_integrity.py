"""Issue 27, what a hostile user still breaks in the files' integrity: a flipped bit in a
result's axes or attributes, or in a fit's attributes, is refused by ``verify`` naming it (and
by every reader); ``compare`` verifies its inputs, takes its output's lock first, decides "the
same comparison" by the fits' content and keeps its name rule on every file it writes; no
command writes over one of its own inputs."""

from __future__ import annotations

import json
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
    "paper": (PAPER, ["--samples", "40", "--set", "simulation.t_end=10.0", "--set",
                      "output.chunk_samples=16"]),
    "chain": (NL4, ["--samples", "2", "--set", "simulation.t_end=2.0"]),
}  # fmt: skip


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
        expected = {"/time", "/sample", "@config", "@seed", "@n_times", "@drillmc_version",
                    "/time@units"} | {f"/parameters/{n}" for n in f["parameters"]}
        if which == "chain":
            expected |= {"/inertia", "/speed@units"}
        assert expected <= set(table)
        assert "@complete" not in table and "/bit_speed" not in table  # a block's, or mutable
    assert main(["verify", str(path), "--quiet"]) == 0


@pytest.mark.parametrize("item", ["/time", "/inertia", "/sample", "/parameters/c_b", "@config",
                                  "@seed", "/time@units"])  # fmt: skip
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
