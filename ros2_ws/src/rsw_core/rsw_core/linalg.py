"""Bit-reproducible small linear algebra.

BLAS may sum in a different order for a batch than for one vector, which would make the
node graph (one run) and the vectorized simulator (R runs) differ in the last bit. These
helpers sum over the last axis in a fixed order with elementwise ufuncs only, so a batch
of one and a batch of ten thousand give identical floats.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def matvec(m: Array, v: Array) -> Array:
    """Return m @ v over leading batch axes: m is (..., r, c), v is (..., c)."""
    acc = m[..., :, 0] * v[..., None, 0]
    for j in range(1, m.shape[-1]):
        acc = acc + m[..., :, j] * v[..., None, j]
    return acc


def sqnorm(v: Array) -> Array:
    """Return the squared 2-norm over the last axis, summed in a fixed order."""
    acc = v[..., 0] * v[..., 0]
    for j in range(1, v.shape[-1]):
        acc = acc + v[..., j] * v[..., j]
    return acc


def quad(v: Array, m: Array) -> Array:
    """Return v^T m v over leading batch axes (m broadcast against v's batch)."""
    mv = matvec(m, v)
    acc = v[..., 0] * mv[..., 0]
    for j in range(1, v.shape[-1]):
        acc = acc + v[..., j] * mv[..., j]
    return acc
