"""Element-wise maths that gives the same bits on every x86-64 CPU, for what feeds the simulation.

NumPy picks its SIMD kernels per CPU at run time: on AVX-512 Intel CPUs `np.sin`, `np.cos`,
`np.tanh` and `np.arctan2` of float64 use SVML's kernels, elsewhere the C library's; and
`np.convolve` sums through BLAS's `ddot`, whose kernel (and so its rounding) is chosen per CPU as
well. A last-bit difference in a track's centreline or road mesh is amplified by the closed loop
into a different log. These helpers use Python's `math` (the C library, one code path for every
CPU of the architecture) and sequential sums instead, so the tracks, the road mesh and hence the
uncompensated runs are bit-identical across x86-64 CPUs. They cost a few milliseconds per track
(built once per run), never anything per tick.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np


def _elementwise(fn: Callable[..., float], *arrays: np.ndarray) -> np.ndarray:
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in arrays))
    out = np.fromiter(map(fn, *(a.ravel().tolist() for a in arrays)), dtype=float, count=arrays[0].size)
    return out.reshape(arrays[0].shape)


def sin(x) -> np.ndarray:
    return _elementwise(math.sin, x)


def cos(x) -> np.ndarray:
    return _elementwise(math.cos, x)


def tanh(x) -> np.ndarray:
    return _elementwise(math.tanh, x)


def arctan2(y, x) -> np.ndarray:
    return _elementwise(math.atan2, y, x)


def hypot(x, y) -> np.ndarray:
    return _elementwise(math.hypot, x, y)


def moving_mean(values: np.ndarray, k: int) -> np.ndarray:
    """`np.convolve(values, np.ones(k) / k, mode="same")` without BLAS: each output is the sum of the
    same k inputs (zero outside the array) divided by k, summed in order."""
    values = np.asarray(values, dtype=float)
    if k == 1:
        return values.copy()
    n = len(values)
    total = np.concatenate([[0.0], np.cumsum(values)])   # a sequential scan: the same on every CPU
    hi = np.minimum(np.arange(n) + (k - 1) // 2 + 1, n)
    lo = np.maximum(np.arange(n) + (k - 1) // 2 + 1 - k, 0)
    return (total[hi] - total[lo]) / k
