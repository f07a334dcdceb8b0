"""Hostile configurations (issue 27): every mistake is one line on stderr naming the setting by
the user's own key, what is wrong and what is allowed, exit status 2, no traceback; and a path
written in a configuration is relative to that file's directory, in every section."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import drillmc
from drillmc.cli import main
from drillmc.errors import ConfigError
from drillmc.models.chain import PAPER as PAPER_MODEL

#: The 4-DOF benchmark's string and PI top (configs/navarro_lopez_4dof.toml), one second long:
#: a chain whose configuration loads without compiling anything.
CHAIN = """\
[string]
J = [2782.25, 750.0, 471.9698]
k = [698.063, 1080.0, 907.48]
c = [139.6126, 190.0, 181.49]

[top]
kind = "pi"
J = 930.0
c_r = 425.0
speed = 5.0
k_p = 20000.0
k_i = 5000.0

[parameters]
c_b = 50.0
T_cb1 = 7572.3797625
T_cb2 = 8556.625
T_sb1 = 12115.80762
T_sb2 = 13690.6
t1 = 0.5
t2 = 0.5

[transition]
step_at = "t1"

[simulation]
t_end = 1.0
n_samples = 1
refine = 1
"""

#: A field string from its geometry (configs/field_string.toml), for the section's errors.
PIPE = """\
[[string.sections]]
name = "pipe"
length = 1500.0
outer_diameter = 0.127
inner_diameter = 0.1086
G = 79.3e9
rho = 7850.0
n = 20
damping = 20.0
"""


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _refused(argv: list[str], key: str, capsys) -> str:
    """``drillmc ARGV`` exits 2 with one line on stderr naming ``key``; the message."""
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(f"drillmc: error: {key}: "), err
    return err


# --------------------------------------------------------------------------------------------
# Point 2: a path in a configuration file is relative to its directory, in every section


def _decoy(tmp_path: Path, monkeypatch, name: str, good: str, decoy: str) -> Path:
    """A directory ``cfg`` holding the file ``name`` (``good``), and the working directory
    ``cwd`` holding a decoy of the same name (``decoy``); returns ``cfg``."""
    cfg, cwd = tmp_path / "cfg", tmp_path / "cwd"
    cfg.mkdir()
    cwd.mkdir()
    (cfg / name).write_text(good)
    (cwd / name).write_text(decoy)
    monkeypatch.chdir(cwd)
    return cfg


TABLE = '{distribution = "table", file = "t.csv"}'


@pytest.mark.parametrize(
    ("old", "new", "name", "good"),
    [
        ("[parameters]\n", f"[parameters]\nD_v = {TABLE}\n", "D_v", [1e-6, 2e-6]),
        ("k_p = 20000.0", f"k_p = {TABLE}", "k_p", [700.0, 800.0]),
        ("[parameters]\n", f"[bit]\ngamma_b = {TABLE}\n[parameters]\n", "gamma_b", [0.8, 0.9]),
        (
            "J = [2782.25, 750.0, 471.9698]",
            f"J = [2782.25, {TABLE}, 471.9698]",
            "J_2",
            [700.0, 800.0],
        ),
        (
            "c = [139.6126, 190.0, 181.49]",
            f"c = [139.6126, 190.0, 181.49]\nd = [{TABLE}, 1.0]",
            "d_1",
            [7.0, 8.0],
        ),
    ],
)
def test_a_parameter_tables_file_is_beside_the_configuration(
    old, new, name, good, tmp_path, monkeypatch
):
    """[parameters], [top], [bit] and [string]'s lists: the file beside the configuration is
    read, not the working directory's file of the same name."""
    rows = "".join(f"{v!r}\n" for v in good)
    cfg = _decoy(tmp_path, monkeypatch, "t.csv", f"{name}\n{rows}", f"{name}\n1.0\n2.0\n3.0\n")
    assert old in CHAIN
    config = drillmc.load_config(_write(cfg / "c.toml", CHAIN.replace(old, new, 1)))
    table = config.parameters[name]
    assert table.file == str((cfg / "t.csv").resolve())
    assert list(table.values) == good
    assert config.n_samples == 2


