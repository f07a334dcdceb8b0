"""The kernel's on-disk cache follows every module compiled into it (issue 27 point 8).

numba's own cache is keyed on the entry's file: after a law's, a top's or a kernel module's edit
it loaded the old machine code. Each test edits a temporary copy of the sources and runs them in
a fresh process, so the cache on disk, not the process's, is what is tested.
"""

from __future__ import annotations

import os
import pickle
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import h5py
import numpy as np

SRC = Path(__file__).resolve().parents[1] / "src" / "drillmc"

CHAIN = """\
[string]
J = [1.0e-3, 2.1e-4]
k = [20.0, 1.18]
c = [0.01, 0.105]

[top]
kind = "speed"
speed = 5.0

[bit]
law = "coulomb"

[parameters]
c_b = 1e-3
T_cb1 = 2.0
T_cb2 = 2.0
T_sb1 = 2.96
T_sb2 = 2.96
t1 = 100.0
t2 = 100.0

[simulation]
t_end = 2.0
dt = 0.001
output_dt = 0.01
n_samples = 1
refine = 1
"""


def _env(path: Path, cache: Path) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(path), "NUMBA_CACHE_DIR": str(cache)}


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert text.count(old) == 1, f"{old!r} is not once in {path}"
    path.write_text(text.replace(old, new))


def _run_chain(src: Path, cache: Path, config: Path, out: Path) -> np.ndarray:
    subprocess.run(
        [
            sys.executable,
            "-m",
            "drillmc",
            "run",
            str(config),
            "-o",
            str(out),
            "--force",
            "--quiet",
        ],
        env=_env(src, cache),
        check=True,
    )
    with h5py.File(out, "r") as f:
        return np.concatenate([f["bit_speed"][...].ravel(), f["torque_on_bit"][...].ravel()])


def _manifests(cache: Path) -> list[dict]:
    """The manifests of every entry cached under ``cache``."""
    return [pickle.loads(p.read_bytes())[0] for p in cache.rglob("*.nbc")]


