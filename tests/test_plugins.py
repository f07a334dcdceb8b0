"""Laws, tops and sensors of other packages, found through entry points (issue 29 point 7).

The demo plugin (``tests/plugins/drillmc_plugin_demo``: drillmc's ``coulomb`` law, ``speed`` top,
``bit`` reading and ``lag`` instrument, copied under other names with their imports made
absolute) runs through ``run``, ``sweep`` and ``calibrate`` and gives the in-tree originals'
results bit for bit; its kernel is cached and invalidated as an in-tree law's; and each way a
plugin cannot be taken is one line naming the entry point and its package, exit status 2.

A plugin is installed without pip or a network: its packages are copied into a directory beside
a ``<name>-<version>.dist-info`` (``METADATA``, and the ``entry_points.txt`` of its
``pyproject.toml``'s entry points), which each command, a fresh process, has on ``PYTHONPATH``.
The commands keep their compiled kernels under a ``NUMBA_CACHE_DIR`` of their own: an index that
names a plugin's class is no business of the tree's cache.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import h5py
import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
PLUGIN = HERE / "plugins" / "drillmc_plugin_demo"
RIG = HERE / "data" / "rig_175_window.csv"

#: A 2-inertia string (the rig's, configs/rig_2dof_coulomb.toml) for 1 s under ``{law}`` and
#: ``{top}``: by default three samples of a random Coulomb torque (:func:`chain`).
CHAIN = """\
[string]
J = [1.0e-3, 2.1e-4]
k = [20.0, 1.18]
c = [0.01, 0.105]

[top]
kind = "{top}"
speed = 5.0

[bit]
law = "{law}"

[parameters]
c_b = 1e-3
T_cb1 = {T_cb}
T_cb2 = 2.0
T_sb1 = 2.96
T_sb2 = 2.96
t1 = 100.0
t2 = 100.0

[simulation]
t_end = 1.0
dt = 0.001
output_dt = 0.01
n_samples = {n}
refine = 1
{extra}"""
DEMO = {"law": "demo_coulomb", "top": "demo_speed"}
TREE = {"law": "coulomb", "top": "speed"}


def write_distribution(
    site: Path, name: str, version: str, entry_points: dict[str, dict[str, str]]
) -> None:
    """A distribution's metadata in ``site``, as pip leaves it: ``METADATA`` and the entry
    points (``{group: {name: value}}``), which :func:`importlib.metadata.entry_points` reads."""
    info = site / f"{name.replace('-', '_')}-{version}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")
    (info / "entry_points.txt").write_text(
        "".join(
            f"[{group}]\n" + "".join(f"{k} = {v}\n" for k, v in eps.items()) + "\n"
            for group, eps in entry_points.items()
        )
    )


def install(site: Path, project: Path = PLUGIN) -> Path:
    """The plugin ``project`` (its ``pyproject.toml``, its packages under ``src/``) installed
    into ``site``: what ``pip install`` would leave there."""
    meta = tomllib.loads((project / "pyproject.toml").read_text())["project"]
    for package in (project / "src").iterdir():
        if (package / "__init__.py").is_file():
            shutil.copytree(
                package, site / package.name, ignore=shutil.ignore_patterns("__pycache__")
            )
    write_distribution(site, meta["name"], meta["version"], meta["entry-points"])
    return site


def environment(site: Path | None, cache: Path) -> dict[str, str]:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    path = [p for p in (str(site) if site else "", os.environ.get("PYTHONPATH", "")) if p]
    env["PYTHONPATH"] = os.pathsep.join(path)
    return env


def drillmc(
    args: list[str], site: Path | None, cache: Path, cwd: Path, code: int = 0
) -> subprocess.CompletedProcess:
    """``python -m drillmc ARGS`` with the plugin of ``site`` installed (``None``: none),
    asserting its exit status."""
    done = subprocess.run(
        [sys.executable, "-m", "drillmc", *map(str, args)],
        cwd=cwd,
        env=environment(site, cache),
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == code, done.stderr
    return done


RANDOM = '{ distribution = "truncnorm", mean = 2.0, std = 0.1, support = [1.8, 2.2] }'


def chain(
    where: Path, name: str, extra: str = "", T_cb: str = RANDOM, n: int = 3, **models: str
) -> Path:
    """``CHAIN`` as ``where/name.toml``: ``models`` its law and top, ``T_cb`` the upper layer's
    Coulomb torque [N m] (a TOML value), ``n`` the samples, ``extra`` more tables."""
    path = where / f"{name}.toml"
    path.write_text(CHAIN.format(extra=extra, T_cb=T_cb, n=n, **models))
    return path


def datasets(path: Path) -> dict[str, np.ndarray]:
    """Every dataset of an HDF5 file by its path."""
    found: dict[str, np.ndarray] = {}
    with h5py.File(path, "r") as f:
        f.visititems(
            lambda name, obj: (
                found.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None
            )
        )
    return found


def assert_same(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert a.keys() == b.keys()
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name, strict=True)


@pytest.fixture(scope="module")
def plugin(tmp_path_factory):
    """The demo plugin installed, and a numba cache of the module's own: ``(site, cache)``."""
    root = tmp_path_factory.mktemp("plugin")
    return install(root / "site"), root / "cache"


