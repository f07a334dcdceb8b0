"""Maps that compare controllers (issue 30 point 5): ``--grid top.kind=pi,soft_speed,z_torque``
runs the same study for each kind of top on the same rock samples, each kind's own settings from
``[top.kinds.KIND]`` or its tuning; ``--grid rock.scale=...`` scales the rock's distributions;
the analysis sets each kind against the first, sample by sample (McNemar's exact test).

On the 4-DOF benchmark, 2 s of it, the static torque after the transition drawn per sample: a
cell of any kind equals the plain run of ``--set top.kind=KIND`` with its settings, sample for
sample, and every kind's cells hold the same rock."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from conftest import CONFIGS
from scipy.stats import binomtest

import drillmc
from drillmc import design, sweep
from drillmc.cli import main
from drillmc.config import load_config, with_study
from drillmc.design import Grid
from drillmc.errors import ConfigError
from drillmc.sampling import parameter_matrix

FOUR_DOF = CONFIGS / "navarro_lopez_4dof.toml"
KINDS = ("pi", "soft_speed", "z_torque")
#: Each kind's own settings: the soft speed's inertia compensation, and a Z-torque at the
#: string's impedance scale (the benchmark's stiff k_p = 20,000 would feed back k_p g / zeta > 1).
KIND_TABLES = {
    "soft_speed": {"J_c": 500.0},
    "z_torque": {"k_p": 1393.0, "k_i": 500.0, "zeta": 1393.0},
}
SAMPLES = 4
SETTINGS = [
    "simulation.t_end=2.0",
    "simulation.dt=0.002",  # z_torque's 0.8 ms low-pass: the step check refuses 0.01 s
    "parameters.t1=0.6",
    "parameters.t2=0.8",
    'parameters.T_sb2={distribution="truncnorm", mean=13690.6, std=600.0, '
    "support=[12000.0, 15400.0]}",
    "output.trajectories=false",
]


def _raw_config(tmp: Path) -> Path:
    """The benchmark with the kinds' tables, as a file."""
    text = FOUR_DOF.read_text()
    for kind, table in KIND_TABLES.items():
        text += f"\n[top.kinds.{kind}]\n" + "".join(f"{k} = {v}\n" for k, v in table.items())
    path = tmp / "controllers.toml"
    path.write_text(text)
    tomllib.loads(text)  # the file is TOML
    return path


def _settings() -> list[str]:
    return [arg for s in SETTINGS for arg in ("--set", s)]


@pytest.fixture(scope="module")
def mapped(tmp_path_factory) -> tuple[Path, Path]:
    tmp = tmp_path_factory.mktemp("controllers")
    config = _raw_config(tmp)
    out = tmp / "map.h5"
    args = ["sweep", str(config), "-o", str(out), "--samples", str(SAMPLES), "--quiet"]
    grid = ["--grid", f"top.kind={','.join(KINDS)}", "--grid", "top.speed=4,6"]
    assert main([*args, *grid, *_settings()]) == 0
    return config, out


@pytest.mark.parametrize("k, kind", list(enumerate(KINDS)))
def test_each_kind_s_cell_is_the_plain_run_of_that_kind(mapped, tmp_path, k, kind):
    config, out = mapped
    plain = tmp_path / f"{kind}.h5"
    args = ["run", str(config), "-o", str(plain), "--samples", str(SAMPLES), "--quiet"]
    assert main([*args, "--set", f"top.kind='{kind}'", "--set", "top.speed=6", *_settings()]) == 0
    c = 2 * k + 1  # (kind k, speed 6)
    rows = slice(c * SAMPLES, (c + 1) * SAMPLES)
    with drillmc.open_result(out) as m, drillmc.open_result(plain) as p:
        assert p.config.model.top.kind == kind
        for name in p.summary:
            assert np.array_equal(m.summary[name][rows], p.summary[name], equal_nan=True), name
        for name in p.parameters:  # the kind's own settings from its table
            assert np.array_equal(m.parameters[name][rows], p.parameters[name]), name
        for name in set(m.parameters) - set(p.parameters):  # another kind's own: NaN here
            assert np.isnan(m.parameters[name][rows]).all(), name
    for name, value in KIND_TABLES.get(kind, {}).items():
        assert (p_value := drillmc.open_result(plain).parameters[name]) is not None
        assert np.all(p_value == value), name


