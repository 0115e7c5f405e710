"""The switched linear plant x(k+1) = A_sigma x + B_sigma u (+ w(k), the process noise, when given)."""

from __future__ import annotations

import numpy as np

from rsw_core.linalg import Array, matvec, modal


def step(A: Array, B: Array, sigma: np.ndarray, x: Array, u: Array, w: Array | None = None) -> Array:
    """x(k+1) (..., n_x) from x(k) (..., n_x), u(k) (..., n_u) and the 1-based mode sigma(k) (...)."""
    nxt = matvec(modal(A, sigma), x) + matvec(modal(B, sigma), u)
    return nxt if w is None else nxt + w