def test_the_registries_take_the_plugin_s_modules_on_first_use(plugin, tmp_path):
    site, cache = plugin
    script = textwrap.dedent("""\
        import sys
        import drillmc.cli
        from drillmc import sensors
        from drillmc.laws import LAWS
        from drillmc.tops import TOPS
        print("drillmc_plugin_demo" in sys.modules)  # importing drillmc imports no plugin
        print(list(LAWS), list(TOPS), list(sensors.READINGS), list(sensors.INSTRUMENTS))
        from drillmc.reference import reference
        print(all(f"`{name}`" in reference() for name in
                  ("demo_coulomb", "demo_speed", "demo_lagged_pi", "demo_bit", "demo_lag")))
    """)
    done = subprocess.run(
        [sys.executable, "-c", script],
        env=environment(site, cache),
        capture_output=True,
        text=True,
        check=True,
    )
    imported, registries, documented = done.stdout.splitlines()
    assert imported == "False"
    # drillmc's own first, then the plugins'; a sensor by its kind: a reading or an instrument
    assert registries == str(
        ["karnopp_exp", "coulomb", "stribeck", "field", "demo_coulomb"]
    ) + " " + str(
        ["speed", "torque", "pi", "soft_speed", "z_torque", "demo_lagged_pi", "demo_speed"]
    ) + " " + str(["string", "bit", "demo_bit"]) + " " + str(
        ["none", "lag", "second_order", "demo_lag"]
    )
    assert documented == "True"  # the configuration reference lists them


def test_run_of_a_plugin_s_law_and_top_is_the_in_tree_one_s_bit_for_bit(plugin, tmp_path):
    site, cache = plugin
    demo, tree = tmp_path / "demo.h5", tmp_path / "tree.h5"
    drillmc(["run", chain(tmp_path, "demo", **DEMO), "-o", demo, "--quiet"], site, cache, tmp_path)
    drillmc(["run", chain(tmp_path, "tree", **TREE), "-o", tree, "--quiet"], site, cache, tmp_path)
    ran = datasets(demo)
    assert_same(ran, datasets(tree))  # the trajectories, the summaries, the parameters
    assert len(set(ran["parameters/T_cb1"])) == 3 and np.isfinite(ran["bit_speed"]).all()
    # both sides of the switch ran: held stuck from the start, then broken away past the top
    assert (ran["summary/t_breakaway"] > 0.1).all() and (ran["summary/peak_speed"] > 5.0).all()
    with h5py.File(demo) as f:
        stored = tomllib.loads(f.attrs["config"])
    assert stored["bit"]["law"] == "demo_coulomb" and stored["top"]["kind"] == "demo_speed"
    # a file of a plugin's model is read back by the commands that never compile
    info = drillmc(["info", demo], site, cache, tmp_path).stdout
    assert "demo_coulomb" in info and "demo_speed" in info