def test_every_kind_runs_on_the_same_rock_and_the_map_verifies(mapped):
    _, out = mapped
    with drillmc.open_result(out) as m:
        T_sb2 = np.asarray(m.parameters["T_sb2"]).reshape(len(KINDS), 2, SAMPLES)
        assert len(set(np.round(T_sb2[0, 0], 6))) == SAMPLES  # drawn: the samples differ
        assert (T_sb2 == T_sb2[0, 0]).all()  # and are the same in every cell
        J_c = np.asarray(m.parameters["J_c"]).reshape(len(KINDS), 2, SAMPLES)
        assert np.isnan(J_c[0]).all() and (J_c[1] == 500.0).all() and np.isnan(J_c[2]).all()
    assert main(["verify", str(out)]) == 0


def test_the_analysis_sets_each_kind_against_the_first(mapped):
    _, out = mapped
    sidecar, config = sweep.load(out)
    data = sidecar.data
    assert [str(k) for k in data["kind"]] == list(KINDS)
    with drillmc.open_result(out) as m:
        after = np.asarray(m.summary["stick_slip_after"]).reshape(len(KINDS), 2, SAMPLES)
    for k in range(len(KINDS)):
        for s in range(2):
            b = int(((after[k, s] == 1) & (after[0, s] == 0)).sum())
            c = int(((after[k, s] == 0) & (after[0, s] == 1)).sum())
            assert data["stick_slip_after_difference"][k, s] == (b - c) / SAMPLES
            expected = binomtest(min(b, c), b + c, 0.5).pvalue if b + c else 1.0
            assert math.isclose(data["stick_slip_after_difference_p"][k, s], expected)
    assert (data["stick_slip_after_difference"][0] == 0).all()
    report = sweep.kinds_report(sidecar, config)
    for kind in KINDS:
        assert f"| {kind} |" in report
    assert "McNemar" in report


def test_mcnemar_s_exact_test_on_discordant_pairs():
    # 20 paired samples: 9 stick under the kind and not the first, 1 the reverse
    first = np.array([0] * 9 + [1] + [1] * 5 + [0] * 5)
    kind = np.array([1] * 9 + [0] + [1] * 5 + [0] * 5)
    after = np.stack([first, kind])
    valid = np.ones_like(after, dtype=bool)
    severity = np.stack([np.zeros(20), np.arange(20.0)])
    out = sweep.kind_differences(after, severity, valid, axis=0)
    assert out["stick_slip_after_difference"][1] == (9 - 1) / 20
    assert math.isclose(out["stick_slip_after_difference_p"][1], binomtest(1, 10, 0.5).pvalue)
    assert out["stick_slip_after_difference_p"][1] < 0.05
    assert out["severity_after_median_difference"][1] == 9.5
    # a sample invalid in either cell leaves the pairs
    valid[0, 0] = False
    out = sweep.kind_differences(after, severity, valid, axis=0)
    assert out["stick_slip_after_difference"][1] == (8 - 1) / 19


def test_the_controller_map_is_drawn(mapped, tmp_path):
    _, out = mapped
    assert main(["plot", str(out), "-o", str(tmp_path)]) == 0
    figure = tmp_path / "map_controller_map.png"
    assert figure.stat().st_size > 10_000


# ----------------------------------------------------------------------- the settings, checked


def _four_dof(*overrides: str) -> drillmc.Config:
    return load_config(FOUR_DOF, overrides=[*SETTINGS, *overrides]).replace(n_samples=2)


KIND_AXIS = ("top.kind", ("pi", "soft_speed"))


@pytest.mark.parametrize(
    "grid, words",
    [
        ((("top.kind", ("pi", "motor")),), "'motor' is not allowed"),
        ((("top.kind", ("pi", "z_torque")), ("top.g", (0.1, 0.2))), "not a setting of the 'pi'"),
        (
            (KIND_AXIS, ("top.speed", (1.0, 2.0)), ("parameters.Omega", (1.0, 3.0))),
            "both set the parameter Omega",
        ),
        (
            (("rock.scale", (0.9, 1.1)), ("parameters.T_sb2.mean", (13000.0, 14000.0))),
            "both set the parameter T_sb2",
        ),
        ((("top.tune", ("impedance", "loose")),), "'loose' is not allowed"),
    ],
)
def test_a_grid_of_kinds_refuses_what_it_cannot_run(grid, words):
    with pytest.raises(ConfigError, match=words) as info:
        with_study(_four_dof(), design.grid(list(grid)))
    assert info.value.key == "grid"


