"""Machine code for the kernel's entries only (drillmc.kernel._deferred, issue 31): while an entry
compiles, its callees' libraries are linked into it, and neither optimised nor turned into machine
code alone; the results are the same bit for bit as numba's own finalizing gives."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numba import njit
from numba.core import event
from numba.extending import register_jitable

import drillmc
from drillmc.kernel import _deferred, blocks
from drillmc.kernel._deferred import compiles_deferred

ROOT = Path(__file__).resolve().parents[1]

needs_patch = pytest.mark.skipif(
    not _deferred.INSTALLED, reason="numba's libraries are not those the patch was written for"
)


def _compiled(fn, *args):
    """``fn(*args)`` and every numba dispatcher compiled for it, on numba's compile events."""
    seen = []

    class Listener(event.Listener):
        def on_start(self, ev):
            pass

        def on_end(self, ev):
            seen.append(ev.data["dispatcher"])

    with event.install_listener("numba:compile", Listener()):
        result = fn(*args)
    return result, seen


@needs_patch
def test_a_callee_compiled_inside_an_entry_is_linked_not_compiled_alone():
    @register_jitable(error_model="numpy")
    def callee(x):
        return np.exp(x) * 2.0 + 1.0

    @compiles_deferred
    @njit(error_model="numpy")
    def entry(a):
        out = np.empty_like(a)
        for i in range(a.size):
            out[i] = callee(a[i])
        return out

    a = np.linspace(-3.0, 3.0, 11)
    got, dispatchers = _compiled(entry, a)
    libraries = {d.py_func.__name__: [r.library for r in d.overloads.values()]
                 for d in dispatchers}  # fmt: skip
    assert set(libraries) >= {"entry", "callee"}
    (entry_library,) = libraries.pop("entry")
    assert "_drillmc_deferred" not in entry_library.__dict__  # the entry's has machine code
    deferred = [lib for libs in libraries.values() for lib in libs]
    assert all(lib.__dict__.get("_drillmc_deferred") is True for lib in deferred)  # none alone
    assert np.array_equal(got, np.exp(a) * 2.0 + 1.0)


def test_outside_an_entry_numba_finalizes_as_it_does():
    @njit
    def plain(x):
        return x + 1.0

    assert plain(1.0) == 2.0
    (result,) = plain.overloads.values()
    assert "_drillmc_deferred" not in result.library.__dict__


_SCRIPT = """
import json, sys
import numpy as np
import drillmc
from drillmc.kernel import blocks
path, n, overrides = sys.argv[1], int(sys.argv[2]), json.loads(sys.argv[3])
config = drillmc.load_config(path, samples=n, overrides=overrides)
out = blocks.integrate(config, drillmc.parameter_matrix(config))
np.savez(sys.argv[4], summary=out.summary, **out.outputs)
"""

#: A chain run through the exact path's entry (fewer samples than a group; the lanes' entry
#: compiles the same functions and twice as long) and the paper's kernel, each with a random
#: parameter.
RUNS = {
    "chain": ("navarro_lopez_4dof.toml", 3, ["simulation.t_end=30.0"]),
    "paper": ("paper_step.toml", 64, []),
}
_RANDOM = {
    "navarro_lopez_4dof.toml": [
        "parameters.T_sb1={distribution='uniform', support=[11500.0, 12700.0]}"
    ]
}


@needs_patch
@pytest.mark.parametrize("run", list(RUNS))
def test_the_kernel_compiled_with_numbas_own_finalizing_gives_the_same_bits(run, tmp_path):
    """A fresh process with the patch off (``DRILLMC_DEFER_LINKING=0``) and its own empty cache
    compiles the kernel as numba alone does; this process's kernel was compiled deferred."""
    name, n, overrides = RUNS[run]
    overrides = [*overrides, *_RANDOM.get(name, []), "output.dtype='float64'"]
    path = ROOT / "configs" / name
    env = dict(os.environ, DRILLMC_DEFER_LINKING="0", NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    npz = tmp_path / "numba.npz"
    subprocess.run(
        [sys.executable, "-c", _SCRIPT, str(path), str(n), json.dumps(overrides), str(npz)],
        check=True, env=env, cwd=tmp_path,
    )  # fmt: skip
    config = drillmc.load_config(path, samples=n, overrides=overrides)
    here = blocks.integrate(config, drillmc.parameter_matrix(config))
    theirs = np.load(npz)
    assert sorted(theirs.files) == sorted(["summary", *here.outputs])
    assert np.array_equal(theirs["summary"], here.summary, equal_nan=True)
    for key, value in here.outputs.items():
        assert np.array_equal(theirs[key], value, equal_nan=True), key


def test_the_patch_is_installed_under_the_numba_it_was_reviewed_against():
    """Under numba 0.68.1, whose methods the patch stands in for, it is on (a numba with other
    methods leaves it off, by their source's digest, and the kernels compile as numba does)."""
    import numba  # noqa: PLC0415

    if numba.__version__ == "0.68.1":
        assert _deferred.DIGEST in _deferred.REVIEWED


def test_the_patch_is_off_in_a_process_that_asks():
    code = "from drillmc.kernel import _deferred; print(_deferred.INSTALLED)"
    env = dict(os.environ, DRILLMC_DEFER_LINKING="0")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.strip() == "False"
