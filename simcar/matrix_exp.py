"""The matrix exponential of the small dense matrices the controllers' and the estimator's models
discretise each tick (exactly, zero-order hold). Pure NumPy."""
from __future__ import annotations

import math

import numpy as np


def expm_small(a: np.ndarray) -> np.ndarray:
    """exp(a) of a small dense matrix: scaling and squaring with a 12-term Taylor series (relative error
    ~1e-15 here). Plain matrix products: scipy.linalg.expm's LAPACK path costs ~100x more per call at
    this size (and far more when BLAS threads compete with other processes)."""
    norm = float(np.max(np.sum(np.abs(a), axis=1)))
    squarings = max(0, int(math.ceil(math.log2(norm / 0.5)))) if norm > 0.5 else 0
    x = a / (2.0 ** squarings)
    term = np.eye(len(a))
    out = term.copy()
    for k in range(1, 13):
        term = term @ x / k
        out += term
    for _ in range(squarings):
        out = out @ out
    return out