def test_editing_a_law_recompiles_the_chain_kernel(tmp_path):
    src = tmp_path / "src"
    shutil.copytree(SRC, src / "drillmc", ignore=shutil.ignore_patterns("__pycache__"))
    found = subprocess.run(
        [sys.executable, "-c", "import drillmc; print(drillmc.__file__)"],
        env=_env(src, tmp_path / "x"),
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    assert Path(found).is_relative_to(src)  # the copy runs, not the installed package
    config = tmp_path / "chain.toml"
    config.write_text(CHAIN)
    cache = tmp_path / "cache"

    before = _run_chain(src, cache, config, tmp_path / "before.h5")
    # The kernel's entry is kernel/chain.py; the law's slip torque is compiled into it.
    _edit(src / "drillmc" / "laws" / "coulomb.py", "    return T_cb\n", "    return 0.8 * T_cb\n")
    after = _run_chain(src, cache, config, tmp_path / "after.h5")
    cold = _run_chain(src, tmp_path / "cold", config, tmp_path / "cold.h5")

    assert np.all(np.isfinite(before))
    assert not np.array_equal(after, before)  # the edited law ran, not the cached one
    np.testing.assert_array_equal(after, cold)  # and it is the edited law's kernel, bit for bit

    # What the chain kernel's entry was keyed on: derived, the law and top it compiled in and
    # the kernel's modules, not the laws and tops it did not.
    (m,) = [m for m in _manifests(cache) if any(p.endswith("chain.py") for p in m["files"])]
    files = {str(Path(p).relative_to(src / "drillmc")) for p in m["files"]}
    kernel = {
        f"kernel/{name}.py"
        for name in ("chain", "physics", "profile", "top_drive", "karnopp", "bookkeeping")
    }
    assert kernel | {"laws/coulomb.py", "tops/speed.py"} <= files
    assert (
        not {"laws/stribeck.py", "laws/field.py", "tops/pi.py", "cli.py", "kernel/driver.py"}
        & files
    )
    # kernel/layout.py compiles no function; its row numbers are read as constants.
    assert ("drillmc.kernel.chain", "DIRECTION", "") in m["values"]


TOY = {
    "__init__.py": "",
    "consts.py": "SCALE = 2.0\n",
    "helper.py": """\
        from numba.extending import register_jitable

        from . import consts
        from .consts import SCALE


        @register_jitable
        def g(x):
            return SCALE * x + consts.OFFSET
    """,
    "unused.py": """\
        from numba.extending import register_jitable


        @register_jitable
        def h(x):
            return x
    """,
    "entry.py": """\
        import numpy as np
        from numba import prange

        from drillmc.kernel._jit import kernel_entry

        from . import unused  # noqa: F401 - imported, never compiled in
        from .helper import g


        @kernel_entry
        def f(a):
            out = np.empty_like(a)
            for i in prange(a.shape[0]):
                out[i] = g(a[i])
            return out
    """,
}
RUN_TOY = """\
import numpy as np
from toy.entry import f
print(f(np.arange(3.0)).tolist(), sum(f.stats.cache_hits.values()))
"""


def _run_toy(root: Path, cache: Path) -> tuple[list[float], int]:
    env = _env(root, cache)
    env["PYTHONPATH"] = os.pathsep.join([str(root), str(SRC.parent)])
    out = subprocess.run(
        [sys.executable, "-c", RUN_TOY], env=env, capture_output=True, text=True, check=True
    ).stdout.split(" ", 3)
    return [float(v.strip("[],")) for v in out[:3]], int(out[3])


def test_the_cache_follows_callees_and_constants_of_other_modules(tmp_path):
    pkg = tmp_path / "toy"
    pkg.mkdir()
    for name, text in TOY.items():
        (pkg / name).write_text(textwrap.dedent(text))
    (pkg / "consts.py").write_text("SCALE = 2.0\nOFFSET = 1.0\n")
    cache = tmp_path / "cache"

    assert _run_toy(tmp_path, cache) == ([1.0, 3.0, 5.0], 0)  # compiled
    assert _run_toy(tmp_path, cache) == ([1.0, 3.0, 5.0], 1)  # loaded: a warm start
    # A module imported but never compiled in: the entry stays valid.
    _edit(pkg / "unused.py", "return x", "return -x")
    assert _run_toy(tmp_path, cache) == ([1.0, 3.0, 5.0], 1)
    # A constant imported by name from a module that compiles nothing.
    _edit(pkg / "consts.py", "SCALE = 2.0", "SCALE = 3.0")
    assert _run_toy(tmp_path, cache) == ([1.0, 4.0, 7.0], 0)
    assert _run_toy(tmp_path, cache) == ([1.0, 4.0, 7.0], 1)
    # A constant read as a module's attribute.
    _edit(pkg / "consts.py", "OFFSET = 1.0", "OFFSET = 5.0")
    assert _run_toy(tmp_path, cache) == ([5.0, 8.0, 11.0], 0)
    # The callee's own module.
    _edit(pkg / "helper.py", "SCALE * x", "SCALE * x * x")
    assert _run_toy(tmp_path, cache) == ([5.0, 8.0, 17.0], 0)
    assert _run_toy(tmp_path, cache) == ([5.0, 8.0, 17.0], 1)
    # NUMBA_CACHE_DIR is where it is kept (the toy's sources are left without a cache).
    assert list(cache.rglob("*.nbi")) and not list(pkg.rglob("*.nb[ic]"))


RUN_ENTRIES = """\
import drillmc
from drillmc.kernel import chain
for n in (4, 70):  # the exact path's entry, and the lanes' on two threads
    config = drillmc.load_config("chain.toml", samples=n)
    drillmc.integrate(config, drillmc.parameter_matrix(config))
entries = (chain.simulate_chain_exact, chain.simulate_chain)
print(*(sum(e.stats.cache_hits.values()) for e in entries))
"""


def test_both_chain_entries_are_loaded_from_the_cache_in_a_second_process(tmp_path):
    """Neither entry reads a value numba cannot cache (a ctypes pointer, as numba's own
    ``get_num_threads`` is inside compiled code): a second process compiles nothing."""
    (tmp_path / "chain.toml").write_text(CHAIN)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), "NUMBA_NUM_THREADS": "2"}
    runs = [
        subprocess.run([sys.executable, "-c", RUN_ENTRIES], env=env, cwd=tmp_path,
                       capture_output=True, text=True, check=True)
        for _ in range(2)
    ]  # fmt: skip
    assert "Cannot cache" not in runs[0].stderr, runs[0].stderr
    assert runs[0].stdout.split() == ["0", "0"]  # compiled
    assert runs[1].stdout.split() == ["1", "1"]  # each loaded
