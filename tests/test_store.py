"""The HDF5 file: names, units, dimensions, the stored configuration; and the in-memory twin."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import h5py
import numpy as np
import pytest

import drillmc
from drillmc.cli import main
from drillmc.config import PARAMETER_NAMES, PARAMETER_UNITS
from drillmc.schema import SUMMARIES
from drillmc.store import open_run

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper_step.toml"
SMALL = ["--samples", "20", "--set", "simulation.t_end=8.0", "--quiet"]


@pytest.fixture(scope="module")
def small_file(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("store") / "small.h5"
    # 20 samples in blocks of 8: the last block is short
    args = ["run", str(PAPER), "-o", str(out), *SMALL, "--set", "output.chunk_samples=8"]
    assert main(args) == 0
    return out


def test_layout_names_units_and_attributes(small_file):
    with h5py.File(small_file, "r") as f:
        assert f["time"].shape == (801,) and f["time"].attrs["units"] == "s"
        assert f["time"][-1] == 8.0 and f["time"][0] == 0.0
        assert np.array_equal(f["sample"][:], np.arange(20))
        for name, units in (("bit_speed", "rad/s"), ("torque_on_bit", "N m")):
            ds = f[name]
            assert ds.shape == (20, 801) and ds.dtype == np.float32
            assert ds.attrs["units"] == units and ds.attrs["long_name"]
            assert ds.chunks == (8, 801)
            assert [d.label or d[0].name for d in ds.dims] == ["/sample", "/time"]
            assert np.isfinite(ds[:]).all()
        for name in PARAMETER_NAMES:
            ds = f["parameters"][name]
            assert ds.shape == (20,) and ds.attrs["units"] == PARAMETER_UNITS[name]
        for name, dtype, units in ((f.name, f.dtype, f.units) for f in SUMMARIES):
            ds = f["summary"][name]
            assert ds.dtype == np.dtype(dtype) and ds.attrs["units"] == units
        assert f["summary/nonfinite"][:].sum() == 0
        for key in ("config", "drillmc_version", "seed", "n_samples", "n_times"):
            assert key in f.attrs
        assert f.attrs["complete"] == 1 and f.attrs["n_samples"] == 20
        assert f.attrs["n_times"] == 801 and f["progress/block_done"][:].tolist() == [1, 1, 1]


def test_xarray_gives_labelled_arrays(small_file):
    xr = pytest.importorskip("xarray")
    with xr.open_dataset(small_file, engine="h5netcdf") as ds:
        assert ds["bit_speed"].dims == ("sample", "time")
        assert ds["bit_speed"].attrs["units"] == "rad/s"
        assert float(ds["time"][-1]) == 8.0
        assert ds.sizes == {"sample": 20, "time": 801}
    with xr.open_dataset(small_file, engine="h5netcdf", group="parameters") as ds:
        assert ds["T_cb1"].dims == ("sample",) and ds["T_cb1"].attrs["units"] == "N m"
    with xr.open_dataset(small_file, engine="h5netcdf", group="summary") as ds:
        assert ds["stick_slip_after"].dtype == np.int8


NL4 = PAPER.with_name("navarro_lopez_4dof.toml")


@pytest.mark.parametrize(
    "config_file, overrides",
    [
        (PAPER, []),
        (
            PAPER,
            [
                "output.dtype='float64'",
                "output.compression='gzip'",
                "simulation.seed=18446744073709551615",
            ],
        ),
        (PAPER, ["output.trajectories=false"]),
        (NL4, ["output.speeds='all'"]),
        (PAPER, ["drive.top_speed=DRIVE"]),
    ],
    ids=["paper", "float64-gzip-big-seed", "summary-only", "chain-speeds", "drive"],
)
def test_to_xarray_of_a_result_in_memory_is_the_file_s_dataset(tmp_path, config_file, overrides):
    """Issue 27 point 36: a Result in memory had no route to xarray. Its Dataset is the one
    xarray opens from the file the same run writes: same variables, dims, coordinates,
    values and attributes, root and groups."""
    xr = pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf")
    drive = tmp_path / "drive.csv"
    t = np.arange(0.0, 3.01, 0.5)
    np.savetxt(drive, np.c_[t, 10.0 + t], delimiter=",", header="time,top_speed", comments="")
    overrides = [o.replace("DRIVE", str(drive)) for o in overrides]
    config = drillmc.load_config(
        config_file, samples=5, overrides=["simulation.t_end=3.0", *overrides]
    )
    memory = drillmc.run(config)
    out = tmp_path / "r.h5"
    drillmc.run(config, out).close()
    for group in (None, "parameters", "summary"):
        ours = memory.to_xarray(group)
        with xr.open_dataset(out, engine="h5netcdf", group=group) as opened:
            theirs = opened.load()
            # the file's own integrity record (the CRC32s of its stored items) is the file's
            assert ("checksums" in theirs.attrs) == (group is None)
            theirs.attrs.pop("checksums", None)
            xr.testing.assert_identical(ours, theirs)
            assert {k: type(v) for k, v in ours.attrs.items()} == {
                k: type(v) for k, v in theirs.attrs.items()
            }
            for name in ours.variables:
                assert ours[name].dtype == theirs[name].dtype, name
    ds = memory.to_xarray()
    assert ds.attrs["complete"] == 1 and ds.attrs["config"] == config.to_toml()
    if config.trajectories:
        assert ds["bit_speed"].values is memory.bit_speed  # wrapped, not copied
    with drillmc.open_result(out) as result, result.to_xarray() as lazy:
        lazy = lazy.load()
        assert lazy.attrs.pop("checksums")  # the file's own, as above
        xr.testing.assert_identical(lazy, ds)


def test_to_xarray_without_xarray_says_what_to_install(monkeypatch):
    import builtins

    from drillmc.errors import ConfigError

    result = drillmc.run(drillmc.load_config(PAPER, samples=2, overrides=["simulation.t_end=1.0"]))
    real = builtins.__import__

    def no_xarray(name, *args, **kwargs):
        if name == "xarray" or name.startswith("xarray."):
            raise ImportError(name)
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_xarray)
    with pytest.raises(ConfigError, match="needs xarray: pip install xarray h5netcdf"):
        result.to_xarray()
    monkeypatch.undo()
    with pytest.raises(ConfigError, match="'progress' is not None"):
        result.to_xarray("progress")


def test_stored_config_is_the_effective_one_and_reruns(small_file, tmp_path):
    with h5py.File(small_file, "r") as f:
        text = f.attrs["config"]
        first = {k: f[k][:] for k in ("bit_speed", "torque_on_bit")}
    raw = tomllib.loads(text)
    assert raw["simulation"]["n_samples"] == 20 and raw["simulation"]["t_end"] == 8.0
    assert raw["output"]["chunk_samples"] == 8
    saved = tmp_path / "effective.toml"
    saved.write_text(text)
    again = tmp_path / "again.h5"
    assert main(["run", str(saved), "-o", str(again), "--quiet"]) == 0
    with h5py.File(again, "r") as f:
        for key, value in first.items():
            assert np.array_equal(f[key][:], value)


def test_memory_run_equals_file(small_file):
    config = drillmc.load_config(
        PAPER, samples=20, overrides=["simulation.t_end=8.0", "output.chunk_samples=8"]
    )
    result = drillmc.run(config)
    with drillmc.open_result(small_file) as stored:
        assert stored.complete and result.complete
        assert np.array_equal(stored.bit_speed[:], result.bit_speed)
        assert np.array_equal(stored.torque_on_bit[:], result.torque_on_bit)
        for name in drillmc.SUMMARY_NAMES:
            np.testing.assert_array_equal(stored.summary[name], result.summary[name])
        for name in PARAMETER_NAMES:
            assert np.array_equal(stored.parameters[name], result.parameters[name])


def test_block_size_and_threads_do_not_change_results(tmp_path):
    env = dict(os.environ)
    outputs = []
    for threads, block in ((1, 5), (2, 16), (2, 128)):
        out = tmp_path / f"t{threads}-b{block}.h5"
        env["NUMBA_NUM_THREADS"] = str(threads)
        subprocess.run(
            [
                sys.executable,
                "-m",
                "drillmc",
                "run",
                str(PAPER),
                "-o",
                str(out),
                "--samples",
                "33",
                "--set",
                "simulation.t_end=40.0",
                "--set",
                f"output.chunk_samples={block}",
                "--quiet",
            ],
            env=env,
            check=True,
        )
        outputs.append(out)
    with h5py.File(outputs[0], "r") as a:
        for other in outputs[1:]:
            with h5py.File(other, "r") as b:
                for group in ("bit_speed", "torque_on_bit", "parameters", "summary"):
                    names = (
                        [group]
                        if isinstance(a[group], h5py.Dataset)
                        else [f"{group}/{n}" for n in a[group]]
                    )
                    for name in names:
                        assert np.array_equal(a[name][:], b[name][:], equal_nan=True), name


def test_nonfinite_sample_is_flagged_not_stored():
    config = drillmc.load_config(PAPER, samples=3, overrides=["simulation.t_end=6.0"])
    P = drillmc.parameter_matrix(config)
    P[1, 0] = 0.0  # J_b = 0 (refused by validation; forced here through the API)
    w, T, S = drillmc.integrate(config, P)
    flag = S[:, drillmc.SUMMARY_NAMES.index("nonfinite")]
    assert flag.tolist() == [0.0, 1.0, 0.0]
    assert np.isnan(w[1]).all() and np.isnan(T[1]).all()
    assert np.isfinite(w[[0, 2]]).all()


def test_float64_and_gzip(tmp_path):
    out = tmp_path / "f64.h5"
    # chunks of 300 output times: three windows, the last one short
    assert (
        main(
            [
                "run",
                str(PAPER),
                "-o",
                str(out),
                *SMALL,
                "--set",
                "output.dtype=float64",
                "--set",
                "output.compression=gzip",
                "--set",
                "output.chunk_times=300",
            ]
        )
        == 0
    )
    config = drillmc.load_config(PAPER, samples=20, overrides=["simulation.t_end=8.0"])
    w, _, _ = drillmc.integrate(config, drillmc.parameter_matrix(config), dtype="float64")
    with h5py.File(out, "r") as f:
        assert f["bit_speed"].dtype == np.float64 and f["bit_speed"].compression == "gzip"
        assert f["bit_speed"].chunks[1] == 300
        assert np.array_equal(f["bit_speed"][:], w)


def test_force_overwrites(small_file, tmp_path):
    out = tmp_path / "o.h5"
    out.write_bytes(b"old")
    assert (
        main(
            [
                "run",
                str(PAPER),
                "-o",
                str(out),
                "--samples",
                "2",
                "--force",
                "--quiet",
                "--set",
                "simulation.t_end=1.0",
            ]
        )
        == 0
    )
    with h5py.File(out, "r") as f:
        assert f.attrs["complete"] == 1


def test_open_result_errors(tmp_path):
    with pytest.raises(drillmc.StoreError, match="does not exist"):
        drillmc.open_result(tmp_path / "none.h5")
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"not hdf5 at all")
    with pytest.raises(drillmc.StoreError, match="not a readable HDF5"):
        drillmc.open_result(junk)
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = 1
    with pytest.raises(drillmc.StoreError, match="not a drillmc result"):
        drillmc.open_result(other)


def _raw_data(file: h5py.File) -> list[tuple[int, int]]:
    """(offset, size) of every dataset's raw data in the file: its chunks, or its one block."""
    regions = []

    def visit(name, obj):
        if not isinstance(obj, h5py.Dataset):
            return
        if obj.chunks is None:
            regions.append((obj.id.get_offset(), obj.id.get_storage_size()))
        else:
            for k in range(obj.id.get_num_chunks()):
                info = obj.id.get_chunk_info(k)
                regions.append((info.byte_offset, info.size))

    file.visititems(visit)
    return regions


