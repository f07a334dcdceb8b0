"""The compiled loops of :mod:`drillmc.signal_kernels`, the rows of signals as SIMD lanes.

scipy filters one row at a time, each a recursion whose every sample waits on the one before;
here the recursion runs across rows, sample by sample, so that LLVM vectorises it over the rows
(the rows' samples first laid out side by side, ``(samples, rows)``, by numpy's blocked
transpose). Each row's arithmetic is scipy's, in scipy's order, and without fused multiply-adds
(numba's default; scipy's wheels are built without them), so each result is scipy's to the last
bit (``tests/test_signal_kernels.py``).

Plain numba functions, each compiled once and cached on disk (numba's own cache: they call
nothing outside this module).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numba.extending import register_jitable

OPTIONS = {"cache": True, "error_model": "numpy"}
"""numba's error model (a division by zero gives inf or nan, as numpy and scipy do), cached on
disk; no ``fastmath``, not even contraction: scipy's arithmetic, operation by operation."""


def _ready(x: np.ndarray) -> np.ndarray:
    """``x`` as the compiled functions take it: float64, C-contiguous, aligned and writable (a
    read-only array would be another type, and another compile), copied only if need be."""
    return np.require(x, float, ("C", "A", "W"))


@register_jitable(error_model="numpy")
def _sections(
    sos: np.ndarray, z0: np.ndarray, z1: np.ndarray, y: np.ndarray, m: int, cur: np.ndarray
) -> None:
    """Sample ``m`` of every row of ``y`` (``(samples, rows)``) through the second-order
    sections ``sos`` in place, their states ``z0``, ``z1`` (``(sections, rows)``) advanced:
    scipy's ``_sosfilt`` (direct form II transposed), a section at a time across the rows,
    through the buffer ``cur`` (a row of its own: LLVM vectorises this loop, not one that
    reads and writes ``y`` in place)."""
    for r in range(cur.shape[0]):
        cur[r] = y[m, r]
    for s in range(sos.shape[0]):
        b0, b1, b2, a1, a2 = sos[s, 0], sos[s, 1], sos[s, 2], sos[s, 4], sos[s, 5]
        for r in range(cur.shape[0]):
            x = cur[r]
            x_new = b0 * x + z0[s, r]
            z0[s, r] = b1 * x - a1 * x_new + z1[s, r]
            z1[s, r] = b2 * x - a2 * x_new
            cur[r] = x_new
    for r in range(cur.shape[0]):
        y[m, r] = cur[r]


@register_jitable(error_model="numpy")
def _start(zi: np.ndarray, z0: np.ndarray, z1: np.ndarray, y: np.ndarray, m: int) -> None:
    """The sections' states of every row started at ``zi`` times the row's sample ``m``."""
    for s in range(zi.shape[0]):
        for r in range(y.shape[1]):
            z0[s, r] = zi[s, 0] * y[m, r]
            z1[s, r] = zi[s, 1] * y[m, r]


@njit(**OPTIONS)
def _sosfiltfilt(sos: np.ndarray, zi: np.ndarray, x: np.ndarray, edge: int) -> np.ndarray:
    """Rows of ``x`` (side by side, ``(samples, rows)``, more samples than ``edge``) through
    ``sos`` forward and backward, as scipy's ``sosfiltfilt`` with its odd extension of
    ``edge`` samples at each end and each pass started at ``zi`` (``sosfilt_zi``) times the
    first sample; ``(samples + 2 edge, rows)``, the extension kept."""
    N, R = x.shape
    M = N + 2 * edge
    y = np.empty((M, R))
    for m in range(edge):
        for r in range(R):
            y[m, r] = 2.0 * x[0, r] - x[edge - m, r]
    for i in range(N):
        for r in range(R):
            y[edge + i, r] = x[i, r]
    for j in range(edge):
        for r in range(R):
            y[edge + N + j, r] = 2.0 * x[N - 1, r] - x[N - 2 - j, r]
    z0 = np.empty((sos.shape[0], R))
    z1 = np.empty((sos.shape[0], R))
    cur = np.empty(R)
    _start(zi, z0, z1, y, 0)  # forward
    for m in range(M):
        _sections(sos, z0, z1, y, m, cur)
    _start(zi, z0, z1, y, M - 1)  # backward, from the forward pass's end
    for m in range(M - 1, -1, -1):
        _sections(sos, z0, z1, y, m, cur)
    return y


