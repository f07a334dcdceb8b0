"""Bad input, fuzzed: every case is a clean one-line error (exit 2, no file) or a valid run whose
every stored value is finite (a sample flagged non-finite aside)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import drillmc
from drillmc.cli import main
from drillmc.config import DEFAULTS, PARAMETER_NAMES

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper_step.toml"
FUZZ = settings(
    max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)

scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**15), 10**15),
    st.floats(-1e-3, 1e-3),
    st.sampled_from([0, -1, 1e300, -1e300, 1e-300, 5e-324]),
    st.text(max_size=6),
    st.booleans(),
)
values = st.one_of(
    scalars,
    st.lists(
        st.one_of(st.floats(-100, 100), st.integers(-5, 100), st.text(max_size=2)), max_size=3
    ),
    st.dictionaries(
        st.sampled_from(["distribution", "mean", "std", "support", "file", "x"]),
        st.one_of(
            scalars,
            st.sampled_from(["truncnorm", "uniform", "table", "gauss"]),
            st.lists(st.floats(-10, 100), max_size=3),
        ),
        max_size=5,
    ),
)


def _not_in(low: float, high: float):
    """The scalars without the numbers in ``(low, high)``: for a key whose valid values there
    make a run long (a ``t_end`` of 1e6 s is 2e8 output times, minutes and gigabytes)."""

    def keep(value) -> bool:
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        return not (number and low < value < high)

    return scalars.filter(keep)


# Keys whose valid values would make a run long: fuzzed with bad values or short valid ones.
# A t_end of 1e15 s is always refused: output_dt is at most 1e6 steps of at most 0.1 s, so it
# makes more than 2**31 output times.
TIMING = {
    "simulation.t_end": st.one_of(
        _not_in(2.0, math.inf), st.sampled_from([0.5, 1.0, 2.0, 1e15, 1e300])
    ),
    "simulation.dt": st.one_of(scalars, st.sampled_from([0.0025, 0.005, 0.01])),
    "simulation.output_dt": st.one_of(
        _not_in(1e-12, 1e-4), st.sampled_from([0.005, 0.01, 0.02, 0.5])
    ),
    "simulation.n_samples": st.one_of(scalars, st.sampled_from([1, 2, 3, 10**9, 10**13])),
    "simulation.refine": st.one_of(scalars, st.sampled_from([1, 2, 4, 8])),
    "output.chunk_samples": st.one_of(scalars, st.sampled_from([1, 2, 64])),
    "output.chunk_times": st.one_of(scalars, st.sampled_from([1, 7, 1024])),
}
OTHER_KEYS = (
    [
        f"{section}.{key}"
        for section, table in DEFAULTS.items()
        for key in table
        if f"{section}.{key}" not in TIMING
    ]
    + [f"parameters.{n}.{f}" for n in PARAMETER_NAMES for f in ("mean", "std", "support")]
    + [
        "simulation.nonsense",
        "nosection.key",
        "parameters.T_xx",
        "parameters",
        "output",
    ]
)


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"


overrides = st.lists(
    st.one_of(
        st.tuples(st.sampled_from(OTHER_KEYS), values),
        st.sampled_from(list(TIMING)).flatmap(lambda k: st.tuples(st.just(k), TIMING[k])),
    ),
    max_size=4,
)
names = st.text(
    st.characters(blacklist_categories=("Cs", "Cc"), blacklist_characters="/\\"),
    min_size=1,
    max_size=12,
).filter(lambda s: s not in (".", ".."))


def _check(code: int, err: str, out: Path) -> None:
    partial = out.with_name(out.name + ".partial")
    if code == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("drillmc: error: "), err
        assert not out.exists() and not partial.exists()
        return
    if code == 1:  # every sample left the finite range: said in one line, the file complete
        assert err.count("\n") == 1 and "left the finite range" in err, err
        with h5py.File(out, "r") as f:
            assert f.attrs["complete"] == 1 and (f["summary/nonfinite"][:] != 0).all()
        return
    assert code == 0, err
    with h5py.File(out, "r") as f:
        assert f.attrs["complete"] == 1
        valid = f["summary/nonfinite"][:] == 0
        for name in ("bit_speed", "torque_on_bit"):
            if name in f:  # not in a summary-only run
                assert np.isfinite(f[name][:][valid]).all(), name
        for name in f["summary"]:
            assert np.isfinite(f["summary"][name][:][valid]).all(), name
        for name in f["parameters"]:
            assert np.isfinite(f["parameters"][name][:]).all(), name


@FUZZ
@given(sets=overrides, name=names)
def test_fuzzed_overrides(sets, name, tmp_path_factory, capsys):
    tmp = tmp_path_factory.mktemp("fuzz")
    out = tmp / f"{name}.h5"
    args = [
        "run",
        str(PAPER),
        "-o",
        str(out),
        "--quiet",
        "--samples",
        "2",
        "--set",
        "simulation.t_end=1.0",
    ]
    for key, value in sets:
        args += ["--set", f"{key}={_toml(value)}"]
    code = main(args)
    _check(code, capsys.readouterr().err, out)


@FUZZ
@given(
    header=st.lists(st.sampled_from([*PARAMETER_NAMES, "junk", ""]), min_size=0, max_size=4),
    rows=st.lists(
        st.lists(
            st.one_of(
                st.floats(allow_nan=True, allow_infinity=True).map(repr),
                st.floats(0.001, 100).map(repr),
                st.text(max_size=3),
            ),
            max_size=5,
        ),
        max_size=4,
    ),
)
def test_fuzzed_parameter_tables(header, rows, tmp_path_factory, capsys):
    tmp = tmp_path_factory.mktemp("csv")
    table = tmp / "p.csv"
    table.write_text("\n".join(",".join(r) for r in [header, *rows]) + "\n")
    out = tmp / "out.h5"
    code = main(
        [
            "run",
            str(PAPER),
            "-o",
            str(out),
            "--quiet",
            "--parameters",
            str(table),
            "--set",
            "simulation.t_end=1.0",
        ]
    )
    _check(code, capsys.readouterr().err, out)


@pytest.mark.parametrize(
    "sets",
    [
        ["parameters.c_b=1e-9", "parameters.c=0"],  # very low damping
        [
            "parameters.T_cb1=5.999",
            "parameters.T_sb1=6.0",
            "parameters.T_cb2=7.999",
            "parameters.T_sb2=8.0",
        ],  # T_cb close to T_sb
        ["parameters.Omega=2000.0"],
        ["parameters.Omega=0.01"],
        ["parameters.Omega=0.0"],  # never breaks away
        ["parameters.Omega=-20.0"],  # turning the other way
        ["parameters.gamma_b=0.0"],
        ["parameters.T_sb1=0.0", "parameters.T_cb1=0.0"],  # no friction in layer 1
        ["parameters.k=1e6", "simulation.dt=0.0001", "simulation.output_dt=0.01"],
    ],
)
def test_extreme_but_valid_physics(sets, tmp_path, capsys):
    out = tmp_path / "extreme.h5"
    args = [
        "run",
        str(PAPER),
        "-o",
        str(out),
        "--quiet",
        "--samples",
        "4",
        "--set",
        "simulation.t_end=20.0",
    ]
    for s in sets:
        args += ["--set", s]
    code = main(args)
    err = capsys.readouterr().err
    _check(code, err, out)
    if code == 0:
        with drillmc.open_result(out) as r:
            assert r.complete


def test_never_breaking_away_is_finite(tmp_path):
    out = tmp_path / "stuck.h5"
    assert (
        main(
            [
                "run",
                str(PAPER),
                "-o",
                str(out),
                "--quiet",
                "--samples",
                "2",
                "--set",
                "parameters.Omega=0.0",
                "--set",
                "simulation.t_end=5.0",
            ]
        )
        == 0
    )
    with drillmc.open_result(out) as r:
        assert np.all(r.bit_speed[:] == 0.0)
        assert np.all(r.summary["t_breakaway"] == 5.0)
        assert np.all(r.summary["stuck_fraction"] == 1.0)
        assert np.all(r.summary["severity_after"] == 0.0)


sections = st.dictionaries(
    st.sampled_from([*DEFAULTS, "junk"]),
    st.one_of(
        st.dictionaries(
            st.sampled_from([*(k for t in DEFAULTS.values() for k in t), "junk"]),
            values,
            max_size=4,
        ),
        scalars,
    ),
    max_size=3,
)


def _toml_file(raw: dict) -> str:
    lines = []
    for section, table in raw.items():
        if not isinstance(table, dict):
            lines.insert(0, f"{section} = {_toml(table)}")
            continue
        lines.append(f"[{section}]")
        for key, value in table.items():
            if f"{section}.{key}" in TIMING:
                value = 1.0 if key == "t_end" else value
                if key in ("dt", "output_dt") and isinstance(value, int | float) and value < 1e-3:
                    value = 0.005  # a valid tiny step would make a long run, not a bug
            lines.append(f"{key} = {_toml(value)}")
    return "\n".join(lines) + "\n"


@FUZZ
@given(raw=sections)
def test_fuzzed_configuration_files(raw, tmp_path_factory, capsys):
    tmp = tmp_path_factory.mktemp("toml")
    config = tmp / "c.toml"
    config.write_text(_toml_file(raw))
    out = tmp / "out.h5"
    code = main(
        [
            "run",
            str(config),
            "-o",
            str(out),
            "--quiet",
            "--samples",
            "2",
            "--set",
            "simulation.t_end=1.0",
        ]
    )
    _check(code, capsys.readouterr().err, out)
