"""A chain's natural modes and a string lumped from its geometry (issue 20, points 2 and 6;
``docs/spec.md`` section 7): the 4-DOF benchmark's frequencies, a uniform pipe's
convergence to the continuum, the lumping's bookkeeping and its validation."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from drillmc.cli import main
from drillmc.errors import ConfigError
from drillmc.models.geometry import Lumped, Section, lump
from drillmc.models.modes import format_table, natural_modes, stiffness_matrix

# Navarro-Lopez and Cortes (2007): rotary table, pipes, BHA, bit (docs/spec.md section 7).
BENCH_J = (930.0, 2782.25, 750.0, 471.9698)
BENCH_K = (698.063, 1080.0, 907.48)
# A uniform steel drill pipe (5 in, 19.5 lb/ft), clamped at the top, free at the bottom.
G, RHO, LENGTH, D_OUT, D_IN = 79.3e9, 7850.0, 1000.0, 0.127, 0.1086
PIPE = Section("pipe", L=LENGTH, D=D_OUT, d=D_IN, G=G, rho=RHO, n=1)
BHA = Section("bha", L=200.0, D=0.2286, d=0.0762, G=G, rho=RHO, n=4, c=3.0, local_damping=0.5)


def continuum(m: np.ndarray) -> np.ndarray:
    """A uniform bar clamped at one end, free at the other: ``(2m - 1) sqrt(G/rho) / (4 L)``."""
    return (2 * m - 1) * math.sqrt(G / RHO) / (4 * LENGTH)


def pipe_errors(n: int, *, ends: str = "half") -> np.ndarray:
    """The relative errors of the first three frequencies of the pipe cut into ``n`` segments.

    ``ends="half"``: :func:`lump` (each end node carries half a segment). ``"equal"``: equal
    lumps, every node below the clamp a whole segment ``rho I_p L / n`` (the bit's too).
    """
    chain = lump([dataclasses.replace(PIPE, n=n)], top_free=False)
    J = chain.J
    if ends == "equal":
        J = np.full(n, PIPE.rho * PIPE.polar_moment * PIPE.L / n)
    f = natural_modes(J, chain.k, top_free=False).frequencies[:3]
    return np.abs(f / continuum(np.arange(1, len(f) + 1)) - 1.0)


def smallest_n(ends: str, tolerance: float = 0.01) -> int:
    """The fewest segments (>= 3, for three modes) with the first three modes within
    ``tolerance``."""
    return next(n for n in range(3, 500) if pipe_errors(n, ends=ends).max() < tolerance)


# -- the modes --------------------------------------------------------------------------------


def test_benchmark_4dof_free_top():
    modes = natural_modes(BENCH_J, BENCH_K, top_free=True)
    assert modes.frequencies[0] == 0.0  # the rigid rotation, exactly
    np.testing.assert_array_equal(np.round(modes.frequencies, 4), [0.0, 0.1365, 0.1790, 0.3168])
    np.testing.assert_array_equal(modes.shapes[0], 1.0)
    assert list(modes.numbers) == [0, 1, 2, 3]
    assert modes.periods[0] == np.inf
    np.testing.assert_allclose(modes.periods[1:], 1.0 / modes.frequencies[1:])


@pytest.mark.parametrize(("J", "k"), [(1.0, 1.0), (471.9698, 907.48), (0.01, 0.3), (2e3, 5e5)])
def test_single_inertia_on_a_clamped_spring(J, k):
    modes = natural_modes([J], [k], top_free=False)
    assert modes.frequencies[0] == pytest.approx(math.sqrt(k / J) / (2 * math.pi), rel=1e-13)
    assert modes.shapes.tolist() == [[1.0]]
    assert list(modes.numbers) == [1]


def test_a_free_inertia_alone_is_a_rigid_mode():
    modes = natural_modes([3.0], [], top_free=True)
    assert modes.frequencies.tolist() == [0.0]
    assert modes.shapes.tolist() == [[1.0]]


def test_a_clamped_chain_is_the_free_chain_under_a_huge_top():
    free = natural_modes((1e12, *BENCH_J[1:]), BENCH_K, top_free=True)
    clamped = natural_modes(BENCH_J[1:], BENCH_K, top_free=False)
    np.testing.assert_allclose(free.frequencies[1:], clamped.frequencies, rtol=1e-6)


def chains() -> list[tuple[str, np.ndarray, np.ndarray, bool]]:
    pipe = dataclasses.replace(PIPE, n=12)
    clamped = lump([pipe, BHA], top_free=False, bit_inertia=40.0)
    free = lump([pipe, BHA], top_free=True, top_inertia=900.0)
    return [
        ("benchmark", np.array(BENCH_J), np.array(BENCH_K), True),
        ("benchmark clamped", np.array(BENCH_J[1:]), np.array(BENCH_K), False),
        ("pipe+bha clamped", clamped.J, clamped.k, False),
        ("pipe+bha free", free.J, free.k, True),
    ]


@pytest.mark.parametrize(("name", "J", "k", "top_free"), chains(), ids=lambda v: str(v)[:20])
def test_shapes_are_mass_orthogonal_eigenvectors(name, J, k, top_free):
    modes = natural_modes(J, k, top_free=top_free)
    x = modes.shapes
    assert np.all(np.diff(modes.frequencies) > 0)
    # K x = w^2 M x
    K = stiffness_matrix(k, top_free=top_free)
    residual = K @ x.T - (J[:, None] * x.T) * modes.omegas**2
    assert np.abs(residual).max() <= 1e-9 * np.abs(K).max()
    # orthogonal in the mass inner product: x_i^T M x_j = 0 for i != j
    gram = x @ (J[:, None] * x.T)
    scale = np.sqrt(np.outer(np.diag(gram), np.diag(gram)))
    off = gram / scale - np.eye(len(J))
    assert np.abs(off).max() < 1e-10, name
    # the scale and sign convention
    np.testing.assert_allclose(np.abs(x).max(axis=1), 1.0, rtol=0, atol=1e-15)
    assert np.all(x[:, -1] > 0)  # no mode leaves these bits still


def test_the_sign_convention():
    # Two equal free inertias: mode 1 is antisymmetric, signed by the bit: (-1, +1).
    modes = natural_modes([1.0, 1.0], [1.0], top_free=True)
    np.testing.assert_allclose(modes.shapes[1], [-1.0, 1.0])
    # Three equal free inertias: (-1, 0, 1) and (1, -2, 1) / 2.
    modes = natural_modes([1.0, 1.0, 1.0], [1.0, 1.0], top_free=True)
    np.testing.assert_allclose(modes.shapes[1], [-1.0, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(modes.shapes[2], [0.5, -1.0, 0.5], atol=1e-12)
    # A bit so heavy that the upper modes leave it still (|entry| ~ 1e-14): the first entry
    # is made positive instead.
    modes = natural_modes([1.0, 1.0, 1e14], [1.0, 1.0, 1.0], top_free=False)
    assert modes.shapes[0, -1] == 1.0
    assert np.all(np.abs(modes.shapes[1:, -1]) < 1e-9) and np.all(modes.shapes[1:, 0] > 0)


@pytest.mark.parametrize(
    ("J", "k", "top_free", "key"),
    [
        ([], [], False, "string.J"),
        ([[1.0, 2.0]], [1.0], False, "string.J"),
        ([1.0, 2.0], [1.0], False, "string.k"),
        ([1.0, 2.0], [1.0, 1.0], True, "string.k"),
        ([1.0, 0.0], [1.0, 1.0], False, "string.J"),
        ([1.0, float("nan")], [1.0], True, "string.J"),
        ([1.0, 2.0], [1.0, -1.0], False, "string.k"),
        ([1.0, 2.0], [float("inf")], True, "string.k"),
    ],
)
def test_natural_modes_rejects_a_bad_chain(J, k, top_free, key):
    with pytest.raises(ConfigError) as caught:
        natural_modes(J, k, top_free=top_free)
    assert caught.value.key == key


def test_format_table():
    modes = natural_modes(BENCH_J, BENCH_K, top_free=True)
    text = format_table(modes, ["table", "pipes", "bha", "bit"])
    lines = text.splitlines()
    assert lines[0].split() == ["mode", "f", "[Hz]", "T", "[s]", "table", "pipes", "bha", "bit"]
    assert set(lines[1]) == {"-", " "}
    rows = [line.split() for line in lines[2:6]]
    assert [row[0] for row in rows] == ["0", "1", "2", "3"]
    assert [row[1] for row in rows] == ["0.000", "0.1365", "0.1790", "0.3168"]
    assert rows[0][2] == "inf" and rows[1][2] == "7.327"
    assert rows[0][3:] == ["+1.000"] * 4 and rows[1][-1] == "+1.000"
    assert "rigid" in text
    # every row as wide as the header, columns aligned
    assert len({len(line) for line in lines[:6]}) == 1
    short = format_table(modes, ["table", "pipes", "bha", "bit"], n_modes=2)
    assert len(short.splitlines()) == len(lines) - 2
    clamped = format_table(natural_modes([2.0], [8.0], top_free=False), ["bit"])
    assert clamped.splitlines()[2].split()[:3] == ["1", "0.3183", "3.142"]
    assert "rigid" not in clamped
    with pytest.raises(ValueError, match="3 names for 4 inertias"):
        format_table(modes, ["a", "b", "c"])


# -- a uniform pipe against the continuum -----------------------------------------------------


def test_wave_speed_of_steel():
    assert PIPE.wave_speed == pytest.approx(3180.0, abs=5.0)  # docs/spec.md: about 3,180 m/s


def test_half_segment_ends_are_the_exact_discrete_chain():
    # A clamped-free chain of n equal springs and masses m, the last m/2, has exactly
    # w_j = 2 sqrt(k/m) sin((2j - 1) pi / (4n)): the continuum's to O(1/n^2).
    n = 10
    chain = lump([dataclasses.replace(PIPE, n=n)], top_free=False)
    m, k = PIPE.rho * PIPE.polar_moment * LENGTH / n, chain.k[0]
    j = np.arange(1, n + 1)
    exact = 2 * np.sqrt(k / m) * np.sin((2 * j - 1) * np.pi / (4 * n)) / (2 * np.pi)
    np.testing.assert_allclose(
        natural_modes(chain.J, chain.k, top_free=False).frequencies, exact, rtol=1e-12
    )


def test_half_segment_ends_converge_to_the_continuum():
    # Measured: 16 segments leave mode 3 at 1.001 %, 17 put the first three within 1 %.
    assert smallest_n("half") == 17
    assert pipe_errors(16).max() > 0.01
    # docs/spec.md section 7: "n = 20 puts the first three modes within 1 %": holds (0.64 %).
    assert pipe_errors(20).max() < 0.01
    # second order: doubling n quarters the error
    ratio = pipe_errors(20) / pipe_errors(40)
    np.testing.assert_allclose(ratio, 4.0, rtol=0.01)


def test_equal_lumps_converge_slower():
    # docs/spec.md section 7 says equal lumps "need about 70"; measured: 55 (54 leaves 1.002 %).
    assert smallest_n("equal") == 55
    assert pipe_errors(54, ends="equal").max() > 0.01
    # first order: doubling n halves the error
    ratio = pipe_errors(50, ends="equal") / pipe_errors(100, ends="equal")
    np.testing.assert_allclose(ratio, 2.0, rtol=0.05)
    # at any n, worse than half-segment ends
    for n in (5, 20, 70):
        assert np.all(pipe_errors(n, ends="equal") > pipe_errors(n))


def test_a_free_free_pipe_has_the_rigid_mode_and_m_c_over_2L():
    chain = lump([dataclasses.replace(PIPE, n=60)], top_free=True)
    f = natural_modes(chain.J, chain.k, top_free=True).frequencies[:4]
    exact = np.arange(4) * PIPE.wave_speed / (2 * LENGTH)
    assert f[0] == 0.0
    np.testing.assert_allclose(f[1:], exact[1:], rtol=1.1e-3)  # 1.03e-3 at mode 3


# -- lumping ----------------------------------------------------------------------------------


def test_lump_bookkeeping():
    pipe = dataclasses.replace(PIPE, n=3, c=2.0)
    free = lump([pipe, BHA], top_free=True, bit_inertia=40.0, top_inertia=900.0)
    assert isinstance(free, Lumped) and free.top_free
    assert free.names == ("top", "pipe.1", "pipe.2", "pipe.3", "bha.1", "bha.2", "bha.3", "bit")
    np.testing.assert_allclose(free.z, [0, 1000 / 3, 2000 / 3, 1000, 1050, 1100, 1150, 1200])
    mass = [s.rho * s.polar_moment * s.L for s in (pipe, BHA)]
    assert free.J.sum() == pytest.approx(sum(mass) + 40.0 + 900.0, rel=1e-14)
    half_pipe, half_bha = mass[0] / 6, mass[1] / 8
    np.testing.assert_allclose(
        free.J,
        [
            900 + half_pipe,
            2 * half_pipe,
            2 * half_pipe,
            half_pipe + half_bha,
            2 * half_bha,
            2 * half_bha,
            2 * half_bha,
            half_bha + 40,
        ],
        rtol=1e-14,
    )
    # springs in series: each section's stiffness G I_p / L
    for s, springs in ((pipe, free.k[:3]), (BHA, free.k[3:])):
        assert 1.0 / np.sum(1.0 / springs) == pytest.approx(s.G * s.polar_moment / s.L)
    assert free.c.tolist() == [2.0] * 3 + [3.0] * 4
    # local damping per metre, lumped like the inertia: 0.5 N m s/rad/m over the 200 m BHA
    assert free.d.sum() == pytest.approx(100.0) and free.d[:3].tolist() == [0.0] * 3
    np.testing.assert_allclose(free.d[3:], [12.5, 25.0, 25.0, 25.0, 12.5])
    assert len(free.k) == len(free.J) - 1 == len(free.c) and len(free.d) == len(free.J)

    clamped = lump([pipe, BHA], top_free=False, bit_inertia=40.0)
    assert not clamped.top_free and clamped.names == free.names[1:]
    # the drive takes the top node's half-segment: the chain starts one node down
    np.testing.assert_array_equal(clamped.J, free.J[1:])
    np.testing.assert_array_equal(clamped.k, free.k)
    assert clamped.J.sum() == pytest.approx(sum(mass) - half_pipe + 40.0, rel=1e-14)
    assert len(clamped.k) == len(clamped.J) == len(clamped.d) == len(clamped.z)
    natural_modes(clamped.J, clamped.k, top_free=False)  # shapes that fit


def test_section_properties():
    ip = math.pi * (D_OUT**4 - D_IN**4) / 32
    pipe = dataclasses.replace(PIPE, n=4)
    assert pipe.polar_moment == pytest.approx(ip, rel=1e-15)
    assert pipe.segment_inertia == pytest.approx(RHO * ip * LENGTH / 4)
    assert pipe.segment_stiffness == pytest.approx(G * ip * 4 / LENGTH)
    solid = Section("bar", L=1.0, D=0.1, d=0.0, G=G, rho=RHO, n=1)
    assert solid.polar_moment == pytest.approx(math.pi * 0.1**4 / 32)
    solid.check()


BAD_SECTIONS = [
    ({"d": 0.2286}, "D"),
    ({"d": 0.3}, "D"),
    ({"D": 0.0}, "D"),
    ({"D": -0.1}, "D"),
    ({"L": 0.0}, "L"),
    ({"L": float("inf")}, "L"),
    ({"G": float("nan")}, "G"),
    ({"rho": -7850.0}, "rho"),
    ({"d": -0.01}, "d"),
    ({"n": 0}, "n"),
    ({"n": 2.5}, "n"),
    ({"n": 20.0}, "n"),
    ({"n": True}, "n"),
    ({"c": -1.0}, "c"),
    ({"local_damping": -0.1}, "local_damping"),
    ({"name": ""}, "name"),
    ({"L": "1000"}, "L"),
    ({"D": True}, "D"),
]


@pytest.mark.parametrize(("change", "field"), BAD_SECTIONS, ids=lambda v: str(v))
def test_a_bad_section_names_its_key(change, field):
    bad = dataclasses.replace(BHA, **change)
    with pytest.raises(ConfigError) as caught:
        lump([PIPE, bad], top_free=False)
    assert caught.value.key == f"string.sections[1].{field}"
    with pytest.raises(ConfigError) as caught:
        bad.check("string.sections[4]")
    assert caught.value.key == f"string.sections[4].{field}"


def test_numpy_numbers_are_numbers():
    ok = Section(
        "pipe",
        L=np.float64(LENGTH),
        D=np.float32(0.127),
        d=np.float64(0.1086),
        G=G,
        rho=RHO,
        n=np.int64(5),
    )
    assert len(lump([ok], top_free=False).J) == 5


@pytest.mark.parametrize(
    ("sections", "options", "key"),
    [
        ([], {}, "string.sections"),
        (PIPE, {}, "string.sections"),
        ([PIPE, {"L": 1.0}], {}, "string.sections[1]"),
        ([PIPE], {"bit_inertia": -1.0}, "string.bit_inertia"),
        ([PIPE], {"bit_inertia": float("nan")}, "string.bit_inertia"),
        ([PIPE], {"top_inertia": -1.0, "top_free": True}, "top.J"),
        ([PIPE], {"top_inertia": 900.0}, "top.J"),
    ],
)
def test_lump_rejects(sections, options, key):
    options = {"top_free": False, **options}
    with pytest.raises(ConfigError) as caught:
        lump(sections, **options)
    assert caught.value.key == key


# -- drillmc modes --plot ---------------------------------------------------------------------

NL4 = Path(__file__).resolve().parents[1] / "configs" / "navarro_lopez_4dof.toml"


@pytest.mark.parametrize(
    "name, why",
    [
        ("r.h5", "has suffix '.h5'"),
        ("", "is not a file name"),
        ("modes", "has no suffix"),
        ("figs/", "is not a file name"),
        (".", "is not a file name"),
        ("here", "is a directory"),
    ],
)
def test_modes_plot_refuses_what_is_not_a_figure_name_in_one_line(
    tmp_path, monkeypatch, capsys, name, why
):
    """Issue 27 point 18: ``--plot r.h5`` and ``--plot ""`` were matplotlib's ValueErrors;
    ``--plot modes`` wrote a PNG named ``modes`` and ``--plot figs/`` a file named ``figs``."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "here").mkdir()
    assert main(["modes", "--plot", name, str(NL4)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("drillmc: error: --plot: "), err
    assert why in err and "modes.png" in err and ".png, .pdf, .svg" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["here"]  # nothing written


def test_modes_plot_takes_the_format_from_the_suffix(tmp_path, capsys):
    target = tmp_path / "shapes.SVG"
    assert main(["modes", "--plot", str(target), str(NL4)]) == 0
    assert f"figure: {target}" in capsys.readouterr().out
    assert target.read_bytes().lstrip().startswith(b"<?xml")