def test_writing_blocks_changes_raw_data_only(tmp_path):
    # After creation a run writes no HDF5 metadata, so a kill at any moment leaves a file that
    # opens; whole chunks are written directly, edge chunks included (20 samples in blocks of
    # 8, 801 output times in chunks of 300), and read back as the kernel computed them.
    config = drillmc.load_config(
        PAPER,
        samples=20,
        overrides=["simulation.t_end=8.0", "output.chunk_samples=8", "output.chunk_times=300"],
    )
    P = drillmc.parameter_matrix(config)
    w, T, S = drillmc.integrate(config, P)
    path = tmp_path / "raw.h5"
    store = open_run(config, path, lambda _: P).store
    before = np.frombuffer(store.partial.read_bytes(), np.uint8)
    for i in range(3):
        rows = slice(8 * i, min(20, 8 * i + 8))
        store.write_block(i, {"bit_speed": w[rows], "torque_on_bit": T[rows]}, S[rows])
    after = np.frombuffer(store.partial.read_bytes(), np.uint8)
    metadata = np.ones(after.size, bool)
    for offset, size in _raw_data(store.file):
        metadata[offset : offset + size] = False
    assert after.size == before.size
    assert np.array_equal(after[metadata], before[metadata])
    assert not np.array_equal(after, before)
    store.finalize()
    store.close()
    with drillmc.open_result(path) as r:
        assert r.bit_speed.chunks == (8, 300)
        assert np.array_equal(r.bit_speed[:], w) and np.array_equal(r.torque_on_bit[:], T)


def test_flagged_sample_is_blank_in_every_window(tmp_path):
    # A sample whose outputs leave float32's range is flagged and stored as NaN at every output
    # time, though the run writes it window by window (201 output times in chunks of 50).
    out = tmp_path / "flagged.h5"
    assert (
        main(
            [
                "run",
                str(PAPER),
                "-o",
                str(out),
                "--samples",
                "3",
                "--quiet",
                "--set",
                "simulation.t_end=2.0",
                "--set",
                "output.chunk_times=50",
                "--set",
                "parameters.Omega=4.7e38",
            ]
        )
        == 1
    )
    # 1: the file is written, but every sample left the finite range (said on stderr)
    with h5py.File(out, "r") as f:
        assert f["bit_speed"].chunks == (3, 50)
        assert (f["summary/nonfinite"][:] == 1).all()
        assert np.isnan(f["bit_speed"][:]).all() and np.isnan(f["torque_on_bit"][:]).all()