def test_a_measured_drives_record_is_beside_the_configuration(tmp_path, monkeypatch):
    record = "time,top_speed\n0.0,{v}\n2.0,{v}\n"
    cfg = _decoy(tmp_path, monkeypatch, "r.csv", record.format(v=4.0), record.format(v=9.0))
    config = drillmc.load_config(_write(cfg / "c.toml", CHAIN + '[drive]\ntop_speed = "r.csv"\n'))
    assert config.drive.file == str((cfg / "r.csv").resolve())
    assert list(config.drive.top_speed) == [4.0, 4.0]


def test_a_path_given_with_set_stays_relative_to_the_working_directory(tmp_path, monkeypatch):
    cfg = _decoy(tmp_path, monkeypatch, "t.csv", "k_p\n700.0\n", "k_p\n1.0\n2.0\n")
    config = drillmc.load_config(
        _write(cfg / "c.toml", CHAIN), overrides=['top.k_p={distribution="table", file="t.csv"}']
    )
    assert list(config.parameters["k_p"].values) == [1.0, 2.0]


# --------------------------------------------------------------------------------------------
# Points 13-17, 23, 24: the model's sections


@pytest.mark.parametrize(
    ("where", "value", "key"),
    [
        ("top.kind", '["pi"]', "top.kind"),
        ("top.kind", "{a = 1}", "top.kind"),
        ("bit.law", '["stribeck"]', "bit.law"),
        ("bit.law", "{a = 1}", "bit.law"),
    ],
)
def test_a_kind_or_law_that_is_a_list_or_table(where, value, key, tmp_path, capsys):
    section, name = where.split(".")
    path = _write(tmp_path / "c.toml", f"[{section}]\n{name} = {value}\n")
    err = _refused(["run", str(path), "-o", str(tmp_path / "o.h5")], key, capsys)
    assert "allowed" in err
    _refused(["modes", "--set", f"{where}={value}"], key, capsys)


def test_a_string_of_only_a_local_damping_number(tmp_path, capsys):
    path = _write(tmp_path / "c.toml", "[string]\nd = 5.0\n")
    err = _refused(["run", str(path), "-o", str(tmp_path / "o.h5")], "string.d", capsys)
    assert "list" in err


def test_rates_beyond_floating_point_name_the_string(tmp_path, capsys):
    """k_1 / J_1 = 1e600 is no number: named, not a LinAlgError in the step's check."""
    path = _write(
        tmp_path / "c.toml", "[string]\nJ = [1e-300, 1.0]\nk = [1e300, 1.0]\nc = [0.0, 0.0]\n"
    )
    err = _refused(["run", str(path), "-o", str(tmp_path / "o.h5")], "string.k[0]", capsys)
    assert "string.J[0]" in err
    # modes checks no step, but the model's rates all the same (it was an IndexError)
    err = _refused(["modes", str(path)], "string.k[0]", capsys)
    assert "beyond floating point" in err


@pytest.mark.parametrize("diameter", ["1e100", "1e76", "1e-90"])
def test_a_section_beyond_floating_point_names_its_keys(diameter, tmp_path, capsys):
    """D**4 overflows (1e100), rho I_p L / n overflows (1e76), or underflows to 0 (1e-90): the
    section's own keys are named, never parameters.J_1 or an OverflowError."""
    text = PIPE.replace("outer_diameter = 0.127", f"outer_diameter = {diameter}").replace(
        "inner_diameter = 0.1086", "inner_diameter = 0.0"
    )
    path = _write(tmp_path / "c.toml", text)
    err = _refused(
        ["run", str(path), "-o", str(tmp_path / "o.h5")],
        "string.sections[0].outer_diameter",
        capsys,
    )
    assert "length" in err and "rho" in err and "J_1" not in err


@pytest.mark.parametrize("n", ["30000000", "1000000000", "1000000000000000000"])
def test_a_section_of_too_many_segments_is_refused_before_lumping(n, tmp_path, capsys):
    path = _write(tmp_path / "c.toml", PIPE.replace("n = 20", f"n = {n}"))
    err = _refused(
        ["run", str(path), "-o", str(tmp_path / "o.h5")], "string.sections[0].n", capsys
    )
    assert "1000" in err


