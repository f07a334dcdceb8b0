"""The model layer from the configuration to the file (issue 20): [string], [top] and [bit] make
the model; its parameters are validated, sampled on streams keyed by name and stored; a chain's
outputs reach the file with named dimensions; every command works for a chain; the paper's
configurations are untouched."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import h5py
import numpy as np
import pytest

import drillmc
from drillmc import sampling
from drillmc.config import PARAMETER_NAMES

ROOT = Path(__file__).resolve().parents[1]
NL4 = ROOT / "configs" / "navarro_lopez_4dof.toml"
FIELD = ROOT / "configs" / "field_string.toml"
PAPER = ROOT / "configs" / "paper_step.toml"
TWO = [
    "string.J=[0.02, 0.0318]",
    "string.k=[0.2, 0.073]",
    "string.c=[1e-3, 1e-4]",
    "string.d=[0.002]",
    "simulation.dt=0.005",
    "simulation.output_dt=0.01",
    "simulation.t_end=20.0",
    "parameters.t1=8.0",
    "parameters.t2=12.0",
]


def drillmc_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "drillmc", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=900,
    )


def test_the_sections_make_the_model_and_name_its_parameters():
    config = drillmc.load_config(NL4)
    model = config.model
    assert (model.n, model.top.kind, model.law.name, model.paper) == (
        3,
        "pi",
        "karnopp_exp",
        False,
    )
    assert model.names[:3] == ("J_1", "J_2", "J_3")
    assert {"J_0", "c_r", "Omega", "k_p", "k_i", "T_max", "gamma_b", "c_b"} <= set(model.names)
    assert config.parameters["J_3"].centre() == 471.9698
    assert config.parameters["k_p"].centre() == 20000.0
    paper = drillmc.load_config(PAPER)
    assert paper.model.paper and paper.model.names == PARAMETER_NAMES


def test_a_chain_configuration_reads_back_from_its_stored_form_as_itself():
    for config in (
        drillmc.load_config(NL4),
        drillmc.load_config(FIELD),
        drillmc.load_config(None, overrides=TWO),
    ):
        back = drillmc.config_from_dict(tomllib.loads(config.to_toml()))
        assert back == config
        assert back.to_toml() == config.to_toml()


def test_parameters_override_the_sections_and_reach_every_value():
    config = drillmc.load_config(
        NL4,
        overrides=[
            "top.k_p=500",
            "parameters.k_2={distribution='uniform', support=[1000, 1200]}",
            "parameters.J_0={distribution='uniform', support=[900, 960]}",
        ],
    )
    assert config.parameters["k_p"].centre() == 500.0
    assert config.parameters["k_2"].bounds == (1000.0, 1200.0)
    assert config.parameters["J_0"].bounds == (900.0, 960.0)
    assert set(config.random_names) == {"k_2", "J_0"}


@pytest.mark.parametrize(
    "overrides, key",
    [
        (["string.x=1"], "string.x"),
        (["top.kind='motor'"], "top.kind"),
        (["bit.law='magic'"], "bit.law"),
        (["top.gain=3"], "top.gain"),
        (["string.J=[1.0, 2.0]", "string.k=[1.0]"], "string.k"),
        (["string.J=[1.0, 2.0]", "string.k=[1.0, 1.0]"], "parameters.c_1"),
        (
            ["string.J=[1.0, 2.0]", "string.k=[1.0, 1.0]", "string.c=[0, 0]", "string.d=[1, 2]"],
            "string.d",
        ),
        (["parameters.k_p=3"], "parameters.k_p"),  # not a parameter of the paper's model
        (["top.kind='pi'", "top.limit=-5"], "top.limit"),  # the user's key (issue 27)
        (["top.kind='pi'", "parameters.T_max=-5"], "parameters.T_max"),
        (["parameters.Omega=inf"], "parameters.Omega"),
    ],
)
def test_a_bad_model_setting_is_one_line_naming_it(overrides, key):
    with pytest.raises(drillmc.ConfigError) as info:
        drillmc.load_config(None, overrides=overrides)
    assert info.value.key == key
    assert "\n" not in str(info.value)


def test_a_step_too_large_for_the_strings_fastest_mode_is_refused():
    with pytest.raises(drillmc.ConfigError) as info:
        drillmc.load_config(FIELD, overrides=["simulation.dt=0.05", "simulation.output_dt=0.05"])
    assert info.value.key == "simulation.dt" and "stability limit" in info.value.message


def test_streams_are_keyed_by_name_so_adding_a_parameter_changes_no_other_column():
    """The paper's 13 keep their streams in every model; a chain's own parameter has one of its
    own; making another parameter random changes no column but its own."""
    random_T = [
        "parameters.T_cb1={distribution='truncnorm', mean=3.0, std=0.15, support=[2.4, 3.6]}"
    ]
    paper = drillmc.load_config(None, samples=64)
    chain = drillmc.load_config(None, samples=64, overrides=["top.kind='pi'", *random_T])
    P_paper, P_chain = sampling.parameter_matrix(paper), sampling.parameter_matrix(chain)
    for name in ("T_cb1", "T_cb2", "T_sb1", "T_sb2", "t1", "t2"):
        assert np.array_equal(
            P_paper[:, PARAMETER_NAMES.index(name)], P_chain[:, chain.model.index[name]]
        )
    more = drillmc.load_config(
        None,
        samples=64,
        overrides=[
            "top.kind='pi'",
            *random_T,
            "top.k_p={distribution='uniform', support=[1e4, 3e4]}",
        ],
    )
    P_more = sampling.parameter_matrix(more)
    changed = [
        n
        for n in more.model.names
        if not np.array_equal(P_more[:, more.model.index[n]], P_chain[:, chain.model.index[n]])
    ]
    assert changed == ["k_p"]


def test_the_4dof_benchmark_runs_into_a_file_every_reader_opens(tmp_path):
    out = tmp_path / "nl4.h5"
    proc = drillmc_cli("run", str(NL4), "-o", str(out), "--quiet")
    assert proc.returncode == 0, proc.stderr
    with h5py.File(out) as f:
        speed = f["speed"]
        assert speed.shape == (1, 4, 10001)
        assert [d.label or list(d.keys())[0] for d in speed.dims] == ["sample", "inertia", "time"]
        assert speed.attrs["units"] == "rad/s"
        bit = f["bit_speed"][0]
        assert np.array_equal(f["speed"][0, -1], bit)  # the bit is the last inertia
        assert (bit[5001:] == 0.0).any()  # the stiff PI keeps sticking after the WOB step
        assert f["summary/motor_torque_swing"][0] > 0.0
        assert f["parameters/k_p"][0] == 20000.0
    xr = pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf")
    ds = xr.open_dataset(out, engine="h5netcdf")
    assert ds["speed"].dims == ("sample", "inertia", "time")
    assert ds["motor_torque"].attrs["units"] == "N m"
    ds.close()
    for command in (["verify", str(out)], ["info", str(out)], ["post", str(out), "--quiet"]):
        proc = drillmc_cli(*command)
        assert proc.returncode == 0, (command, proc.stderr)


def test_a_chain_ensemble_resumes_and_runs_summary_only_to_the_same_summaries(tmp_path):
    base = ["--samples", "40", "--set", "output.chunk_samples=8", "--quiet"]
    random = ["--set", "parameters.T_sb1={distribution='uniform', support=[5.5, 7.0]}"]
    whole, parts = tmp_path / "whole.h5", tmp_path / "parts.h5"
    empty = tmp_path / "empty.toml"
    empty.write_text("")  # every default: the paper's values, the string from --set
    args = [a for o in TWO for a in ("--set", o)] + random + base
    assert drillmc_cli("run", str(empty), "-o", str(whole), *args).returncode == 0
    summary_only = tmp_path / "summary.h5"
    proc = drillmc_cli(
        "run", str(empty), "-o", str(summary_only), *args, "--set", "output.trajectories=false"
    )
    assert proc.returncode == 0, proc.stderr
    with drillmc.open_result(whole) as a, drillmc.open_result(summary_only) as b:
        for name in a.summary:
            assert np.array_equal(a.summary[name], b.summary[name], equal_nan=True), name
        assert a.summary["n_stick"].max() >= 1  # the ensemble sticks: events are exercised
    # an interrupted run resumed gives the same file's data
    config = drillmc.load_config(
        empty, samples=40, overrides=[*TWO, random[1], "output.chunk_samples=8"]
    )
    store = drillmc.store.open_run(config, parts, sampling.parameter_matrix).store
    store.close()  # a partial file with no block written
    proc = drillmc_cli("run", str(empty), "-o", str(parts), *args, "--resume")
    assert proc.returncode == 0, proc.stderr
    with h5py.File(whole) as a, h5py.File(parts) as b:
        for name in ("bit_speed", "torque_on_bit", "motor_torque", "string_torque"):
            assert np.array_equal(a[name][:], b[name][:], equal_nan=True), name


def test_a_sweep_of_a_controller_gain_and_a_sensitivity_study_of_a_chain(tmp_path):
    overrides = [
        a
        for o in [
            "top.kind='pi'",
            "top.J=0.05",
            "top.c_r=0.01",
            "top.speed=10.0",
            "top.k_p=1.0",
            "top.k_i=0.5",
            "simulation.t_end=20.0",
            "parameters.t1=8.0",
            "parameters.t2=12.0",
        ]
        for a in ("--set", o)
    ]
    empty = tmp_path / "empty.toml"
    empty.write_text("")
    proc = drillmc_cli(
        "sweep",
        str(empty),
        "-o",
        str(tmp_path / "map.h5"),
        "--grid",
        "parameters.k_p=0.1,5.0",
        "--samples",
        "8",
        "--quiet",
        *overrides,
    )
    assert proc.returncode == 0, proc.stderr
    with h5py.File(tmp_path / "map.sweep.h5") as f:
        assert f["k_p"][:].tolist() == [0.1, 5.0]
        assert f["k_p"].attrs["units"] == "N m s/rad"
    proc = drillmc_cli(
        "sensitivity",
        str(empty),
        "-o",
        str(tmp_path / "s.h5"),
        "--samples",
        "8",
        "--quiet",
        *overrides,
        "--set",
        "parameters.k_p={distribution='uniform', support=[0.1, 5.0]}",
        "--set",
        "parameters.t1=8.0",
    )
    assert proc.returncode == 0, proc.stderr
    with h5py.File(tmp_path / "s.sensitivity.h5") as f:
        assert "motor_torque_swing" in [
            s.decode() if isinstance(s, bytes) else s for s in f["summary"][:]
        ]


def test_the_field_string_from_geometry_runs():
    config = drillmc.load_config(FIELD, samples=2, overrides=["simulation.t_end=10.0"])
    assert config.model.n == 24 and config.model.top.kind == "pi"
    result = drillmc.run(config)
    assert result.trajectories["string_torque"].shape == (2, 1001)
    assert np.isfinite(result.bit_speed).all()
    assert (result.summary["nonfinite"] == 0).all()


def test_modes_prints_the_benchmarks_frequencies():
    proc = drillmc_cli("modes", str(NL4))
    assert proc.returncode == 0, proc.stderr
    for f in ("0.1365", "0.1790", "0.3168"):
        assert f in proc.stdout
    proc = drillmc_cli("modes", str(NL4), "--modes", "0")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1


def test_plot_draws_a_chain_result_and_its_analysis(tmp_path):
    out = tmp_path / "nl4.h5"
    overrides = [
        "--set",
        "simulation.t_end=30.0",
        "--set",
        "parameters.t1=20.0",
        "--set",
        "parameters.t2=20.0",
        "--samples",
        "4",
        "--set",
        "parameters.T_sb1={distribution='uniform', support=[11500.0, 12700.0]}",
    ]
    assert drillmc_cli("run", str(NL4), "-o", str(out), "--quiet", *overrides).returncode == 0
    proc = drillmc_cli("plot", str(out), "-o", str(tmp_path / "figs"))
    assert proc.returncode == 0, proc.stderr
    figures = sorted(p.name for p in (tmp_path / "figs").iterdir())
    assert figures and all(name.endswith(".png") for name in figures)


def test_a_models_stable_step_is_worked_out_once_for_its_ranges(monkeypatch):
    """Chain.stable_step keeps its result by model and ranges (equal ones, not the same
    objects): a configuration validated again reuses it, other ranges are worked out."""
    from drillmc.models import chain  # noqa: PLC0415
    from drillmc.models.chain import Chain  # noqa: PLC0415

    chain._kept_stable_step.cache_clear()  # whatever the tests before it validated
    config = drillmc.load_config(ROOT / "configs" / "navarro_lopez_4dof.toml")
    bounds = {n: p.bounds for n, p in config.parameters.items()}
    expected = config.model._stable_step(bounds)
    worked = []
    original = Chain._stable_step
    monkeypatch.setattr(
        Chain, "_stable_step", lambda self, b: worked.append(dict(b)) or original(self, b)
    )
    stiffer = {**bounds, "k_1": (bounds["k_1"][0], 7.0 * bounds["k_1"][1])}
    twin = Chain(config.model.n, config.model.law, config.model.top)
    first = twin.stable_step(dict(reversed(list(stiffer.items()))))
    assert len(worked) == 1 and worked[0] == stiffer
    assert config.model.stable_step(dict(stiffer)) == first  # an equal model and ranges
    assert len(worked) == 1
    assert first != expected  # the stiffer string's own limit, not the configured one's
    unhashable = {**bounds, "c_b": np.array(bounds["c_b"])}  # worked out, not kept
    assert config.model.stable_step(unhashable) == expected
    assert len(worked) == 2
