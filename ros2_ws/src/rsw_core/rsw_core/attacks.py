"""Attacks on the sensor-to-controller channel: the paper's Bernoulli ones and models beyond it.

Every random draw of a run is made up front from the run's attack stream (see rng), so the
attacker node and the vectorized simulator consume identical numbers. What depends on the run
(the state, the switching signal, what the attacker has recorded) enters through `Attacker.step`,
which both call once per step with arrays of any batch shape: the node with shape (), the
simulator with (R,). A DoS model and a deception model are plug-ins (rsw_core.attack_models, one
module each) whose processes follow the `DosProcess` and `DeceptionProcess` protocols, picked by name
from the scenario through the registry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

# attack_models' processes call this module's primitives and Attacker calls the registry, both only
# at run time, so the two modules may import each other in either order.
from rsw_core import attack_models
from rsw_core.attack_models.base import DeceptionProcess, DosProcess
from rsw_core.linalg import Array, csqnorm, matvec, modal, sqnorm
from rsw_core.rng import Stream, stream

if TYPE_CHECKING:
    from rsw_core.scenario import AttackSpec, Scenario

BoolArray = np.ndarray


@dataclass(frozen=True)
class AttackDraws:
    """Uniforms deciding the attacks and the raw material of x_a, for steps 0..N-1."""

    uniform: Array  # (..., N, 2)
    direction: Array  # (..., N, n_x) standard normals
    radius: Array  # (..., N) radial fraction U^(1/n_x) of a uniform draw in the unit ball

    def at(self, k: int) -> tuple[Array, Array, Array]:
        """Step k's (uniform (..., 2), direction (..., n_x), radius (...)) for every run."""
        return self.uniform[..., k, :], self.direction[..., k, :], self.radius[..., k]


def _draw_into(g: np.random.Generator, uniform: Array, direction: Array, radius: Array) -> None:
    """Fill one run's (steps, 2), (steps, n_x) and (steps,) draws from its attack stream, in this order."""
    g.random(out=uniform)
    g.standard_normal(out=direction)
    g.random(out=radius)
    # The power is taken here, per run, so the graph and the batch apply it to identical
    # arrays; the per-step code then needs only + - * / sqrt, which are exact everywhere.
    radius **= 1.0 / direction.shape[-1]  # `**` as before (numpy takes sqrt for 0.5)


def draw(seed: int, run_index: int, steps: int, n_x: int) -> AttackDraws:
    """One run's draws (steps, ...) from its own attack stream: the node and the batch draw the same."""
    d = AttackDraws(np.empty((steps, 2)), np.empty((steps, n_x)), np.empty(steps))
    _draw_into(stream(seed, run_index, Stream.ATTACK), d.uniform, d.direction, d.radius)
    return d


def draw_batch(seed: int, runs: int, steps: int, n_x: int, first_run: int = 0) -> AttackDraws:
    """Every run's `draw`, (runs, steps, ...), written in place: no per-run temporaries, no stacking."""
    uniform, direction, radius = np.empty((runs, steps, 2)), np.empty((runs, steps, n_x)), np.empty((runs, steps))
    for r in range(runs):
        _draw_into(stream(seed, first_run + r, Stream.ATTACK), uniform[r], direction[r], radius[r])
    return AttackDraws(uniform, direction, radius)


def alpha_flag(spec: AttackSpec, uniform: Array) -> BoolArray:
    """alpha(k) of the Bernoulli deception."""
    return uniform[..., 0] < spec.alpha_bar


def beta_flag(spec: AttackSpec, uniform: Array) -> BoolArray:
    """beta(k) of the Bernoulli DoS; dependent attacks take the slice of alpha's uniform above alpha_bar."""
    if spec.dependent:
        u0 = uniform[..., 0]
        return (u0 >= spec.alpha_bar) & (u0 < spec.alpha_bar + spec.beta_bar)
    return uniform[..., 1] < spec.beta_bar


def flags(spec: AttackSpec, uniform: Array) -> tuple[BoolArray, BoolArray]:
    """Return (alpha(k), beta(k)). Dependent attacks split one uniform so they never coincide."""
    return alpha_flag(spec, uniform), beta_flag(spec, uniform)