def test_many_sections_are_counted_together(tmp_path, capsys):
    path = _write(tmp_path / "c.toml", PIPE.replace("n = 20", "n = 600") * 2)
    _refused(["run", str(path), "-o", str(tmp_path / "o.h5")], "string.sections[1].n", capsys)


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("length = 1500.0", "length = -1.0", "length"),
        ("outer_diameter = 0.127", "outer_diameter = 0.1", "outer_diameter"),  # below the inner
        ("damping = 20.0", "damping = -1.0", "damping"),
        ("inner_diameter = 0.1086", "inner_diameter = -0.1", "inner_diameter"),
        ("damping = 20.0", "local_damping = -2.0", "local_damping"),
        ('name = "pipe"', 'name = ""', "name"),
    ],
)
def test_a_bad_section_names_the_users_key(old, new, key, tmp_path, capsys):
    path = _write(tmp_path / "c.toml", PIPE.replace(old, new))
    err = _refused(["modes", str(path)], f"string.sections[0].{key}", capsys)
    for internal in (".L:", ".D:", ".c:", ".d:", " D = ", " d = "):
        assert internal not in err


# --------------------------------------------------------------------------------------------
# Point 22: the step's check of a long string is fast; point 26: it names what is stiff


def test_the_bound_of_the_stability_limit_is_below_the_exact_limit_and_close():
    """The tridiagonal bound a long string's check uses (Chain.stable_step_bound) never
    exceeds the exact limit from the eigenvalues, and is within 5 % of it, on every top."""
    from drillmc.models.chain import rk4_limits  # noqa: PLC0415

    configs = [
        drillmc.load_config(Path(__file__).parents[1] / "configs" / name)
        for name in ("field_string.toml", "navarro_lopez_4dof.toml", "rig_2dof.toml")
    ]
    configs.append(
        drillmc.load_config(
            None,
            overrides=[
                "string.J=[1.0, 2.0, 3.0]",
                "string.k=[10.0, 20.0, 30.0]",
                "string.c=[1.0, 2.0, 0.5]",
                "string.d=[0.3, 0.2]",
                "bit.law='field'",
            ],
        )
    )
    for config in configs:
        model = config.model
        values = model.stiffest({n: p.bounds for n, p in config.parameters.items()})
        exact = rk4_limits(np.linalg.eigvals(model.linear_rates(values))).min()
        bound = model.stable_step_bound(values)
        assert 0.95 * exact <= bound <= exact


def test_a_1000_inertia_string_is_checked_by_the_bound(tmp_path, capsys):
    """The documented largest string: its step check refuses a step its stiffest segment
    cannot take, naming the section to cut coarser (the dense eigenvalues took 22-88 s)."""
    text = (
        PIPE.replace("n = 20", "n = 996")
        + PIPE.replace('"pipe"', '"bha"').replace("n = 20", "n = 4")
        + CHAIN[CHAIN.index("[top]") :].replace("[parameters]\n", "[parameters]\nt1 = 0.5\n", 0)
    )
    path = _write(tmp_path / "c.toml", text)
    config = drillmc.load_config(path, overrides=["simulation.dt=1e-4"])
    assert config.model.n == 1000 and config.model.n_state > 200
    step = config.model.stable_step({n: p.bounds for n, p in config.parameters.items()})
    assert 1e-4 < step < 1e-3
    err = _refused(
        ["run", str(path), "-o", str(tmp_path / "o.h5"), "--set", "simulation.dt=1e-3"],
        "simulation.dt",
        capsys,
    )
    assert "the spring k_" in err and "cut string.sections[0] in fewer segments" in err


@pytest.mark.parametrize(
    ("overrides", "named", "hint"),
    [
        (["top.k_p=1e6"], "the gain k_p = 1e+06 (top.k_p)", "lower top.k_p"),
        (
            ["parameters.c_b=1e6"],
            "the damping c_b = 1e+06 (parameters.c_b)",
            "lower parameters.c_b",
        ),
        (
            ["string.k=[698.063, 1080.0, 4e7]"],
            "the spring k_3 = 4e+07 (string.k[2])",
            "soften string.k[2]",
        ),
    ],
)
def test_a_step_beyond_the_limit_names_the_stiff_term(overrides, named, hint, tmp_path, capsys):
    path = _write(tmp_path / "c.toml", CHAIN)
    err = _refused(
        [
            "run",
            str(path),
            "-o",
            str(tmp_path / "o.h5"),
            *(a for o in overrides for a in ("--set", o)),
        ],
        "simulation.dt",
        capsys,
    )
    assert named in err and hint in err
    assert "segments" not in err  # a list string has none to cut


