"""Every numeric setting of every section is a grid axis that the kernel runs.

0.9.0 swept ``top.k_p``, ``top.speed`` and ``bit.gamma_b`` in name only: the model sections'
values are parameters, and ``[parameters]`` (where the stored configuration keeps them) won
over the cell's setting, so every cell ran the configured value. Each axis is checked here
where the kernel reads it: a model section's setting in the parameter matrix's column of the
parameter it sets (the kernel's only input of it), a setting of the numerics in the cell's
configuration; and, end to end, a sweep's cell is the plain run of ``--set KEY=VALUE``.
"""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
from conftest import CONFIGS

import drillmc
from drillmc.config import load_config, with_study
from drillmc.design import Grid, dim_name
from drillmc.errors import ConfigError
from drillmc.laws import LAWS
from drillmc.models.sections import SECTION_FIELDS
from drillmc.sampling import parameter_matrix
from drillmc.sweep import axis_label
from drillmc.tops import TOPS

FOUR_DOF = CONFIGS / "navarro_lopez_4dof.toml"
FIELD = CONFIGS / "field_string.toml"
SHORT = ["simulation.t_end=1.0", "simulation.output_dt=0.01"]


def cells_matrix(config: drillmc.Config, key: str, values: tuple[float, ...]) -> np.ndarray:
    """The parameter matrix of a sweep of ``key`` over ``values`` (2 samples a cell), as
    ``(cell, sample, column)``."""
    study = with_study(config.replace(n_samples=2), Grid((key,), (values,)))
    return parameter_matrix(study).reshape(len(values), 2, -1)


def assert_column_swept(config: drillmc.Config, key: str, name: str, values) -> None:
    """A sweep of ``key`` runs each cell at its value in the column of ``name``, and changes
    no other column."""
    P = cells_matrix(config, key, values)
    column = config.model.index[name]
    for c, value in enumerate(values):
        np.testing.assert_array_equal(P[c, :, column], value, err_msg=f"{key}, cell {c}")
    others = np.delete(P, column, axis=2)
    np.testing.assert_array_equal(others[0], others[1], err_msg=f"{key} moved another column")


def _two_values(spec) -> tuple[float, float]:
    """Two valid values of a parameter: above its lower bound, near its default."""
    base = spec.default if isinstance(spec.default, float) and np.isfinite(spec.default) else 1.0
    base = abs(base) if base else 1.0
    return (float(base * 1.25), float(base * 1.5))


def chain(top: dict | None = None, bit: dict | None = None) -> drillmc.Config:
    """The 4-DOF benchmark, 1 s of it, with another ``[top]`` or ``[bit]`` table, at a step
    every top's filters allow."""
    raw = tomllib.loads(FOUR_DOF.read_text())
    raw["top"] = top if top is not None else raw["top"]
    raw["bit"] = bit if bit is not None else raw["bit"]
    if bit is not None:  # the law's own parameters at their defaults
        raw["parameters"] = {"c_b": 50.0, "t1": 0.5, "t2": 0.5}
    return drillmc.config_from_dict(raw, overrides=[*SHORT, "simulation.dt=0.001"])


@pytest.mark.parametrize("kind", sorted(TOPS))
def test_every_top_setting_is_a_column_the_kernel_reads(kind):
    config = chain(top={"kind": kind, "J": 930.0} if TOPS[kind].inertia else {"kind": kind})
    for spec in TOPS[kind].parameters:
        values = (20000.0, 30000.0) if spec.name == "T_max" else _two_values(spec)
        assert_column_swept(config, f"top.{spec.setting}", spec.name, values)


@pytest.mark.parametrize("law", sorted(LAWS))
def test_every_law_setting_is_a_column_the_kernel_reads(law):
    config = chain(bit={"law": law})
    for spec in LAWS[law].parameters:
        assert_column_swept(config, f"bit.{spec.setting}", spec.name, _two_values(spec))


def test_every_string_list_entry_is_a_column_the_kernel_reads():
    config = load_config(FOUR_DOF, overrides=SHORT)
    names = config.model.string_names
    for kind, entries in names.items():
        for i, name in enumerate(entries):
            value = config.parameters[name].centre()
            values = (value * 1.1 + 1.0, value * 1.2 + 2.0)
            assert_column_swept(config, f"string.{kind}[{i}]", name, values)
            assert dim_name(f"string.{kind}[{i}]") == name  # the axis is the parameter's


