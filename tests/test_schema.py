"""One schema names everything stored; reading never imports numba; one store interface."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

import drillmc
from drillmc import post, schema
from drillmc.cli import main
from drillmc.store import HDF5Store, MemoryStore, Store

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper_step.toml"
SMALL = [
    "--samples",
    "40",
    "--set",
    "simulation.t_end=10.0",
    "--set",
    "output.chunk_samples=16",
    "--quiet",
]


@pytest.fixture(scope="module")
def result(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("schema") / "run.h5"
    assert main(["run", str(PAPER), "-o", str(out), *SMALL]) == 0
    return out


def test_the_result_file_holds_the_schema_in_its_order(result):
    with h5py.File(result, "r") as f:
        assert tuple(f["parameters"]) == tuple(sorted(schema.PARAMETER_NAMES))  # h5py sorts
        for field in schema.PARAMETERS:
            assert f["parameters"][field.name].attrs["units"] == field.units
        for field in schema.SUMMARIES:
            ds = f["summary"][field.name]
            assert ds.dtype == np.dtype(field.dtype) and ds.attrs["units"] == field.units
            assert ds.attrs["long_name"] == field.long_name
        for field in schema.TRAJECTORIES:
            assert f[field.name].attrs["units"] == field.units
    assert set(drillmc.SUMMARY_NAMES) == {f.name for f in schema.SUMMARIES}


def test_the_analysis_file_holds_the_schema(result):
    assert main(["post", str(result), "--quiet"]) == 0
    with h5py.File(post.analysis_path(result), "r") as f:
        for var in schema.POST:
            assert f[var.name].attrs["units"] == var.units, var.name
            assert len(f[var.name].dims) == len(var.dims)
        assert set(f) == {var.name for var in schema.POST}


BLOCK_NUMBA = """
import sys
class Block:
    def find_spec(self, name, path, target=None):
        if name.split('.')[0] == 'numba':
            raise ImportError('numba is not installed here')
sys.meta_path.insert(0, Block())
from drillmc.cli import main
import drillmc
codes = [main(c) for c in {commands!r}]
with drillmc.open_result({path!r}) as r:
    assert r.complete
print(codes, sorted(m for m in sys.modules if m.split('.')[0] == 'numba'))
"""


def test_reading_never_imports_numba(result, tmp_path):
    commands = [
        ["info", str(result)],
        ["post", str(result), "--quiet"],
        ["plot", str(result), "-o", str(tmp_path / "figs"), "--quiet"],
        ["verify", str(result), "--quiet"],
        ["verify", str(post.analysis_path(result)), "--quiet"],
    ]
    code = BLOCK_NUMBA.format(commands=commands, path=str(result))
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "[0, 0, 0, 0, 0] []"


def test_both_stores_implement_the_one_interface():
    for cls in (MemoryStore, HDF5Store):
        assert issubclass(cls, Store)
        assert not getattr(cls, "__abstractmethods__", set())


def test_every_stored_name_has_units():
    for table in (schema.PARAMETERS, schema.SUMMARIES, schema.TRAJECTORIES, schema.POST):
        for item in table:
            assert schema.units(item.name) == item.units
    names = [f.name for f in schema.PARAMETERS + schema.SUMMARIES + schema.TRAJECTORIES]
    assert len(names) == len(set(names))