# --------------------------------------------------------------------------------------------
# Point 25: `drillmc modes` reads the model only


@pytest.mark.parametrize(
    "overrides", [["simulation.dt=0.5"], ["simulation.dt=1e-9"], ["simulation.t_end=0.015"]]
)
def test_modes_does_not_check_the_integration(overrides, tmp_path, capsys):
    path = _write(tmp_path / "c.toml", CHAIN)
    argv = ["modes", str(path), *(a for o in overrides for a in ("--set", o))]
    assert main(argv) == 0, capsys.readouterr().err
    assert "mode 0: the free top's rigid rotation" in capsys.readouterr().out


def test_modes_of_a_parameter_table_is_at_its_mean(tmp_path, capsys):
    (tmp_path / "t.csv").write_text("J_1\n2700.0\n2900.0\n")
    text = CHAIN.replace(
        "[parameters]\n", '[parameters]\nJ_1 = {distribution = "table", file = "t.csv"}\n'
    )
    assert main(["modes", str(_write(tmp_path / "c.toml", text))]) == 0
    at_mean = capsys.readouterr().out
    fixed = CHAIN.replace("J = [2782.25,", "J = [2800.0,")
    assert main(["modes", str(_write(tmp_path / "f.toml", fixed))]) == 0
    assert capsys.readouterr().out == at_mean


# --------------------------------------------------------------------------------------------
# Point 27: T_max = inf, "no limit", wherever a value is given


def test_an_unlimited_torque_in_a_parameter_table(tmp_path):
    (tmp_path / "t.csv").write_text("T_max\ninf\n12000.0\n")
    path = _write(tmp_path / "c.toml", CHAIN)
    for config in (
        drillmc.load_config(path, parameter_table=tmp_path / "t.csv"),
        drillmc.load_config(
            path, overrides=[f'top.limit={{distribution="table", file="{tmp_path / "t.csv"}"}}']
        ),
    ):
        assert list(config.parameters["T_max"].values) == [math.inf, 12000.0]
        assert (
            drillmc.config_from_dict(
                config.to_dict(), table_values={"T_max": config.parameters["T_max"].values}
            )
            == config
        )  # as a result reads it


@pytest.mark.parametrize(("column", "value"), [("T_max", "-inf"), ("k_p", "inf"), ("J_1", "inf")])
def test_other_infinities_in_a_table_are_refused_as_it_is_read(column, value, tmp_path, capsys):
    (tmp_path / "t.csv").write_text(f"{column}\n{value}\n")
    err = _refused(
        [
            "run",
            str(_write(tmp_path / "c.toml", CHAIN)),
            "-o",
            str(tmp_path / "o.h5"),
            "--parameters",
            str(tmp_path / "t.csv"),
        ],
        "--parameters",
        capsys,
    )
    assert "not a finite number" in err and "config:" not in err


def test_an_unlimited_torque_in_a_grid():
    from drillmc import design  # noqa: PLC0415
    from drillmc.config import with_study  # noqa: PLC0415

    grid = design.parse_grids(["parameters.T_max=1e4,inf"])
    assert grid.values == ((1e4, math.inf),)
    assert design.parse_grids(["top.limit=inf,5e3"]).values == ((math.inf, 5e3),)
    config = with_study(drillmc.load_config(None, overrides=["top.kind='pi'"]), grid)
    assert [cell.parameters["T_max"].value for cell in config.cells] == [1e4, math.inf]
    assert design.from_table(config.study.to_table()) == grid  # the stored design reads back
    with pytest.raises(ConfigError) as info:
        design.parse_grids(["parameters.Omega=5,inf"])
    assert info.value.key == "grid"


# --------------------------------------------------------------------------------------------
# Point 28: a --resume mismatch reports both values, a default one too


