"""The cost's signal processing: the zero-phase Butterworth low-pass, the instruments' linear
filters and the hysteresis cycle's sums, over rows of signals (a calibration's candidates).

Each gives what scipy's ``sosfiltfilt`` and ``lfilter`` and numpy's ``digitize``, ``gradient``
and ``bincount`` give, bit for bit, however it is computed: a few rows (a record, a fit's best
candidate, a plot) by scipy and numpy themselves, so that a command that reads or draws a
result never imports numba; :data:`COMPILED_ROWS` rows or more by
:mod:`drillmc.signal_kernels.compiled`, the rows as SIMD lanes: the low-pass 2-3 times as fast
as scipy's one row at a time, the cycle 7-10 times (a fit filters every candidate's signals
four times a generation). Either way a fit's search, its every generation and its result are
the same.
"""

from __future__ import annotations

import numpy as np

#: From this many rows on, the compiled loops run them (numba, imported on first use).
COMPILED_ROWS = 8


def sosfiltfilt(sos: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``scipy.signal.sosfiltfilt(sos, x)`` along the last axis (its default odd padding), bit
    for bit.

    Parameters
    ----------
    sos
        Second-order sections ``(n, 6)``, each ``a0`` one (scipy's ``butter(output="sos")``).
    x
        Signals, a row each along the last axis.

    Raises
    ------
    ValueError
        ``sos`` not sections with ``a0`` one, or ``x`` no longer than the padding (scipy's
        messages).
    """
    x = np.asarray(x, float)
    sos = np.asarray(sos, float)
    if sos.ndim != 2 or sos.shape[1] != 6 or len(sos) == 0 or not (sos[:, 3] == 1).all():
        raise ValueError(f"sos must be (n, 6) second-order sections with a0 = 1, got {sos!r}")
    if x.size < COMPILED_ROWS * x.shape[-1]:
        from scipy.signal import sosfiltfilt as scipys  # noqa: PLC0415

        return scipys(np.array(sos, float), x)  # a copy: scipy writes to its sections
    from .compiled import sosfiltfilt as compiled  # noqa: PLC0415

    return compiled(sos, x)


def lfilter(b: np.ndarray, a: np.ndarray, x: np.ndarray, zi: np.ndarray) -> np.ndarray:
    """Row ``r`` of ``x`` through ``scipy.signal.lfilter(b[r], a[r], x[r], zi=zi[r])``, bit for
    bit.

    Parameters
    ----------
    b, a
        Each row's filter ``(rows, n)``, ``n >= 2`` taps each, ``a[:, 0]`` nonzero.
    x
        Signals ``(rows, samples)``.
    zi
        Each row's initial state ``(rows, n - 1)``.

    Raises
    ------
    ValueError
        The shapes do not match.
    """
    b, a, x, zi = (np.asarray(v, float) for v in (b, a, x, zi))
    if b.ndim != 2 or a.shape != b.shape or b.shape[1] < 2 or zi.shape != (len(b), b.shape[1] - 1):
        raise ValueError(f"filters {b.shape} and {a.shape}, states {zi.shape} do not match")
    if x.ndim != 2 or len(x) != len(b):
        raise ValueError(f"{x.shape} signals for {len(b)} filters")
    if len(x) < COMPILED_ROWS:
        from scipy.signal import lfilter as scipys  # noqa: PLC0415

        out = np.empty_like(x)
        for r in range(len(x)):
            out[r] = scipys(b[r], a[r], x[r], zi=zi[r])[0]
        return out
    from .compiled import lfilter as compiled  # noqa: PLC0415

    return compiled(b, a, x, zi)


def cell_sums(
    speed: np.ndarray, torque: np.ndarray, edges: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """The hysteresis cycle's sums: each row's torque summed, and its samples counted, per
    (branch, bin) (``(rows, 2 * bins)``, branch 0 decelerating, 1 accelerating, the sums in
    the order of the samples). A sample counts where its speed is within ``edges`` (in the bin
    numpy's ``digitize`` gives it) and its torque is finite; its branch is the sign of numpy's
    ``gradient`` of the speed.

    Parameters
    ----------
    speed, torque
        Signals ``(rows, samples)``, at least two samples; speed [rad/s], torque [N m].
    edges
        The bins' edges [rad/s], increasing.
    dt
        The sampling step [s].

    Raises
    ------
    ValueError
        The shapes do not match, a row has fewer than two samples, or fewer than two edges.
    """
    speed, torque, edges = (np.asarray(v, float) for v in (speed, torque, edges))
    if speed.ndim != 2 or torque.shape != speed.shape or speed.shape[1] < 2 or len(edges) < 2:
        raise ValueError(
            f"speeds {speed.shape} and torques {torque.shape} are not rows of two samples or "
            f"more alike, or {len(edges)} edges make no bin"
        )
    if len(speed) >= COMPILED_ROWS:
        from .compiled import cell_sums as compiled  # noqa: PLC0415

        return compiled(speed, torque, edges, dt)
    n, bins = speed.shape[0], len(edges) - 1
    b = np.digitize(speed, edges[1:-1])  # 0 .. bins - 1
    inside = (speed >= edges[0]) & (speed <= edges[-1])
    branch = (np.gradient(speed, dt, axis=1) > 0).astype(int)
    cell = (np.arange(n)[:, None] * 2 + branch) * bins + b
    cell = np.where(inside & np.isfinite(torque), cell, n * 2 * bins)  # the last: left out
    size = n * 2 * bins + 1
    counts = np.bincount(cell.ravel(), minlength=size)[:-1]
    sums = np.bincount(cell.ravel(), weights=np.nan_to_num(torque).ravel(), minlength=size)[:-1]
    return sums.reshape(n, 2 * bins), counts.reshape(n, 2 * bins)