def test_every_geometry_value_relumps_the_string():
    """A geometry section's number sets every inertia, spring and damping it lumps into, as a
    plain run with that geometry does (the lumping is redone per cell)."""
    config = load_config(FIELD, overrides=SHORT)
    raw = FIELD.read_text()
    for name, (units, _) in SECTION_FIELDS.items():
        key = "string.bit_inertia" if name == "bit_inertia" else f"string.sections[1].{name}"
        values = {
            "length": (150.0, 250.0),
            "outer_diameter": (0.2, 0.24),
            "inner_diameter": (0.05, 0.09),
            "G": (70e9, 80e9),
            "rho": (7000.0, 8000.0),
            "damping": (10.0, 30.0),
            "local_damping": (0.5, 1.0),
            "bit_inertia": (5.0, 50.0),
        }[name]
        P = cells_matrix(config, key, values)
        assert not np.array_equal(P[0], P[1]), key
        for c, value in enumerate(values):  # each cell: the plain run of its geometry
            edited = tomllib.loads(raw)
            if name == "bit_inertia":
                edited["string"]["bit_inertia"] = value
            else:
                edited["string"]["sections"][1][name] = value
            plain = drillmc.config_from_dict(edited, overrides=[*SHORT, "simulation.n_samples=2"])
            np.testing.assert_array_equal(P[c], parameter_matrix(plain), err_msg=key)
        assert axis_label(key, config.model)[1] == units


def test_a_parameters_override_survives_a_geometry_axis():
    """``[parameters] k_3`` overrides the lumped value: a geometry axis leaves it alone."""
    config = load_config(FIELD, overrides=[*SHORT, "parameters.k_3=12345.0"])
    P = cells_matrix(config, "string.sections[0].length", (1000.0, 2000.0))
    column = config.model.index["k_3"]
    np.testing.assert_array_equal(P[:, :, column], 12345.0)
    assert not np.array_equal(
        P[0, :, config.model.index["k_4"]], P[1, :, config.model.index["k_4"]]
    )


@pytest.mark.parametrize(
    "key, values",
    [
        ("simulation.dt", (0.01, 0.005)),
        ("simulation.refine", (1, 2)),
        ("simulation.refine_speed", (1.0, 2.0)),
        ("simulation.t_end", (1.0, 2.0)),
        ("drive.initial_bit_speed", (0.5, 1.0)),
        ("drive.initial_twist", (0.01, 0.02)),
    ],
)
def test_every_numerics_setting_is_its_cells(key, values):
    config = load_config(FOUR_DOF, overrides=SHORT).replace(n_samples=2, trajectories=False)
    study = with_study(config, Grid((key,), (values,)))
    section, name = key.split(".")
    for cell, value in zip(study.cells, values, strict=True):
        got = (
            cell.to_dict()[section].get(name)
            if section == "drive"
            else cell.to_dict()[section][name]
        )
        assert got == value


@pytest.mark.parametrize(
    "key, why",
    [
        ("top.kind", "is not allowed"),
        ("bit.law", "not a number"),
        ("string.n", "number of inertias"),
        ("string.sections[0].n", "number of inertias"),
        ("string.sections[0].name", "not a number"),
        ("top.no_such", "not a setting"),
        ("string.k[9]", "has 3 entries"),
        ("string.J", "not a numeric setting"),
    ],
)
def test_a_key_that_is_no_number_is_refused_by_name_before_any_work(key, why):
    config = load_config(FIELD if "sections" in key else FOUR_DOF, overrides=SHORT)
    with pytest.raises(ConfigError, match=why) as info:
        with_study(config.replace(n_samples=2), Grid((key,), ((1.0, 2.0),)))
    assert key in info.value.message and info.value.key == "grid"
    assert "grid cell" not in info.value.message  # refused by its name, not in a cell