def test_a_resume_mismatch_names_the_default_value_given(tmp_path):
    h5py = pytest.importorskip("h5py")
    from drillmc._version import __version__  # noqa: PLC0415
    from drillmc.errors import StoreError  # noqa: PLC0415
    from drillmc.store.layout import check_same_run  # noqa: PLC0415

    path = _write(tmp_path / "c.toml", CHAIN)
    stored = drillmc.load_config(path, overrides=["output.speeds='all'"])
    now = drillmc.load_config(path, overrides=["output.speeds='bit'"])
    with h5py.File(tmp_path / "o.h5", "w") as f:
        f.attrs.update(
            config=stored.to_toml(), drillmc_version=__version__, n_times=stored.n_times
        )
        with pytest.raises(StoreError) as info:
            check_same_run(f, now, tmp_path / "o.h5")
        assert "output.speeds is 'all' in the file, 'bit' now" in str(info.value)
        assert "None" not in str(info.value)
        check_same_run(f, stored, tmp_path / "o.h5")  # the same run: no difference


# --------------------------------------------------------------------------------------------
# Point 7: an initial state beyond float64, and a run whose every sample failed


@pytest.mark.parametrize(
    ("overrides", "key"),
    [
        (["drive.initial_state=[1e300, 0, 0, 0, 0, 0, 0, 0]"], "drive.initial_state"),
        (["drive.initial_state=[0, 0, 0, 0, 0, -1e151, 0, 0]"], "drive.initial_state"),
    ],
)
def test_an_initial_state_beyond_the_kernels_range_is_refused(overrides, key, tmp_path, capsys):
    path = _write(tmp_path / "c.toml", CHAIN)
    err = _refused(
        [
            "run",
            str(path),
            "-o",
            str(tmp_path / "o.h5"),
            *(a for o in overrides for a in ("--set", o)),
        ],
        key,
        capsys,
    )
    assert "at most 1e+150" in err
    assert not (tmp_path / "o.h5").exists()


@pytest.mark.parametrize("key", ["drive.initial_bit_speed", "drive.initial_twist"])
def test_the_paper_models_initial_state_is_bounded_too(key, capsys):
    err = _refused(
        [
            "run",
            "-o",
            "unused.h5",
            "--set",
            f"{key}=1e200",
            "--set",
            "parameters.t1=20.0",
            str(Path(__file__).parents[1] / "configs" / "paper_step.toml"),
        ],
        key,
        capsys,
    )
    assert "1e+200" in err


def test_state_limit_shrinks_with_the_models_rates():
    """A string of rates 1e80 1/s at a step of 1e-40 s: its limit is far below MAX_STATE, and
    an initial state is refused just above it and taken just below."""
    from drillmc.config import MAX_STATE, state_limit  # noqa: PLC0415

    stiff = [
        "string.J=[1e-40, 1e-40]",
        "string.k=[1e40, 1e40]",
        "string.c=[0.0, 0.0]",
        "simulation.dt=1e-40",
        "simulation.output_dt=1e-40",
        "simulation.t_end=1e-40",
        "simulation.refine_speed=0",
        "parameters.gamma_b=0.0",
    ]
    config = drillmc.load_config(None, overrides=stiff)
    limit = state_limit(config.parameters, config.model, config.dt)
    assert 0 < limit < 1e-10 * MAX_STATE
    for scale, refused in ((2.0, True), (0.5, False)):
        state = f"drive.initial_state=[{scale * limit!r}, 0.0, 0.0, 0.0]"
        if refused:
            with pytest.raises(ConfigError) as info:
                drillmc.load_config(None, overrides=[*stiff, state])
            assert info.value.key == "drive.initial_state"
        else:
            drillmc.load_config(None, overrides=[*stiff, state])
    assert state_limit(drillmc.load_config(None).parameters, PAPER_MODEL, 0.01) == MAX_STATE


def _unchecked_step(monkeypatch) -> None:
    """The configuration's step check off: k = 1e6 N m/rad is refused by it (the paper model's
    stability limit, 5e-4 s against its 0.01 s), so only this way does a run get to integrate
    what RK4 cannot follow, the path the tests below are about. It is switched off where the
    validation's steps call it (drillmc.config.validate)."""
    import drillmc.config.validate

    monkeypatch.setattr(drillmc.config.validate, "_check_step_size", lambda *a, **k: None)