def _unit(v: Array) -> Array:
    """v / ||v||, component by component (1-D operations: see linalg.matvec); e_1 for v = 0."""
    norm = np.sqrt(sqnorm(v))
    pos = norm > 0.0
    safe = np.where(pos, norm, 1.0)
    out = np.empty(np.shape(v))
    # A zero normal draw has probability zero; map it to the first axis rather than NaN.
    for j in range(v.shape[-1]):
        out[..., j] = np.where(pos, v[..., j] / safe, 1.0 if j == 0 else 0.0)
    return out


def _unit_one(v: list[float]) -> list[float]:
    """`_unit` of one vector as Python floats: the same divisions, the same e_1 for v = 0."""
    norm = math.sqrt(csqnorm(v))
    if norm > 0.0:
        return [c / norm for c in v]
    return [1.0] + [0.0] * (len(v) - 1)


ADAPTIVE_ITERATIONS = 50


def adaptive_matrices(sc: Scenario) -> tuple[Array, Array, Array]:
    """(C_p, G_p, G_p^T P_p): the Lyapunov argument after a delivered false x_a is C_p x + G_p x_a.

    With P_p of size n_x, V is on the plant state: x(k+1) = A_p x + B_p K_p x_a, so C = A, G = B K.
    With size 2 n_x it is the paper's V(xtilde), xtilde(k+1) = [x(k+1); xbar(k)] and xbar(k) = x_a,
    so C = [A; 0] and G = [B K; I] (Theorem 1's certificate, as `rsw design --write` stores it).
    """
    assert sc.P is not None
    n = sc.n_x
    BK = np.einsum("pij,pjk->pik", sc.B, sc.K)
    if sc.P.shape[-1] == n:
        C, G = sc.A.copy(), BK
    else:
        zeros = np.zeros_like(sc.A)
        C = np.concatenate([sc.A, zeros], axis=1)
        G = np.concatenate([BK, np.broadcast_to(np.eye(n), sc.A.shape)], axis=1)
    return C, G, np.transpose(G, (0, 2, 1)) @ sc.P


def adaptive_value(sc: Scenario, mats: tuple[Array, Array, Array], x: Array, sigma: np.ndarray,
                   direction: Array) -> Array:
    """x_a on the sphere ||x_a|| = bound that (locally) maximizes the controller's next V, mode sigma.

    The controller uses the false state as if true, so the next Lyapunov argument is C_p x + G_p x_a
    (see adaptive_matrices) and the attacker pushes it up the controller's own Lyapunov function. A
    convex quadratic is maximized on the boundary of the ball; projected gradient ascent from the
    linear term's direction is monotone for convex V and, with a fixed number of elementwise steps,
    bit-identical in every batch shape.
    """
    C, G, Gt_P = mats
    bound = sc.attack.bound
    C_s, G_s, Gt_P_s = modal(C, sigma), modal(G, sigma), modal(Gt_P, sigma)
    c = matvec(C_s, x)
    grad0 = matvec(Gt_P_s, c)
    start = np.where((sqnorm(grad0) > 0.0)[..., None], grad0, direction)
    v = _unit(start) * bound
    for _ in range(ADAPTIVE_ITERATIONS):
        g = matvec(Gt_P_s, c + matvec(G_s, v))
        v = np.where((sqnorm(g) > 0.0)[..., None], _unit(g) * bound, v)
    return v


def deception_value(spec: AttackSpec, x: Array, direction: Array, radius: Array) -> Array:
    """The false data x_a(k) of the state-free generators, always within ||x_a|| <= spec.bound."""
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


def deception_value_one(spec: AttackSpec, x: list[float], direction: list[float], radius: float) -> list[float]:
    """`deception_value` for one run as Python floats (the attacker node): the same products."""
    bound = spec.bound
    if spec.generator == "ball":
        scale = bound * radius
        return [c * scale for c in _unit_one(direction)]
    if spec.generator == "sphere":
        return [c * bound for c in _unit_one(direction)]
    if spec.generator == "worst_case":
        if math.sqrt(csqnorm(x)) > 0.0:
            return [-c * bound for c in _unit_one(x)]
        return [c * bound for c in _unit_one(direction)]
    if spec.generator == "constant":
        assert spec.constant is not None
        return [float(c) for c in spec.constant]
    raise ValueError(f"no one-run form of the deception generator {spec.generator!r}")