def test_an_axis_a_tuning_would_replace_is_refused():
    tuned = _four_dof("top.tune='impedance'")
    with pytest.raises(ConfigError, match="the tuning 'impedance' sets k_p in its place"):
        with_study(tuned, Grid(("top.k_p",), ((1000.0, 2000.0),)))
    with pytest.raises(ConfigError, match="none: the file's gains were replaced by its tuning"):
        with_study(tuned, Grid(("top.tune",), (("impedance", "none"),)))
    # without a tuning the gains as given are swept against a tuning of them
    study = with_study(_four_dof(), Grid(("top.tune",), (("none", "impedance", "stiff"),)))
    gains = [cell.parameters["k_p"].centre() for cell in study.cells]
    assert gains[0] == 20000.0 and gains[1] != gains[2] and 20000.0 not in gains[1:]


def test_each_kind_is_tuned_by_its_own_table_or_by_the_top_s_tune():
    config = _four_dof("top.tune='stiff'", "top.kinds.soft_speed.tune='impedance'")
    study = with_study(config, Grid(("top.kind",), (("pi", "soft_speed"),)))
    pi, soft = study.cells
    assert (pi.tuning, soft.tuning) == ("stiff", "impedance")
    assert pi.parameters["k_p"].centre() == 50 * soft.parameters["k_p"].centre()


def test_a_kind_table_is_checked_and_applies_wherever_its_kind_is_the_top():
    with pytest.raises(ConfigError, match="unknown key for a 'pi' top") as info:
        _four_dof("top.kinds.pi.J_c=5.0")
    assert info.value.key == "top.kinds.pi.J_c"
    with pytest.raises(ConfigError, match="is not a top") as info:
        _four_dof("top.kinds.motor.J=5.0")
    with pytest.raises(ConfigError, match="must be > 0") as info:  # named where it was given
        _four_dof("top.kind='z_torque'", "top.kinds.z_torque.lp=-1.0")
    assert info.value.key == "top.kinds.z_torque.lp"
    config = _four_dof("top.kinds.soft_speed.J_c=400.0", "top.kind='soft_speed'")
    assert config.parameters["J_c"].centre() == 400.0
    again = drillmc.config_from_dict(tomllib.loads(config.to_toml()))
    assert again.parameters["J_c"].centre() == 400.0 and again.top_kinds == config.top_kinds


def test_rock_scale_scales_the_rock_s_distributions_on_the_same_uniforms():
    config = _four_dof()
    study = with_study(config, Grid(("rock.scale",), ((0.5, 1.0, 1.25),)))
    P = parameter_matrix(study).reshape(3, 2, -1)
    for name in ("T_cb1", "T_cb2", "T_sb1", "T_sb2"):
        j = study.matrix_names.index(name)
        np.testing.assert_allclose(P[0, :, j], 0.5 * P[1, :, j], rtol=1e-12)
        np.testing.assert_allclose(P[2, :, j], 1.25 * P[1, :, j], rtol=1e-12)
    assert study.cells[1].parameters["T_sb2"] == config.parameters["T_sb2"]
    scaled = study.cells[2].parameters["T_sb2"]
    assert math.isclose(scaled.mean, 1.25 * 13690.6) and math.isclose(scaled.hi, 1.25 * 15400.0)
    others = [j for j, n in enumerate(study.matrix_names) if not n.startswith(("T_cb", "T_sb"))]
    assert np.array_equal(P[0][:, others], P[2][:, others])
    with pytest.raises(ConfigError, match="rock.scale"):
        design.parse_grids(["rock.hardness=1,2"])


def test_a_stored_design_of_kinds_reads_back_and_refuses_a_number_for_a_kind():
    table = {"kind": "sweep", "keys": ["top.kind"], "values": [["pi", "z_torque"]]}
    assert design.from_table(table) == Grid(("top.kind",), (("pi", "z_torque"),))
    with pytest.raises(ConfigError, match="expected names"):
        design.from_table({"kind": "sweep", "keys": ["top.kind"], "values": [[1.0, 2.0]]})
    assert design.parse_grid("top.kind=pi, soft_speed") == ("top.kind", ("pi", "soft_speed"))
    with pytest.raises(ConfigError, match="is not a name"):
        design.parse_grid("top.kind=pi,2:3:4")
