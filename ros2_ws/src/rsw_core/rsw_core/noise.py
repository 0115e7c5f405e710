"""Process noise w(k) and measurement noise v(k): Gaussian, one covariance per mode, own stream.

x(k+1) = A_s x(k) + B_s u(k) + w(k) and the sensor sends y(k) = x(k) + v(k), with w(k) ~ N(0, W_s)
and v(k) ~ N(0, V_s) for s = sigma(k). Every standard normal of a run is drawn up front from the
run's noise stream (rng.Stream.NOISE), so a scenario without noise draws nothing and stays bit for
bit what it was, and the plant node (batch ()) and the simulator ((R,)) scale identical numbers with
linalg.matvec (fixed-order sums). Covariances may be singular: the factor is the symmetric square
root from an eigendecomposition, clipped at zero, so L L^T = W to rounding.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rsw_core.linalg import Array, matvec, modal
from rsw_core.rng import Stream, stream


@dataclass(frozen=True)
class NoiseSpec:
    """Per-mode covariances (m, n_x, n_x); None: that noise is absent (exactly zero, nothing drawn)."""

    process: Array | None = None
    measurement: Array | None = None

    @property
    def active(self) -> bool:
        """Whether any noise is drawn at all."""
        return self.process is not None or self.measurement is not None

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, NoiseSpec):
            return NotImplemented

        def same(a: Array | None, b: Array | None) -> bool:
            return (a is None and b is None) or (a is not None and b is not None and np.array_equal(a, b))

        return same(self.process, other.process) and same(self.measurement, other.measurement)

    __hash__ = None  # type: ignore[assignment]


def factor(cov: Array) -> Array:
    """(m, n, n) symmetric square roots L_s with L_s L_s^T = cov_s (PSD, possibly singular)."""
    out = np.empty_like(cov)
    for i, c in enumerate(cov):
        lam, vec = np.linalg.eigh((c + c.T) / 2)
        out[i] = (vec * np.sqrt(np.clip(lam, 0.0, None))) @ vec.T
    return out


@dataclass(frozen=True)
class NoiseDraws:
    """Standard normals for steps 0..N-1: (..., N, n_x) for w and for v."""

    w: Array
    v: Array


def _draw_into(g: np.random.Generator, w: Array, v: Array) -> None:
    g.standard_normal(out=w)
    g.standard_normal(out=v)


def draw(seed: int, run_index: int, steps: int, n_x: int) -> NoiseDraws:
    """One run's standard normals (steps, n_x) for w and v from its own noise stream."""
    d = NoiseDraws(np.empty((steps, n_x)), np.empty((steps, n_x)))
    _draw_into(stream(seed, run_index, Stream.NOISE), d.w, d.v)
    return d


def draw_batch(seed: int, runs: int, steps: int, n_x: int, first_run: int = 0) -> NoiseDraws:
    """Every run's `draw`, (runs, steps, n_x), written in place."""
    d = NoiseDraws(np.empty((runs, steps, n_x)), np.empty((runs, steps, n_x)))
    for r in range(runs):
        _draw_into(stream(seed, first_run + r, Stream.NOISE), d.w[r], d.v[r])
    return d


class Noise:
    """One run's (batch ()) or R runs' ((R,)) noise, step by step; a noise-free spec returns None."""

    def __init__(self, spec: NoiseSpec, seed: int, run_index: int, runs: int | None, steps: int, n_x: int) -> None:
        self.Lw = None if spec.process is None else factor(spec.process)
        self.Lv = None if spec.measurement is None else factor(spec.measurement)
        self.draws: NoiseDraws | None = None
        if spec.active:
            self.draws = (draw(seed, run_index, steps, n_x) if runs is None
                          else draw_batch(seed, runs, steps, n_x, run_index))

    def process(self, k: int, sigma: np.ndarray) -> Array | None:
        """w(k) in mode sigma(k), or None without process noise."""
        if self.Lw is None or self.draws is None:
            return None
        return matvec(modal(self.Lw, sigma), self.draws.w[..., k, :])

    def measurement(self, k: int, sigma: np.ndarray) -> Array | None:
        """v(k) in mode sigma(k), or None without measurement noise."""
        if self.Lv is None or self.draws is None:
            return None
        return matvec(modal(self.Lv, sigma), self.draws.v[..., k, :])

    def sensed(self, k: int, sigma: np.ndarray, x: Array) -> Array:
        """y(k) = x(k) + v(k): what the sensor sends (x itself, the same array, without measurement noise)."""
        v = self.measurement(k, sigma)
        return x if v is None else x + v
