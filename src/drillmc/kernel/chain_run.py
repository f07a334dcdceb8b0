"""Running the chain kernel from Python: where a model's parameters are in its matrix, the
samples' state at ``t = 0``, and a whole run or a window of one through the kernel's entry
(:mod:`drillmc.kernel.chain`).

Two entries compute the same results bit for bit: :func:`~drillmc.kernel.chain.simulate_chain`,
the samples in groups of SIMD lanes, and :func:`~drillmc.kernel.chain.simulate_chain_exact`,
every step through the exact path one sample at a time, which compiles in half the time (it has
no lanes to compile). :func:`chain_entry` takes the lanes for a run of at least a group of
samples, where they pay, and the exact path for a smaller one (a test's, a calibration's
candidate), so that a small run's cold start is not the lanes' compile.
"""

from __future__ import annotations

import numba
import numpy as np

from .bookkeeping import Numerics, blank_failed, numerics, output_tuples, start_record
from .chain import (
    CHAIN_LANES,
    MAX_MOTOR_AFTER,
    MIN_MOTOR_AFTER,
    N_CHAIN_SUMMARIES,
    Rock,
    simulate_chain,
    simulate_chain_exact,
)
from .layout import EXACT_STEPS, N_RECORD


def chain_entry(run: Numerics, n: int):
    """The kernel's entry for a run of ``n`` samples: the lanes' for ``n >= CHAIN_LANES`` (and
    ``run.vector``), else the exact path's."""
    return simulate_chain if run.vector and n >= CHAIN_LANES else simulate_chain_exact


def model_columns(model, P: np.ndarray | None = None) -> tuple[np.ndarray, Rock, object, object]:
    """``cols``, ``rock``, ``law`` and ``top`` of :func:`simulate_chain` for ``model`` (a
    :class:`drillmc.models.chain.Chain`): where each of its parameters is in its matrix; the
    top's tuple is its modes' if some row of ``P`` engages them
    (:meth:`drillmc.tops.base.Top.kernel_columns`)."""
    from ..models.chain import LAYERS  # noqa: PLC0415

    ix = model.index
    names = model.string_names
    d = [ix[nm] for nm in names["d"]] + [-1] * (model.n - len(names["d"]))
    cols = np.array([[ix[nm] for nm in names["J"]], [ix[nm] for nm in names["k"]],
                     [ix[nm] for nm in names["c"]], d], dtype=np.int64)  # fmt: skip
    a1, a2 = (ix[spec.name] for spec in LAYERS[model.law.layer[0]])
    b1, b2 = (ix[spec.name] for spec in LAYERS[model.law.layer[-1]])
    rock = Rock(c_b=ix["c_b"], A1=a1, A2=a2, B1=b1, B2=b2, t1=ix["t1"], t2=ix["t2"])
    return cols, rock, model.law.column_tuple(ix), model.top.kernel_columns(ix, P)


def start_chain(n_samples: int, n: int, n_y: int, sticks: bool, y0: np.ndarray | None = None
                ) -> np.ndarray:  # fmt: skip
    """The chain kernel's state of ``n_samples`` samples at ``t = 0``: ``(n_samples, n_y +
    N_RECORD)``, by default at rest, untwisted and (for a law that sticks) stuck.

    Parameters
    ----------
    y0
        The state vector at ``t = 0`` (one row, or one per sample); a bit at zero speed starts
        stuck under a law that sticks.
    """
    state = np.zeros((n_samples, n_y + N_RECORD))
    if y0 is not None:
        state[:, :n_y] = np.broadcast_to(np.asarray(y0, dtype=np.float64), (n_samples, n_y))
    rec = state[:, n_y:]
    start_record(rec, state[:, 2 * n - 1], sticks)
    rec[:, MAX_MOTOR_AFTER] = -np.inf
    rec[:, MIN_MOTOR_AFTER] = np.inf
    return state


