"""Shared helpers: the reference solver, kernel runs on chosen parameter rows; and the order
the two workers take the test files in (:data:`DURATIONS`)."""

from __future__ import annotations

import collections
import json
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import h5py
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the independent implementations in kernels/

import drillmc  # noqa: E402
from drillmc.cli import main  # noqa: E402
from drillmc.config import PARAMETER_NAMES  # noqa: E402
from drillmc.sidecar import replace_whole  # noqa: E402
from kernels import reference  # noqa: E402

CONFIGS = ROOT / "configs"

#: Each test file's seconds (setup, call and teardown) in a recorded run of the whole suite
#: (``python -m pytest --record-durations tests/durations.json``). The files are collected
#: longest first and handed out in that order (``--no-loadscope-reorder``), so that the two
#: workers do not end with one running a long file alone; a file not in it goes last. Stale
#: numbers cost only time.
DURATIONS = Path(__file__).with_name("durations.json")


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--record-durations",
        type=Path,
        metavar="JSON",
        help="write each test file's seconds to JSON (tests/durations.json orders the files)",
    )


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    try:
        seconds = json.loads(DURATIONS.read_text())
    except (OSError, ValueError):
        return
    items.sort(key=lambda item: -seconds.get(item.nodeid.partition("::")[0], 0.0))  # stable


_seconds: collections.Counter[str] = collections.Counter()


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    _seconds[report.nodeid.partition("::")[0]] += report.duration


def pytest_sessionfinish(session: pytest.Session) -> None:
    target = session.config.getoption("--record-durations")
    if target is None or hasattr(session.config, "workerinput"):  # the controller writes it
        return
    ordered = sorted(_seconds.items(), key=lambda kv: -kv[1])
    text = json.dumps({f: round(t, 1) for f, t in ordered}, indent=1) + "\n"
    replace_whole(target, text.encode())  # drillmc's own whole write: partial, then renamed


def paper_config(**settings: object) -> drillmc.Config:
    """The paper's configuration with ``--set``-style overrides given as keywords.

    ``shape="linear"`` sets ``transition.shape``; ``c_b=0.003`` sets ``parameters.c_b``.
    """
    sections = {
        "shape": "transition",
        "step_at": "transition",
        "t_end": "simulation",
        "dt": "simulation",
        "output_dt": "simulation",
        "n_samples": "simulation",
        "seed": "simulation",
        "refine": "simulation",
        "dtype": "output",
        "chunk_samples": "output",
    }
    overrides = [
        f"{sections.get(k, 'parameters')}.{k}={v!r}"
        if not isinstance(v, str)
        else f"{sections.get(k, 'parameters')}.{k}={v}"
        for k, v in settings.items()
    ]
    return drillmc.load_config(None, overrides=overrides)


def reference_runs(config: drillmc.Config, P: np.ndarray) -> list[dict[str, np.ndarray]]:
    """The event-driven reference for every row of ``P``, on ``config``'s output grid."""
    return [
        reference.simulate(
            dict(zip(PARAMETER_NAMES, row, strict=True)),
            shape=config.shape,
            step_at=config.step_at,
            t_end=config.t_end,
            output_dt=config.output_dt,
            drive=config.drive_values,
            initial=(config.initial_bit_speed, config.initial_twist),
        )
        for row in P
    ]


def max_errors(
    config: drillmc.Config, P: np.ndarray, refs: list[dict[str, np.ndarray]]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-sample max |error| of bit speed [rad/s] and torque [N m]; the kernel's summary."""
    w, T, S = drillmc.integrate(config, P, dtype="float64")
    ref_w = np.array([r["bit_speed"] for r in refs])
    ref_T = np.array([r["torque_on_bit"] for r in refs])
    return np.abs(w - ref_w).max(axis=1), np.abs(T - ref_T).max(axis=1), S


@pytest.fixture(scope="session")
def paper_step() -> drillmc.Config:
    return drillmc.load_config(CONFIGS / "paper_step.toml")


def rerun_fit(
    fit_file: Path, where: Path, pairs: dict[str, str] | None = None
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], Path]:
    """``drillmc run`` of a fit file's fitted configuration (its ``config`` attribute), written
    into ``where``: the fit's window datasets ``/fit/<name>`` and the rerun's datasets on the
    same times, by the fit's names (``pairs``: fit name -> run name; the bit speed's by
    default), and the rerun's file."""
    pairs = pairs or {"bit_speed": "bit_speed"}
    with h5py.File(fit_file) as fit:
        (where / "fitted.toml").write_text(fit.attrs["config"])
        window_time, start = fit["fit/time"][:], float(fit.attrs["start"])
        fitted = {name: fit[f"fit/{name}"][:] for name in pairs}
    out = where / "rerun.h5"
    assert main(["run", str(where / "fitted.toml"), "-o", str(out), "--quiet"]) == 0
    with h5py.File(out) as run:
        keep = run["time"][:] + start >= window_time[0] - 1e-9
        rerun = {name: run[other][0, keep] for name, other in pairs.items()}
    return fitted, rerun, out


@contextmanager
def tmpfs(mount: Path, options: str, why: str = "") -> Iterator[Path]:
    """A tmpfs mounted at ``mount`` (made) with ``options`` (``"size=1m"``, ``"ro,size=1m"``:
    a small or a read-only file system, refused to root too) for the ``with`` block, or the
    test skipped where none can be mounted (``why``: what covers it then)."""
    mount.mkdir(parents=True, exist_ok=True)
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(mount)],
        capture_output=True,
        check=False,
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs ({options}) here{why}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", str(mount)], check=False)
