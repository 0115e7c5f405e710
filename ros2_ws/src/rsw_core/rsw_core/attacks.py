"""The paper's attacks on the sensor-to-controller channel: Bernoulli deception and DoS.

Every random draw of a run is made up front from the run's attack stream (see rng), so the
attacker node and the vectorized simulator consume identical numbers. What depends on the
state at run time (the worst-case direction) is a pure function of those draws and x(k).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rsw_core.linalg import Array, sqnorm
from rsw_core.rng import Stream, stream
from rsw_core.scenario import AttackSpec

BoolArray = np.ndarray


@dataclass(frozen=True)
class AttackDraws:
    """Uniforms deciding the attacks and the raw material of x_a, for steps 0..N-1."""

    uniform: Array  # (..., N, 2)
    direction: Array  # (..., N, n_x) standard normals
    radius: Array  # (..., N) radial fraction U^(1/n_x) of a uniform draw in the unit ball

    def at(self, k: int) -> tuple[Array, Array, Array]:
        return self.uniform[..., k, :], self.direction[..., k, :], self.radius[..., k]


def draw(seed: int, run_index: int, steps: int, n_x: int) -> AttackDraws:
    g = stream(seed, run_index, Stream.ATTACK)
    uniform = g.random((steps, 2))
    direction = g.standard_normal((steps, n_x))
    # The power is taken here, per run, so the graph and the batch apply it to identical
    # arrays; the per-step code then needs only + - * / sqrt, which are exact everywhere.
    radius = g.random(steps) ** (1.0 / n_x)
    return AttackDraws(uniform, direction, radius)


def draw_batch(seed: int, runs: int, steps: int, n_x: int, first_run: int = 0) -> AttackDraws:
    parts = [draw(seed, first_run + r, steps, n_x) for r in range(runs)]
    return AttackDraws(np.stack([p.uniform for p in parts]), np.stack([p.direction for p in parts]),
                       np.stack([p.radius for p in parts]))


def flags(spec: AttackSpec, uniform: Array) -> tuple[BoolArray, BoolArray]:
    """Return (alpha(k), beta(k)). Dependent attacks split one uniform so they never coincide."""
    u0 = uniform[..., 0]
    if spec.dependent:
        alpha = u0 < spec.alpha_bar
        beta = (u0 >= spec.alpha_bar) & (u0 < spec.alpha_bar + spec.beta_bar)
    else:
        alpha = u0 < spec.alpha_bar
        beta = uniform[..., 1] < spec.beta_bar
    return alpha, beta


def _unit(v: Array) -> Array:
    norm = np.sqrt(sqnorm(v))
    safe = np.where(norm > 0.0, norm, 1.0)
    out = v / safe[..., None]
    # A zero normal draw has probability zero; map it to the first axis rather than NaN.
    e1 = np.zeros_like(v)
    e1[..., 0] = 1.0
    return np.where((norm > 0.0)[..., None], out, e1)


def deception_value(spec: AttackSpec, x: Array, direction: Array, radius: Array) -> Array:
    """The false data x_a(k), always within ||x_a|| <= spec.bound."""
    bound = spec.bound
    if spec.generator == "ball":
        return _unit(direction) * (bound * np.asarray(radius))[..., None]
    if spec.generator == "sphere":
        return _unit(direction) * bound
    if spec.generator == "worst_case":
        # Point the false state opposite the true one at full strength, so u = K x_a pushes
        # the plant away from where feedback would take it; at x = 0 use the drawn direction.
        xnorm = np.sqrt(sqnorm(x))
        worst = -_unit(x) * bound
        return np.where((xnorm > 0.0)[..., None], worst, _unit(direction) * bound)
    if spec.generator == "constant":
        assert spec.constant is not None
        return np.broadcast_to(np.asarray(spec.constant, dtype=np.float64), x.shape).copy()
    raise ValueError(f"unknown deception generator {spec.generator!r}")


@dataclass(frozen=True)
class ChannelOutput:
    alpha: BoolArray  # deception attempted
    beta: BoolArray  # packet dropped
    x_a: Array  # injected value (meaningful where alpha)
    delivered: BoolArray  # not beta
    measured: Array  # what the controller receives where delivered


def channel(spec: AttackSpec, x: Array, uniform: Array, direction: Array, radius: Array) -> ChannelOutput:
    """One step of the attacked channel, eq. (input) of the paper before the controller's hold."""
    alpha, beta = flags(spec, uniform)
    x_a = deception_value(spec, x, direction, radius)
    measured = np.where(np.asarray(alpha)[..., None], x_a, x)
    return ChannelOutput(alpha=alpha, beta=beta, x_a=x_a, delivered=~beta, measured=measured)