def sosfiltfilt(sos: np.ndarray, x: np.ndarray) -> np.ndarray:
    """:func:`drillmc.signal_kernels.sosfiltfilt`, the rows filtered together."""
    from scipy.signal import sosfilt_zi  # noqa: PLC0415

    sos = _ready(sos)
    x = np.asarray(x, float)
    ntaps = 2 * len(sos) + 1 - min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
    edge = 3 * ntaps
    if x.shape[-1] <= edge:
        raise ValueError(
            f"The length of the input vector x must be greater than padlen, which is {edge}."
        )
    side_by_side = _ready(x.reshape(-1, x.shape[-1]).T)  # numpy's blocked transpose
    y = _sosfiltfilt(sos, sosfilt_zi(sos), side_by_side, edge)[edge:-edge]
    return np.ascontiguousarray(y.T).reshape(x.shape)  # C order, as scipy's


@njit(**OPTIONS)
def _lfilter(b: np.ndarray, a: np.ndarray, x: np.ndarray, zi: np.ndarray) -> np.ndarray:
    """Rows of ``x`` (side by side, ``(samples, rows)``) each through its own filter ``b[r]``,
    ``a[r]`` (``(rows, n)``, ``n >= 2``) from its state ``zi[r]``: scipy's ``lfilter`` (its
    coefficients divided by ``a0``, direct form II transposed), a sample at a time across the
    rows; ``(samples, rows)``."""
    N, R = x.shape
    n = b.shape[1]
    bn = np.empty((n, R))
    an = np.empty((n, R))
    z = np.empty((n - 1, R))
    for r in range(R):
        for k in range(n):
            bn[k, r] = b[r, k] / a[r, 0]
            an[k, r] = a[r, k] / a[r, 0]
        for k in range(n - 1):
            z[k, r] = zi[r, k]
    y = np.empty((N, R))
    x_i, y_i = np.empty(R), np.empty(R)  # the step's input and output across the rows
    for i in range(N):  # a tap at a time across the rows, as LLVM vectorises it
        for r in range(R):
            x_i[r] = x[i, r]
            y_i[r] = z[0, r] + bn[0, r] * x_i[r]
        for k in range(1, n - 1):
            for r in range(R):
                z[k - 1, r] = z[k, r] + x_i[r] * bn[k, r] - y_i[r] * an[k, r]
        for r in range(R):
            z[n - 2, r] = x_i[r] * bn[n - 1, r] - y_i[r] * an[n - 1, r]
            y[i, r] = y_i[r]
    return y


def lfilter(b: np.ndarray, a: np.ndarray, x: np.ndarray, zi: np.ndarray) -> np.ndarray:
    """:func:`drillmc.signal_kernels.lfilter` (its shapes checked), the rows filtered
    together."""
    b, a, zi = _ready(b), _ready(a), _ready(zi)
    return np.ascontiguousarray(_lfilter(b, a, _ready(x.T), zi).T)  # C order, as scipy's


@njit(**OPTIONS)
def _cells(
    speed: np.ndarray, torque: np.ndarray, inner: np.ndarray, low: float, high: float, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Each row's torque sums and sample counts per (branch, bin) (``(rows, 2, bins)``)."""
    R, N = speed.shape
    bins = len(inner) + 1
    sums = np.zeros((R, 2, bins))
    counts = np.zeros((R, 2, bins), np.int64)
    for r in range(R):
        for i in range(N):
            w, T = speed[r, i], torque[r, i]
            if not (w >= low and w <= high and np.isfinite(T)):
                continue
            b = 0  # the bin: how many inner edges are at or below w (numpy's digitize)
            while b < len(inner) and inner[b] <= w:
                b += 1
            if i == 0:  # the branch: numpy's gradient's sign, one-sided at the ends
                slope = (speed[r, 1] - speed[r, 0]) / dt
            elif i == N - 1:
                slope = (speed[r, N - 1] - speed[r, N - 2]) / dt
            else:
                slope = (speed[r, i + 1] - speed[r, i - 1]) / (2.0 * dt)
            branch = 1 if slope > 0 else 0
            sums[r, branch, b] += T
            counts[r, branch, b] += 1
    return sums, counts


def cell_sums(
    speed: np.ndarray, torque: np.ndarray, edges: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`drillmc.signal_kernels.cell_sums`, the rows one after another (each sample's
    bin found by walking the edges, its branch by the gradient's formula)."""
    speed, torque, edges = _ready(speed), _ready(torque), _ready(edges)
    sums, counts = _cells(speed, torque, _ready(edges[1:-1]), edges[0], edges[-1], float(dt))
    return sums.reshape(len(speed), -1), counts.reshape(len(speed), -1)
