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
    # The paper's sizes (K is 1 x 2 or 2 x 2) written out: the same operations in the same order,
    # without a comprehension (on Python 3.11 a comprehension is a function call: most of the time here).
    if len(v) == 2 and len(m) in (1, 2):
        v0, v1 = v
        if len(m) == 1:
            ((m0, m1),) = m
            return [m0 * v0 + m1 * v1]
        (m00, m01), (m10, m11) = m
        return [m00 * v0 + m01 * v1, m10 * v0 + m11 * v1]
    out = []
    for row in m:
        acc = row[0] * v[0]
        for j in range(1, len(v)):
            acc = acc + row[j] * v[j]
        out.append(acc)
    return out


def caffine(a: Sequence[Sequence[Any]], x: Sequence[Any], b: Sequence[Sequence[Any]], u: Sequence[Any]) -> list[Any]:
    """A x + B u on components: entry i is (A x)_i + (B u)_i, each product's sum in cmatvec's order."""
    if len(x) == 2 and len(a) == 2 and len(u) in (1, 2):  # the paper's examples (n_u 1 or 2), written out as cmatvec's
        (a00, a01), (a10, a11) = a
        x0, x1 = x
        if len(u) == 1:
            (b0,), (b1,) = b
            u0 = u[0]
            return [a00 * x0 + a01 * x1 + b0 * u0, a10 * x0 + a11 * x1 + b1 * u0]
        (b00, b01), (b10, b11) = b
        u0, u1 = u
        return [(a00 * x0 + a01 * x1) + (b00 * u0 + b01 * u1), (a10 * x0 + a11 * x1) + (b10 * u0 + b11 * u1)]
    return [p + q for p, q in zip(cmatvec(a, x), cmatvec(b, u), strict=True)]


def csqnorm(v: Sequence[Any]) -> Any:
    """sqnorm's fixed-order sum on components."""
    if len(v) == 2:
        v0, v1 = v
        return v0 * v0 + v1 * v1
    acc = v[0] * v[0]
    for c in v[1:]:
        acc = acc + c * c
    return acc


def csqdist(v: Sequence[Any], w: Sequence[Any]) -> Any:
    """csqnorm of v - w: the differences first, then csqnorm's sum (the same floats as on a list of them)."""
    if len(v) == 2 and len(w) == 2:
        d0, d1 = v[0] - w[0], v[1] - w[1]
        return d0 * d0 + d1 * d1
    return csqnorm([a - b for a, b in zip(v, w, strict=True)])
