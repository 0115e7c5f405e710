"""The switched linear plant x(k+1) = A_sigma x + B_sigma u (+ w(k), the process noise, when given)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rsw_core.linalg import Array, caffine, matvec, modal

Rows = Sequence[Sequence[Sequence[float]]]  # per mode, a matrix as nested lists (ndarray.tolist())


def step(A: Array, B: Array, sigma: np.ndarray, x: Array, u: Array, w: Array | None = None) -> Array:
    """x(k+1) (..., n_x) from x(k) (..., n_x), u(k) (..., n_u) and the 1-based mode sigma(k) (...)."""
    nxt = matvec(modal(A, sigma), x) + matvec(modal(B, sigma), u)
    return nxt if w is None else nxt + w


def step_one(A: Rows, B: Rows, sigma: int, x: list[float], u: list[float],
             w: list[float] | None = None) -> list[float]:
    """`step` for one run as Python floats (the plant node), A and B as nested lists: the same floats."""
    s = sigma - 1
    nxt = caffine(A[s], x, B[s], u)
    return nxt if w is None else [a + b for a, b in zip(nxt, w, strict=True)]