def test_two_axes_on_one_parameter_are_refused():
    config = load_config(FOUR_DOF, overrides=SHORT).replace(n_samples=2)
    with pytest.raises(ConfigError, match="both set the parameter Omega"):
        with_study(config, Grid(("top.speed", "parameters.Omega"), ((1.0, 2.0), (3.0, 4.0))))
    with pytest.raises(ConfigError, match="both name the axis 'k_p'"):  # by the axis' name
        with_study(config, Grid(("top.k_p", "parameters.k_p"), ((1.0, 2.0), (3.0, 4.0))))


def test_a_top_axis_cell_is_the_plain_run_of_its_setting():
    """End to end through the kernel: each cell of a sweep of ``top.k_p``, ``top.speed``,
    ``bit.gamma_b`` and ``string.k[1]`` has the summaries of ``--set KEY=VALUE`` (common random
    numbers), and the cells differ (0.9.0 ran the configured value in every cell)."""
    base = load_config(FOUR_DOF, overrides=["simulation.t_end=20.0"]).replace(n_samples=2)
    for key, values in [
        ("top.k_p", (500.0, 20000.0)),
        ("top.speed", (3.0, 6.0)),
        ("bit.gamma_b", (0.5, 1.5)),
        ("string.k[1]", (800.0, 1500.0)),
    ]:
        study = with_study(base, Grid((key,), (values,)))
        result = drillmc.run(study, progress=False)
        swept = np.asarray(result.summary["peak_speed"]).reshape(2, 2)
        assert not np.array_equal(swept[0], swept[1]), key
        for c, value in enumerate(values):
            overrides = ["simulation.t_end=20.0", f"{key}={value}", "output.trajectories=false"]
            if key.startswith("string."):
                overrides[1] = f"parameters.k_2={value}"
            plain = drillmc.run(
                load_config(FOUR_DOF, overrides=overrides).replace(n_samples=2), progress=False
            )
            np.testing.assert_array_equal(swept[c], plain.summary["peak_speed"], err_msg=key)


def test_axis_labels_name_the_setting_with_units():
    model = load_config(FOUR_DOF, overrides=SHORT).model
    assert axis_label("top.k_p", model) == ("proportional gain", "N m s/rad")
    assert axis_label("top.speed", model)[1] == "rad/s"
    assert axis_label("parameters.T_sb1.mean", model)[1] == "N m"
    assert "(mean)" in axis_label("parameters.T_sb1.mean", model)[0]
    assert axis_label("simulation.dt", model) == ("the integration step", "s")
    assert axis_label("string.k[1]", model)[1] == "N m/rad"


def test_a_chain_sweep_plots_with_named_axes_and_the_legend_off_the_data(tmp_path):
    """``drillmc plot`` of a chain's sweep (0.9.0: ``KeyError: 'c'``, the paper's stability
    parameters looked up in a model without them), its axes labelled by long name and units,
    and every legend outside its axes."""
    from drillmc import sweep
    from drillmc.cli import main
    from drillmc.plots import stick_slip_map

    config = load_config(FOUR_DOF, overrides=SHORT).replace(n_samples=2)
    out = tmp_path / "map.h5"
    sweep.run(
        config, Grid(("top.k_p", "top.speed"), ((500.0, 20000.0), (3.0, 6.0))), out, progress=False
    )
    assert main(["plot", str(out), "-o", str(tmp_path / "figures")]) == 0
    assert list((tmp_path / "figures").glob("*stick_slip_map.png"))
    figure = stick_slip_map(*sweep.load(out))
    axes = [ax for ax in figure.axes if ax.get_label() != "<colorbar>"][:2]
    assert axes[0].get_xlabel() == "proportional gain [N m s/rad]"
    assert axes[0].get_ylabel() == "set speed of the controller [rad/s]"
    # one axis: curves with a legend, below the data
    one = tmp_path / "line.h5"
    sweep.run(config, Grid(("bit.gamma_b",), ((0.5, 1.5),)), one, progress=False)
    figure = stick_slip_map(*sweep.load(one))
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renderer = FigureCanvasAgg(figure).get_renderer()
    figure.draw(renderer)  # the constrained layout placed
    for ax in figure.axes:
        legend = ax.get_legend()
        if legend is not None:
            box, data = legend.get_window_extent(renderer), ax.get_window_extent(renderer)
            assert box.y1 <= data.y0, "the legend covers the data"
    assert figure.axes[0].get_xlabel() == "decay rate of the slip torque with bit speed [s/rad]"
