"""The kernel's named interface: its rows and columns are the schema's, its named tuples are
what the Python side builds and the numba side reads."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import drillmc
from drillmc import kernel, schema
from drillmc.kernel import driver, layout
from drillmc.kernel.chain import CHAIN_LANES
from drillmc.kernel.profile import SHAPE_CODES, STEP_AT_CODES, Profile
from drillmc.kernel.rk4 import Constants


def test_parameter_rows_are_the_schemas_columns():
    assert layout.N_PARAMETERS == len(schema.PARAMETER_NAMES)
    assert set(layout.PARAMETER_ROWS) == set(schema.PARAMETER_NAMES)
    for name in schema.PARAMETER_NAMES:
        # each row constant is named after its parameter (J_b -> J_B, Omega -> OMEGA)
        assert getattr(layout, name.upper()) == schema.PARAMETER_INDEX[name], name
        assert layout.PARAMETER_ROWS[name] == schema.PARAMETER_INDEX[name], name


def test_summary_columns_are_the_schemas():
    assert kernel.SUMMARY_NAMES is schema.SUMMARY_NAMES
    assert drillmc.SUMMARY_NAMES == schema.SUMMARY_NAMES
    assert layout.N_SUMMARIES == len(schema.SUMMARY_NAMES)
    assert set(layout.SUMMARY_COLUMNS) == set(schema.SUMMARY_NAMES)
    for name in schema.SUMMARY_NAMES:
        assert getattr(layout, f"S_{name.upper()}") == schema.SUMMARY_INDEX[name], name
        assert layout.SUMMARY_COLUMNS[name] == schema.SUMMARY_INDEX[name], name


@pytest.mark.parametrize(
    ("names", "size"),
    [
        (("INV_J_B", "T_JUMP", "FIRST_BREAK", "LAST_BREAK", "SLOPE_CB", "SLOPE_SB"), None),
        (
            (
                "TWIST",
                "BIT_SPEED",
                "DIRECTION",
                "STUCK",
                "T_STICK",
                "TWIST_AT_STICK",
                "T_RELEASE",
                "FAILED",
                "T_BREAKAWAY",
                "N_STICK",
                "STICK_BEFORE",
                "N_STICK_AFTER",
                "FIRST_STICK_AFTER",
                "STUCK_TIME",
                "STUCK_TIME_AFTER",
                "PEAK_SPEED",
                "MAX_SPEED_BEFORE",
                "MIN_SPEED_BEFORE",
                "MAX_SPEED_AFTER",
                "MIN_SPEED_AFTER",
                "SUM_W2",
                "SUM_T2",
                "MAX_ABS_SPEED",
                "MAX_TORQUE",
                "MAX_TORQUE_AFTER",
            ),
            "N_STATE",
        ),
        (
            (
                "STEP_T_CB",
                "STEP_DT_CB",
                "STEP_T_SB",
                "STEP_DT_SB",
                "STEP_OMEGA",
                "STEP_DOMEGA",
                "STEP_OMEGA_MID",
                "STEP_OMEGA_END",
                "ACCEL1",
                "ACCEL2",
                "ACCEL3",
                "ACCEL4",
                "OUTPUT_DECAY",
            ),
            "N_WORK",
        ),
    ],
)
def test_every_row_of_an_array_is_named_once(names, size):
    rows = [getattr(layout, name) for name in names]
    if size is None:  # the derived parameter rows follow the parameter matrix's columns
        assert rows == list(range(layout.N_PARAMETERS, layout.N_PARAMETER_ROWS))
    else:
        assert sorted(rows) == list(range(getattr(layout, size)))


def _load_layout(monkeypatch, index_name: str, index: dict[str, int]) -> None:
    """Import a fresh copy of the layout module against a changed schema index."""
    monkeypatch.setattr(schema, index_name, index)
    spec = importlib.util.spec_from_file_location("drillmc.kernel._layout_probe", layout.__file__)
    spec.loader.exec_module(importlib.util.module_from_spec(spec))


def test_a_schema_summary_the_kernel_lacks_refuses_the_import(monkeypatch):
    index = dict(schema.SUMMARY_INDEX, new_summary=len(schema.SUMMARY_INDEX))
    with pytest.raises(ImportError, match="no kernel index for the summary 'new_summary'"):
        _load_layout(monkeypatch, "SUMMARY_INDEX", index)


def test_a_schema_parameter_the_kernel_lacks_refuses_the_import(monkeypatch):
    index = dict(schema.PARAMETER_INDEX, new_parameter=len(schema.PARAMETER_INDEX))
    with pytest.raises(ImportError, match="no kernel index for the parameter 'new_parameter'"):
        _load_layout(monkeypatch, "PARAMETER_INDEX", index)


def test_a_name_the_schema_lacks_refuses_the_import(monkeypatch):
    index = {("J_B" if name == "J_b" else name): i for name, i in schema.PARAMETER_INDEX.items()}
    with pytest.raises(ImportError, match="uses the parameter 'J_b', which drillmc.schema"):
        _load_layout(monkeypatch, "PARAMETER_INDEX", index)


def test_the_named_tuples_fields():
    assert Profile._fields == ("T_cb", "dT_cb", "T_sb", "dT_sb", "Omega", "dOmega")
    assert Constants._fields == ("inv_J_b", "c", "c_b", "k", "gamma_b")
    for field in Constants._fields[1:]:  # each a parameter of the schema, read from its row
        assert getattr(layout, field.upper()) == schema.PARAMETER_INDEX[field]


@pytest.mark.parametrize("shape", ["step", "linear"])
@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_numerics_is_built_from_the_config(shape, dtype):
    config = drillmc.load_config(None, overrides=[f"transition.shape={shape}"])
    run = kernel.numerics(config, np.dtype(dtype), vector=False)
    assert run._fields == (
        "shape",
        "step_at",
        "dt",
        "steps_per_output",
        "output_dt",
        "n_times",
        "t_end",
        "refine",
        "refine_speed",
        "vector",
        "limit",
        "measured",
        "drive_mean",
        "n",
        "n_y",
        "sticks",
        "referenced",
        "top_inertia",
        "all_speeds",
        "group",
        "single",
    )
    assert run == (
        SHAPE_CODES[shape],
        STEP_AT_CODES[config.step_at],
        config.dt,
        config.steps_per_output,
        config.output_dt,
        config.n_times,
        (config.n_times - 1) * config.output_dt,
        config.refine,
        config.refine_speed,
        False,
        float(np.finfo(dtype).max),
        False,
        0.0,
        1,  # the paper's model as a chain: one inertia under a prescribed speed
        2,
        True,
        True,
        False,
        False,
        CHAIN_LANES,  # the chain's full groups; its driver sizes them for its threads
        dtype == "float32",
    )
    # exact Python types, so that numba compiles the kernel once for every configuration
    types = (int, int, float, int, float, int, float, int, float, bool, float, bool, float)
    types += (int, int, bool, bool, bool, bool, int, bool)
    assert tuple(type(v) for v in run) == types


def test_advance_passes_the_configs_numerics(monkeypatch):
    config = drillmc.load_config(None, samples=3)
    P = drillmc.parameter_matrix(config)
    calls = []
    monkeypatch.setattr(driver, "simulate_block", lambda *args: calls.append(args))
    w, T = (np.empty((3, 10), np.float32) for _ in range(2))
    summary = np.empty((3, len(drillmc.SUMMARY_NAMES)))
    kernel.advance(config, P, kernel.start(3), (0, 10), w, T, summary, vector=False)
    (args,) = calls
    assert args[1] == kernel.numerics(config, np.float32, vector=False)
    assert args[2] is None  # a constant drive: no knots (its code pruned at compile time)
    assert args[4:6] == (0, 10)


def test_both_output_dtypes_are_one_specialisation_of_the_paper_kernel():
    """A paper run stored as float32 and one in float64 (a calibration's) pass the entry
    arguments of one type, so they share its compile; the float32 outputs are the float64 ones
    rounded (the kernel works in float64 either way), the summaries the same."""
    import numba  # noqa: PLC0415

    from drillmc.kernel.bookkeeping import output_tuples  # noqa: PLC0415

    n = 70  # two groups of lanes, the second partial
    config = drillmc.load_config(None, samples=n).replace(t_end=30.0)
    P = drillmc.parameter_matrix(config)
    out, compiled = {}, []
    for dtype in (np.float64, np.float32):
        w, T = (np.empty((n, config.n_times), dtype) for _ in range(2))
        summary = np.empty((n, len(drillmc.SUMMARY_NAMES)))
        kernel.advance(config, P, kernel.start(n), (0, config.n_times), w, T, summary)
        out[dtype] = (w, T, summary)
        compiled.append(len(driver.simulate_block.signatures))
    assert compiled[1] == compiled[0]  # nothing compiled for float32
    arguments = [
        numba.typeof(output_tuples(kernel.numerics(config, dtype), out[dtype][:2]))
        for dtype in out
    ]
    assert arguments[0] == arguments[1]
    wide, narrow = out[np.float64], out[np.float32]
    for a, b in zip(wide[:2], narrow[:2], strict=True):
        assert b.dtype == np.float32 and np.array_equal(b, a.astype(np.float32))
    assert np.array_equal(wide[2], narrow[2], equal_nan=True)


def test_advance_refuses_a_summary_of_the_wrong_width():
    config = drillmc.load_config(None, samples=3)
    P = drillmc.parameter_matrix(config)
    w, T = (np.empty((3, 10)) for _ in range(2))
    with pytest.raises(ValueError, match="summary"):
        kernel.advance(config, P, kernel.start(3), (0, 10), w, T, np.empty((3, 5)))


def test_every_summary_column_is_filled_with_its_quantity():
    # Each column written (none left at the sentinel) and holding what its name says.
    config = drillmc.load_config(None, samples=70).replace(t_end=40.0)
    P = drillmc.parameter_matrix(config)
    n = len(P)
    sentinel = -12345.0
    out = (
        np.full((n, config.n_times), sentinel),
        np.full((n, config.n_times), sentinel),
        np.full((n, len(drillmc.SUMMARY_NAMES)), sentinel),
    )
    w, T, S = drillmc.integrate(config, P, out=out)
    assert not (S == sentinel).any()
    col = schema.SUMMARY_INDEX
    assert (S[:, col["nonfinite"]] == 0).all()
    assert np.array_equal(S[:, col["peak_speed"]], w.max(axis=1))
    trapezoid = config.output_dt * ((w**2).sum(axis=1) - 0.5 * (w[:, 0] ** 2 + w[:, -1] ** 2))
    np.testing.assert_allclose(S[:, col["int_w2"]], trapezoid, rtol=1e-12)
    trapezoid = config.output_dt * ((T**2).sum(axis=1) - 0.5 * (T[:, 0] ** 2 + T[:, -1] ** 2))
    np.testing.assert_allclose(S[:, col["int_T2"]], trapezoid, rtol=1e-12)
    stuck = (w == 0).mean(axis=1)
    np.testing.assert_allclose(S[:, col["stuck_fraction"]], stuck, atol=0.01)
    t = np.arange(config.n_times) * config.output_dt
    first_slip = t[np.argmax(w != 0, axis=1)]
    assert (np.abs(S[:, col["t_breakaway"]] - first_slip) <= config.output_dt).all()
    assert (S[:, col["n_stick"]] == np.round(S[:, col["n_stick"]])).all()
    assert S[:, col["n_stick"]].max() > 0
    for name in ("stick_slip_before", "stick_slip_after"):
        assert set(np.unique(S[:, col[name]])) <= {0.0, 1.0}
    omega = P[:, schema.PARAMETER_INDEX["Omega"]]
    severity = (w.max(axis=1) - w.min(axis=1)) / (2 * omega)
    for name in ("severity_before", "severity_after"):
        assert (S[:, col[name]] >= 0).all() and (S[:, col[name]] <= severity + 1e-12).all()
    late = t >= t[-1] - 10.0
    after = (w[:, late].max(axis=1) - w[:, late].min(axis=1)) / (2 * omega)
    np.testing.assert_array_equal(S[:, col["severity_after"]], after)
    np.testing.assert_array_equal(S[:, col["max_torque"]], np.abs(T).max(axis=1))
    # the run ends before every sample's t2 (about 70 s): nothing lies in [t2, t_end]
    assert (P[:, schema.PARAMETER_INDEX["t2"]] > t[-1]).all()
    for name in ("stick_slip_period", "stuck_fraction_after", "max_torque_after"):
        assert (S[:, col[name]] == 0).all(), name


def test_a_misplaced_kernel_index_refuses_the_import():
    # a slip in the kernel's own table (two constants swapped) is caught as well
    columns = dict(
        layout.SUMMARY_COLUMNS, peak_speed=layout.S_N_STICK, n_stick=layout.S_PEAK_SPEED
    )
    with pytest.raises(ImportError, match="the summary 'n_stick' at the wrong index"):
        layout._check_covers("summary", columns, schema.SUMMARY_INDEX)


@pytest.mark.parametrize(
    "config_name, overrides",
    [
        ("paper_step.toml", ["simulation.t_end=40.0"]),
        ("navarro_lopez_4dof.toml", ["simulation.t_end=20.0", "top.limit=9000.0"]),
        ("rig_best.toml", ["simulation.t_end=2.0"]),
    ],
)
def test_integrate_runs_any_model_as_a_run_does(config_name, overrides):
    """``drillmc.integrate`` takes any model's parameter rows and gives what ``drillmc.run``
    stores of them, bit for bit: every trajectory by name and the summaries, unpacking as the
    bit speed, the torque on bit and the summaries."""
    root = Path(__file__).resolve().parents[1]
    config = drillmc.load_config(root / "configs" / config_name, samples=3, overrides=overrides)
    done = drillmc.integrate(config, drillmc.parameter_matrix(config))
    assert isinstance(done, kernel.Integration)
    assert set(done.outputs) == {f.name for f in config.model.outputs(config.speeds == "all")}
    w, T, S = done
    assert w is done.outputs["bit_speed"] and T is done.outputs["torque_on_bit"]
    assert S.shape == (3, len(config.model.summaries)) and done[2] is S
    ran = drillmc.run(config)
    for name, array in done.outputs.items():
        np.testing.assert_array_equal(array, ran.trajectories[name], err_msg=name, strict=True)
    for j, field in enumerate(config.model.summaries):
        np.testing.assert_array_equal(S[:, j], ran.summary[field.name], err_msg=field.name)