@dataclass(frozen=True)
class ChannelOutput:
    """One step of the attacked channel, each field of batch shape (x_a, measured: (..., n_x))."""

    alpha: BoolArray  # deception attempted
    beta: BoolArray  # packet dropped
    x_a: Array  # injected value (meaningful where alpha)
    delivered: BoolArray  # not beta
    measured: Array  # what the controller receives where delivered


def channel(spec: AttackSpec, x: Array, uniform: Array, direction: Array, radius: Array) -> ChannelOutput:
    """One step of the paper's Bernoulli channel (state-free generators), before the controller's hold."""
    alpha, beta = flags(spec, uniform)
    x_a = deception_value(spec, x, direction, radius)
    measured = np.where(np.asarray(alpha)[..., None], x_a, x)
    return ChannelOutput(alpha=alpha, beta=beta, x_a=x_a, delivered=~beta, measured=measured)


# ---------------------------------------------------------------- the attacked channel


class Attacker:
    """The attacked channel of one run (batch shape ()) or of R runs ((R,)), step by step."""

    def __init__(self, sc: Scenario, draws: AttackDraws) -> None:
        batch = tuple(draws.uniform.shape[:-2])
        self.draws = draws
        self.dos: DosProcess = attack_models.DOS_MODELS[sc.attack.dos.model].process(sc, batch)
        self.deception: DeceptionProcess = attack_models.DECEPTION_MODELS[sc.attack.deception.model].process(sc, batch)
        self._one: tuple[list[Any], list[Any], list[Any]] | None = None  # the draws as lists, for step_one
        self._dos_one = getattr(self.dos, "step_one", None)  # the models' optional float paths, looked up once
        self._dec_one = getattr(self.deception, "step_one", None)

    def step(self, k: int, x: Array, sigma: np.ndarray) -> ChannelOutput:
        """Step k of the channel: beta from the DoS process, then alpha and x_a from the deception.

        x: (batch, n_x) true state; sigma: (batch) 1-based mode in the packet.
        """
        uniform, direction, radius = self.draws.at(k)
        beta = np.asarray(self.dos.step(k, sigma, uniform))
        alpha, x_a = self.deception.step(k, x, sigma, uniform, direction, radius)
        alpha = np.asarray(alpha)
        measured = np.where(alpha[..., None], x_a, x)
        return ChannelOutput(alpha=alpha, beta=beta, x_a=x_a, delivered=~beta, measured=measured)

    def step_one(self, k: int, x: list[float], sigma: int) -> ChannelOne:
        """`step` for one run (batch ()) as Python floats: the attacker node's path, the same values.

        A model whose process has `step_one` (the paper's Bernoulli ones) is called with floats; any
        other is called through `step` on arrays and its result converted, so a plug-in needs only
        the array contract.
        """
        if self._one is None:
            d = self.draws
            self._one = (d.uniform.tolist(), d.direction.tolist(), d.radius.tolist())
        uniform, direction, radius = self._one[0][k], self._one[1][k], self._one[2][k]
        dos_one, dec_one = self._dos_one, self._dec_one
        if dos_one is not None:
            beta = bool(dos_one(k, sigma, uniform))
        else:
            beta = bool(self.dos.step(k, np.int64(sigma), self.draws.uniform[..., k, :]))  # type: ignore[arg-type]
        if dec_one is not None:
            alpha, x_a = dec_one(k, x, sigma, uniform, direction, radius)
        else:
            a, xa = self.deception.step(k, np.asarray(x, np.float64), np.int64(sigma),  # type: ignore[arg-type]
                                        *self.draws.at(k))
            alpha, x_a = bool(a), np.asarray(xa, np.float64).tolist()
        return ChannelOne(alpha=bool(alpha), beta=beta, x_a=list(x_a), delivered=not beta,
                          measured=list(x_a) if alpha else list(x))


@dataclass(frozen=True)
class ChannelOne:
    """`ChannelOutput` of one run as Python values (Attacker.step_one)."""

    alpha: bool
    beta: bool
    x_a: list[float]
    delivered: bool
    measured: list[float]