def integrate_chain(model, P: np.ndarray, run: Numerics, drive: np.ndarray | None = None
                    ) -> dict[str, np.ndarray]:  # fmt: skip
    """Every sample of ``P`` (the model's parameter rows) over the whole output grid, its
    trajectories of ``run``'s dtype (float32 if ``run.single``, else float64).

    Returns
    -------
    dict
        ``bit_speed``, ``torque_on_bit``, ``motor_torque``, ``string_torque`` ``(n, n_times)``,
        ``speed`` ``(n, n_inertias, n_times)`` if ``run.all_speeds``, ``summary`` ``(n,
        N_CHAIN_SUMMARIES)``, and ``exact_steps`` ``(n,)``, the nominal steps of each sample
        that the exact path took (the fast path took the others; :mod:`.chain_lanes`).
    """
    P = np.ascontiguousarray(P, dtype=np.float64)
    n, n_times = P.shape[0], run.n_times
    dtype = np.float32 if run.single else np.float64
    cols, rock, law, top = model_columns(model, P)
    out = {name: np.empty((n, n_times), dtype) for name in OUTPUTS[:-1]}
    speeds = np.empty((n, model.n_inertias if run.all_speeds else 0, n_times), dtype)
    summary = np.empty((n, N_CHAIN_SUMMARIES))
    state = start_chain(n, model.n, model.n_state, model.law.sticks)
    run = grouped(run, n)
    out64, out32 = chain_outputs(run, {**out, "speed": speeds})
    chain_entry(run, n)(P, run, cols, rock, law, top, drive, state, 0, n_times, out64, out32,
                        summary)  # fmt: skip
    if run.all_speeds:
        out["speed"] = speeds
    out["summary"] = summary
    out["exact_steps"] = state[:, model.n_state + EXACT_STEPS]
    return out


#: The chain kernel's outputs, in the order of its tuples (:func:`chain_outputs`).
OUTPUTS = ("bit_speed", "torque_on_bit", "motor_torque", "string_torque", "speed")


def chain_outputs(run: Numerics, outputs: dict[str, np.ndarray]) -> tuple[tuple, tuple]:
    """``out`` and ``out32`` of the chain kernel's entries for ``outputs`` (by the names
    of :data:`OUTPUTS`; ``speed`` may be absent: not stored):
    :func:`drillmc.kernel.bookkeeping.output_tuples`."""
    arrays = [outputs[name] for name in OUTPUTS[:-1]]
    speeds = outputs.get("speed")
    if speeds is None:
        speeds = np.empty((arrays[0].shape[0], 0, 0), arrays[0].dtype)
    return output_tuples(run, (*arrays, speeds))


def group_size(n: int, threads: int) -> int:
    """The samples of each group of a run of ``n`` (the last may have fewer): at most
    :data:`CHAIN_LANES`, in as many groups as make a multiple of the ``threads``, so that each
    thread advances about as many samples (195 candidates on two threads: four groups of 49,
    not 64, 64, 64 and 3, of which one thread took 128); on one thread, full groups. A sample's
    results are the same whatever its group."""
    if threads <= 1:  # full groups: whole SIMD vectors
        return CHAIN_LANES
    groups = max((n + CHAIN_LANES - 1) // CHAIN_LANES, 1)
    groups = min(max(n, 1), (groups + threads - 1) // threads * threads)
    return (max(n, 1) + groups - 1) // groups


def grouped(run: Numerics, n: int) -> Numerics:
    """``run`` with its groups sized (:func:`group_size`) for ``n`` samples on the threads the
    entry will run on; read here, since numba's ``get_num_threads`` inside the entry reads a
    ctypes pointer, and numba does not cache an entry that does."""
    return run._replace(group=group_size(n, numba.get_num_threads()))


def advance_chain(config, P: np.ndarray, state: np.ndarray, window: tuple[int, int],
                  outputs, summary: np.ndarray, vector: bool = True) -> None:  # fmt: skip
    """:func:`drillmc.kernel.blocks.advance` for a chain model: ``config``'s numerics, its
    measured drive (the prescribed or set speed), the model's columns."""
    from .driver import drive_table  # noqa: PLC0415

    model = config.model
    P = np.ascontiguousarray(P, dtype=np.float64)
    n = P.shape[0]
    k0, k1 = window
    if P.ndim != 2 or P.shape[1] != len(model.names):
        raise ValueError(f"P must be (n, {len(model.names)}) parameter rows, got {P.shape}")
    if state.shape != (n, model.n_state + N_RECORD):
        raise ValueError(f"state {state.shape} is not the state of {n} samples")
    run = grouped(numerics(config, outputs["bit_speed"].dtype, vector=vector), n)
    cols, rock, law, top = model_columns(model, P)
    out64, out32 = chain_outputs(run, outputs)
    entry = chain_entry(run, max(n, config.n_samples))  # the run's, not its last block's
    entry(P, run, cols, rock, law, top, drive_table(config), state, k0, k1, out64, out32,
          summary)  # fmt: skip
    if k1 == run.n_times:
        blank_failed(summary, outputs, k1 - k0)
