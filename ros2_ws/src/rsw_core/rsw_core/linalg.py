"""Bit-reproducible small linear algebra.

BLAS may sum in a different order for a batch than for one vector, which would make the
node graph (one run) and the vectorized simulator (R runs) differ in the last bit. These
helpers sum over the last axis in a fixed order with elementwise ufuncs only, so a batch
of one and a batch of ten thousand give identical floats.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def matvec(m: Array, v: Array) -> Array:
    """Return m @ v over leading batch axes: m is (..., r, c), v is (..., c).

    Every entry is m[i, 0] v[0] + m[i, 1] v[1] + ... in this order, whatever the layout. A batch
    is summed row by row on 1-D views: an elementwise operation whose innermost axis has length r
    (2 here) costs numpy about 3 ns an element, a 1-D one a tenth of that (issue 15).
    """
    r, c = m.shape[-2:]
    if m.ndim == 2 and v.ndim == 1:
        acc = m[:, 0] * v[None, 0]
        for j in range(1, c):
            acc = acc + m[:, j] * v[None, j]
        return acc
    out = np.empty((*np.broadcast_shapes(m.shape[:-2], v.shape[:-1]), r))
    rows = cmatvec([[m[..., i, j] for j in range(c)] for i in range(r)], [v[..., j] for j in range(c)])
    for i, row in enumerate(rows):
        out[..., i] = row
    return out


def modal(m: Array, sigma: np.ndarray | int) -> Array:
    """m_sigma for 1-based modes of any batch shape: (m_modes, ...) -> (*sigma.shape, ...).

    np.take, not m[sigma - 1]: fancy indexing copies the small per-mode blocks one by one, about
    15x slower for a batch of 10,000 (issue 15); the values are the same.
    """
    return np.take(m, np.asarray(sigma) - 1, axis=0)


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


# ---------------------------------------------------------------- on components
# One run in a node is a few Python floats: numpy on 0-d or length-2 arrays costs about 1 us an
# operation, a float operation about 30 ns. These take a vector as its components (floats, or
# arrays of one batch shape) and a matrix as rows of components, and sum in the order matvec and
# sqnorm do, so one run as floats equals its row of a batch bit for bit (IEEE + and *, issue 15).


def cmatvec(m: Sequence[Sequence[Any]], v: Sequence[Any]) -> list[Any]:
    """matvec's fixed-order sums on components: entry i is m[i][0] v[0] + m[i][1] v[1] + ..."""
    # The paper's sizes written out (the same operations in the same order; the loop costs a third more).
    if len(v) == 2:
        v0, v1 = v
        return [row[0] * v0 + row[1] * v1 for row in m]
    if len(v) == 1:
        v0 = v[0]
        return [row[0] * v0 for row in m]
    out = []
    for row in m:
        acc = row[0] * v[0]
        for j in range(1, len(v)):
            acc = acc + row[j] * v[j]
        out.append(acc)
    return out


def csqnorm(v: Sequence[Any]) -> Any:
    """sqnorm's fixed-order sum on components."""
    if len(v) == 2:
        return v[0] * v[0] + v[1] * v[1]
    acc = v[0] * v[0]
    for c in v[1:]:
        acc = acc + c * c
    return acc