#: The rig's two inertias under the smooth field law (it never sticks: a run without events)
#: and the plugin's three-state top, for 2 s in float64.
LAGGED = """\
[string]
J = [1.0e-3, 2.0e-3]
k = [20.0, 1.18]
c = [0.01, 0.105]

[top]
kind = "demo_lagged_pi"
J = 5.0e-3
c_r = 1.0e-3
speed = 5.0
k_p = 0.05
k_i = 0.5
tau = 0.05

[bit]
law = "field"
a_0 = 0.0023
a_1 = 1.0
a_2 = 1.28
a_3 = 0.25

[parameters]
c_b = 1e-3
WOB1 = 565.0
WOB2 = 565.0
t1 = 100.0
t2 = 100.0

[simulation]
t_end = 2.0
dt = 0.0002
output_dt = 0.01
n_samples = 1
refine = 1

[output]
dtype = "float64"
"""


def lagged_reference(t: np.ndarray, lagged: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The bit's speed and the motor torque of :data:`LAGGED` at ``t`` by scipy's DOP853 (rtol
    1e-11), written out from the equations; ``lagged=False``: the measured speed held at its
    start value (a kernel that gave a top's third state no rate)."""
    from scipy.integrate import solve_ivp

    J1, J2, k1, k2, c1, c2 = 1.0e-3, 2.0e-3, 20.0, 1.18, 0.01, 0.105
    J0, c_r, Omega, k_p, k_i, tau = 5.0e-3, 1.0e-3, 5.0, 0.05, 0.5, 0.05
    c_b, wob, a0, a1, a2, a3 = 1e-3, 565.0, 0.0023, 1.0, 1.28, 0.25

    def f(_, y):
        phi1, phi2, w1, w2, w0, integral, w_m = y
        S1 = c1 * (w0 - w1) + k1 * phi1
        S2 = c2 * (w1 - w2) + k2 * phi2
        T_b = wob * a0 * (np.tanh(a1 * w2) + a2 * w2 / (1.0 + a3 * w2 * w2))
        T_m = k_p * (Omega - w_m) + k_i * integral
        return [
            w0 - w1,
            w1 - w2,
            (S1 - S2) / J1,
            (S2 - c_b * w2 - T_b) / J2,
            (T_m - c_r * w0 - S1) / J0,
            Omega - w_m,
            (w0 - w_m) / tau if lagged else 0.0,
        ]

    y = solve_ivp(
        f, (0.0, t[-1]), np.zeros(7), method="DOP853", t_eval=t, rtol=1e-11, atol=1e-12
    ).y
    return y[3], k_p * (Omega - y[6]) + k_i * y[5]


def test_a_plugin_top_of_three_states_runs_every_state(plugin, tmp_path):
    """The kernel is generic over a top's states: the plugin's third, the lagged speed that its
    controller sees, moves at its own rate. The run agrees with the equations integrated by
    scipy to RK4's accuracy at this step; with the third state frozen it would be far off."""
    site, cache = plugin
    config, out = tmp_path / "lagged.toml", tmp_path / "lagged.h5"
    config.write_text(LAGGED)
    drillmc(["run", config, "-o", out, "--quiet"], site, cache, tmp_path)
    ran = datasets(out)
    t = ran["time"]
    w_b, T_m = lagged_reference(t)
    assert np.abs(ran["bit_speed"][0] - w_b).max() < 1e-6
    assert np.abs(ran["motor_torque"][0] - T_m).max() < 1e-7
    frozen = lagged_reference(t, lagged=False)[0]
    assert np.abs(frozen - w_b).max() > 0.1  # the test sees a frozen third state


def test_a_sweep_runs_grid_axes_of_the_plugin_s_law_and_top(plugin, tmp_path):
    """The plugin law's slip torque ``T_cb1`` and the plugin top's own setting ``top.speed``
    (its parameter ``Omega``, declared by the plugin) each reach the kernel's column."""
    site, cache = plugin
    grid = ["--grid", "parameters.T_cb1=1.8,2.2", "--grid", "top.speed=4,6", "--samples", "1"]
    maps = {}
    for name, models in (("demo", DEMO), ("tree", TREE)):
        out = tmp_path / f"{name}.map.h5"
        drillmc(
            ["sweep", chain(tmp_path, name, **models), *grid, "-o", out, "--quiet"],
            site,
            cache,
            tmp_path,
        )
        maps[name] = datasets(out)
        assert (tmp_path / f"{name}.map.sweep.h5").is_file()
    swept = maps["demo"]
    cells = set(
        zip(swept["parameters/T_cb1"].tolist(), swept["parameters/Omega"].tolist(), strict=True)
    )
    assert cells == {(1.8, 4.0), (1.8, 6.0), (2.2, 4.0), (2.2, 6.0)}
    assert len(set(swept["summary/int_w2"].tolist())) == 4  # each cell ran its own values
    assert_same(swept, maps["tree"])


def test_calibrate_fits_the_plugin_s_model_as_the_in_tree_one(plugin, tmp_path):
    """A fit of the plugin's law, top, reading and instrument: the in-tree model's fit, bit for
    bit (its search, its best values, its signals)."""
    site, cache = plugin
    fits = {}
    for name, models, sensors in (
        ("demo", DEMO, ("demo_bit", "demo_lag")),
        ("tree", TREE, ("bit", "lag")),
    ):
        extra = (
            f'\n[sensors]\ntorque = "{sensors[0]}"\ninstrument = "{sensors[1]}"\n'
            "tau_torque = 0.01\n"
        )
        model = chain(tmp_path, name, extra=extra, **models)
        out = tmp_path / f"{name}.fit.h5"
        drillmc(
            [
                "calibrate",
                RIG,
                "-o",
                out,
                "--window",
                "37",
                "39",
                "--model",
                model,
                "--fit",
                "T_cb1,tau_torque",
                "--bounds",
                "T_cb1=1.5:2.5",
                "--quiet",
            ],
            site,
            cache,
            tmp_path,
        )
        with h5py.File(out) as f:
            fits[name] = (datasets(out), float(f.attrs["cost"]), str(f.attrs["sensors"]))
    (demo, cost, sensors), (tree, tree_cost, _) = fits["demo"], fits["tree"]
    assert_same(demo, tree)
    assert cost == tree_cost and np.isfinite(cost)
    assert "demo_bit" in sensors and "demo_lag" in sensors
    assert set(demo) >= {"best/T_cb1", "best/tau_torque", "fit/bit_speed", "fit/torque_on_bit"}


def kernel_files(site: Path, cache: Path) -> list[str]:
    """The source files the chain kernel's cached entries under ``cache`` are keyed on, read
    where the plugin is installed (an entry's signature names the plugin's class)."""
    script = textwrap.dedent(f"""\
        import json, pickle, pathlib
        entries = [pickle.loads(p.read_bytes())[0] for p in pathlib.Path({str(cache)!r}).rglob(
            "*.nbc")]
        print(json.dumps([f for m in entries if any(f.endswith("chain.py") for f in m["files"])
                          for f in m["files"]]))
    """)
    done = subprocess.run(
        [sys.executable, "-c", script],
        env=environment(site, cache),
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(done.stdout)


def test_the_kernel_cache_follows_the_plugin_s_source(tmp_path):
    """As ``tests/test_jit_cache.py`` for an in-tree law: an edit to the plugin's law compiles
    the kernel afresh; another copy of the plugin (another environment's) is another file; and
    with the plugin uninstalled, an index that names its class still serves the tree's laws."""
    cache = tmp_path / "cache"
    site, other = install(tmp_path / "site"), install(tmp_path / "other")
    demo = chain(tmp_path, "demo", T_cb="2.0", n=1, **DEMO)

    def bit_speed(site: Path | None, config: Path, name: str) -> np.ndarray:
        out = tmp_path / f"{name}.h5"
        drillmc(["run", config, "-o", out, "--quiet"], site, cache, tmp_path)
        with h5py.File(out) as f:
            return f["bit_speed"][()]

    before = bit_speed(site, demo, "before")
    law = site / "drillmc_plugin_demo" / "demo_coulomb.py"
    text = law.read_text()
    assert text.count("    return T_cb\n") == 1
    law.write_text(text.replace("    return T_cb\n", "    return 0.8 * T_cb\n"))
    after = bit_speed(site, demo, "after")
    assert np.isfinite(before).all() and not np.array_equal(after, before)
    assert str(law) in kernel_files(site, cache)  # compiled into the kernel, the module keys it

    # The same module and class from another file: compiled afresh, not the edited copy's code.
    np.testing.assert_array_equal(bit_speed(other, demo, "other"), before)
    # The plugin gone: the in-tree law at the edited law's torque (0.8 * 2.0 N m, exactly).
    tree = chain(tmp_path, "tree", T_cb="1.6", n=1, **TREE)
    tree.write_text(tree.read_text().replace("T_cb2 = 2.0", "T_cb2 = 1.6"))
    np.testing.assert_array_equal(bit_speed(None, tree, "tree"), after)


# A plugin that cannot be taken: (group, entry point, its modules' sources, what the one line
# says). ``COULOMB`` is a copy of drillmc/laws/coulomb.py with its imports made absolute.
COULOMB = (
    (Path(__file__).resolve().parents[1] / "src" / "drillmc" / "laws" / "coulomb.py")
    .read_text()
    .replace("from ..spec", "from drillmc.spec")
    .replace("from .base", "from drillmc.laws.base")
)
RENAMED = COULOMB.replace('name="coulomb"', 'name="soft"')
BAD = {
    "no attribute": (
        "drillmc.laws",
        "soft = bad.soft",
        {"soft": "X = 1\n"},
        "module bad.soft has no LAW: a law plugin's module defines LAW, a "
        "drillmc.laws.base.Law, as drillmc/laws/coulomb.py does",
    ),
    "wrong type": (
        "drillmc.tops",
        "lift = bad.lift",
        {"lift": "TOP = 'lift'\n"},
        "bad.lift.TOP is a str, not a drillmc.tops.base.Top",
    ),
    "wrong sensor type": (
        "drillmc.sensors",
        "gauge = bad.gauge",
        {"gauge": "from drillmc.laws.coulomb import LAW as SENSOR\n"},
        "bad.gauge.SENSOR is a Law, not a drillmc.sensors.base.Reading or "
        "drillmc.sensors.base.Instrument",
    ),
    "an in-tree name": (
        "drillmc.laws",
        "coulomb = bad.coulomb",
        {"coulomb": COULOMB},
        "the law 'coulomb' is drillmc's own; give the plugin's a name of its own",
    ),
    "another name than its entry point's": (
        "drillmc.laws",
        "soft = bad.soft",
        {"soft": COULOMB},
        "bad.soft.LAW is the law 'coulomb': an entry point is named as the law it adds (its name)",
    ),
    "an in-tree columns class": (
        "drillmc.laws",
        "soft = bad.soft",
        {"soft": RENAMED},
        "its columns class is named 'CoulombColumns', as the columns "
        "class of the law 'coulomb' is",
    ),
    "an object": (
        "drillmc.laws",
        "soft = bad.soft:LAW",
        {"soft": RENAMED},
        "names 'bad.soft:LAW'; an entry point of drillmc.laws names a module, whose "
        "LAW drillmc takes",
    ),
    "an import error": (
        "drillmc.laws",
        "soft = bad.soft",
        {"soft": "import not_installed\n"},
        "cannot import bad.soft: ModuleNotFoundError: No module named 'not_installed'",
    ),
}


@pytest.mark.parametrize("case", BAD)
def test_a_plugin_that_cannot_be_taken_is_one_line_naming_it(case, tmp_path):
    group, entry, modules, message = BAD[case]
    site = tmp_path / "site"
    (site / "bad").mkdir(parents=True)
    (site / "bad" / "__init__.py").write_text("")
    for name, text in modules.items():
        (site / "bad" / f"{name}.py").write_text(text)
    name, value = (s.strip() for s in entry.split("="))
    write_distribution(site, "drillmc-plugin-bad", "0.2.0", {group: {name: value}})
    # Importing drillmc and its parser takes no plugin: a broken one breaks no `--help`.
    drillmc(["run", "--help"], site, tmp_path / "cache", tmp_path)
    # Any command that reads a model looks in the registries: the one line, before any work.
    config = chain(tmp_path, "tree", extra='\n[sensors]\ninstrument = "lag"\n', **TREE)
    done = drillmc(
        ["run", config, "-o", tmp_path / "out.h5", "--quiet"],
        site,
        tmp_path / "cache",
        tmp_path,
        code=2,
    )
    line = done.stderr.strip()
    assert "\n" not in line and "Traceback" not in line
    assert line.startswith(
        f"drillmc: error: entry point {group}:{name} (package drillmc-plugin-bad 0.2.0): "
    )
    assert message in line
    assert not (tmp_path / "out.h5").exists()


def test_two_packages_adding_one_name_are_refused_naming_both(tmp_path):
    site = install(tmp_path / "site")
    write_distribution(
        site,
        "drillmc-plugin-twin",
        "1.0",
        {"drillmc.tops": {"demo_speed": "drillmc_plugin_demo.demo_speed"}},
    )
    done = drillmc(
        ["run", chain(tmp_path, "tree", **TREE), "-o", tmp_path / "out.h5"],
        site,
        tmp_path / "cache",
        tmp_path,
        code=2,
    )
    line = done.stderr.strip()
    assert "\n" not in line and "entry point drillmc.tops:demo_speed (package " in line
    assert (
        "the top 'demo_speed' is also the entry point 'drillmc_plugin_demo.demo_speed' of "
        "package drillmc-plugin-" in line
    )


def test_a_plugin_that_looks_in_its_registry_on_import_sees_drillmc_s_own(tmp_path):
    """A plugin's module imported while its registry is built may look in it (no recursion):
    it sees drillmc's own laws, and the registry then holds the plugin too."""
    site = tmp_path / "site"
    (site / "peek").mkdir(parents=True)
    (site / "peek" / "__init__.py").write_text("")
    peek = "\nfrom drillmc.laws import LAWS\n\nSEEN = list(LAWS)\n"
    (site / "peek" / "soft.py").write_text(RENAMED.replace("CoulombColumns", "SoftColumns") + peek)
    write_distribution(site, "drillmc-plugin-peek", "1.0", {"drillmc.laws": {"soft": "peek.soft"}})
    script = (
        "from drillmc.laws import LAWS\nnames = list(LAWS)\nimport peek.soft\n"
        "print(names, peek.soft.SEEN)"
    )
    done = subprocess.run(
        [sys.executable, "-c", script],
        env=environment(site, tmp_path),
        capture_output=True,
        text=True,
        check=True,
    )
    own = ["karnopp_exp", "coulomb", "stribeck", "field"]
    assert done.stdout.strip() == f"{[*own, 'soft']} {own}"