def test_a_run_whose_every_sample_left_the_finite_range_fails(tmp_path, capsys, monkeypatch):
    """The paper's model with k = 1e6 N m/rad, its step unchecked: RK4 at 10 ms cannot follow
    its 900 Hz mode, so every sample is flagged nonfinite: that is said, and the exit status is
    1 (the file is written: a refused input's 2 leaves none)."""
    from drillmc.cli import main

    _unchecked_step(monkeypatch)
    out = tmp_path / "o.h5"
    code = main(
        [
            "run",
            "-o",
            str(out),
            "--samples",
            "2",
            "--set",
            "parameters.k=1e6",
            "--set",
            "simulation.t_end=1.0",
            "--quiet",
            str(Path(__file__).parents[1] / "configs" / "paper_step.toml"),
        ]
    )
    err = capsys.readouterr().err
    assert code == 1, err
    assert err.count("\n") == 1 and "wrote" not in err
    assert out.is_file()
    assert "every one of the 2 samples left the finite range" in err


@pytest.mark.parametrize("command", ["sweep", "sensitivity"])
def test_a_study_whose_every_row_left_the_finite_range_fails(
    command, tmp_path, capsys, monkeypatch
):
    """A study is a run too: every row non-finite is said, exit 1, the file kept."""
    from drillmc.cli import main

    _unchecked_step(monkeypatch)
    out = tmp_path / "s.h5"
    extra = ["--grid", "parameters.c_b=0.02,0.03"] if command == "sweep" else ["--samples", "2"]
    argv = [
        command,
        str(Path(__file__).parents[1] / "configs" / "paper_step.toml"),
        "-o",
        str(out),
        *extra,
        "--set",
        "parameters.k=1e6",
        "--set",
        "simulation.t_end=1.0",
        "--quiet",
        *(["--samples", "2"] if command == "sweep" else []),
    ]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "left the finite range" in err
    assert out.is_file()


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("J = [2782.25, 750.0, 471.9698]", "J = [2782.25, inf, 471.9698]", "string.J[1]"),
        ("k = [698.063, 1080.0, 907.48]", "k = [698.063, -1080.0, 907.48]", "string.k[1]"),
        ("k_i = 5000.0", "k_i = -5.0", "top.k_i"),
        ("J = 930.0", "J = 0.0", "top.J"),
    ],
)
def test_a_bad_value_of_the_models_sections_names_the_users_key(old, new, key, tmp_path, capsys):
    """Not parameters.J_2, parameters.k_i: keys the user never wrote."""
    path = _write(tmp_path / "c.toml", CHAIN.replace(old, new, 1))
    err = _refused(["run", str(path), "-o", str(tmp_path / "o.h5")], key, capsys)
    assert "parameters." not in err.split(": ", 2)[1]


def test_the_mode_shapes_of_a_1000_inertia_string_are_drawn_readably():
    """modes --plot of the largest string took a minute drawing 1000 shapes of 1000 markers:
    by default the lowest MODE_LEGEND are drawn, as lines, with a few depth labels."""
    pytest.importorskip("matplotlib")
    from drillmc import plots  # noqa: PLC0415
    from drillmc.models.modes import natural_modes  # noqa: PLC0415

    modes = natural_modes(np.ones(1000), np.ones(1000), top_free=False)
    names = [f"J_{i}" for i in range(1, 1001)]
    ax = plots.mode_shapes(modes, names).axes[0]
    lines = [line for line in ax.get_lines() if len(line.get_ydata()) == 1000]
    assert len(lines) == plots.MODE_LEGEND
    assert all(line.get_marker() in (None, "None", "") for line in lines)
    assert len(ax.get_yticks()) <= plots.MODE_TICKS
    assert len(plots.mode_shapes(modes, names, n_modes=3).axes[0].get_lines()) == 3 + 1


def test_the_paper_model_s_step_is_checked_against_its_damping(tmp_path, capsys):
    """``parameters.c = 10`` makes the paper model's damping rate (c + c_b)/J_b 315 1/s, past
    RK4's stability at its 0.01 s step: refused before any work, naming the step's limit and
    the term (a fuzzed override found every sample leaving the finite range instead)."""
    out = tmp_path / "r.h5"
    code = main(
        [
            "run",
            str(Path(__file__).parents[1] / "configs" / "paper_step.toml"),
            "-o",
            str(out),
            "--quiet",
            "--samples",
            "2",
            "--set",
            "parameters.c=10.0",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and not out.exists()
    assert "simulation.dt" in err and "dt <= 0.008831 s" in err and "parameters.c" in err
