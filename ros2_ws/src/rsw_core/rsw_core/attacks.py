"""Attacks on the sensor-to-controller channel: the paper's Bernoulli ones and models beyond it.

Every random draw of a run is made up front from the run's attack stream (see rng), so the
attacker node and the vectorized simulator consume identical numbers. What depends on the run
(the state, the switching signal, what the attacker has recorded) enters through `Attacker.step`,
which both call once per step with arrays of any batch shape: the node with shape (), the
simulator with (R,). A DoS model and a deception model are two small classes behind the
`DosProcess` and `DeceptionProcess` protocols, picked by name from the scenario.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from rsw_core.linalg import Array, matvec, sqnorm
from rsw_core.rng import Stream, stream
from rsw_core.scenario import AttackSpec, Scenario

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
    norm = np.sqrt(sqnorm(v))
    safe = np.where(norm > 0.0, norm, 1.0)
    out = v / safe[..., None]
    # A zero normal draw has probability zero; map it to the first axis rather than NaN.
    e1 = np.zeros_like(v)
    e1[..., 0] = 1.0
    return np.where((norm > 0.0)[..., None], out, e1)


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
    idx = np.asarray(sigma) - 1
    c = matvec(C[idx], x)
    grad0 = matvec(Gt_P[idx], c)
    start = np.where((sqnorm(grad0) > 0.0)[..., None], grad0, direction)
    v = _unit(start) * bound
    for _ in range(ADAPTIVE_ITERATIONS):
        g = matvec(Gt_P[idx], c + matvec(G[idx], v))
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


@dataclass(frozen=True)
class ChannelOutput:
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


# ---------------------------------------------------------------- pluggable processes


class DosProcess(Protocol):
    """Decides beta(k) from step k's uniforms and the mode sigma(k) the packet carries."""

    def step(self, k: int, sigma: np.ndarray, uniform: Array) -> BoolArray: ...


class DeceptionProcess(Protocol):
    """Decides alpha(k) and x_a(k); may read (and remember) the true state x(k)."""

    def step(self, k: int, x: Array, sigma: np.ndarray, uniform: Array, direction: Array,
             radius: Array) -> tuple[BoolArray, Array]: ...


class BernoulliDos:
    """The paper's DoS: beta(k) i.i.d. with P = beta_bar (dependent: disjoint from alpha's draw)."""

    def __init__(self, sc: Scenario, batch: tuple[int, ...]) -> None:
        self.spec = sc.attack

    def step(self, k: int, sigma: np.ndarray, uniform: Array) -> BoolArray:
        return beta_flag(self.spec, uniform)


def gilbert_elliott_probs(beta_bar: float, burst: float) -> tuple[float, float]:
    """(P(drop | last kept), P(drop | last dropped)) of the chain with mean rate beta_bar, mean burst `burst`.

    Bursts end with probability 1/burst, so their length is geometric with mean `burst`; the entry
    probability then follows from the stationary drop rate pi_bad = p / (p + 1/burst) = beta_bar.
    burst = 1/(1 - beta_bar) gives both probabilities beta_bar: the Bernoulli channel itself.
    """
    stay = 1.0 - 1.0 / burst
    enter = beta_bar / (burst * (1.0 - beta_bar))
    return enter, stay


class GilbertElliottDos:
    """Bursty DoS: a two-state Markov channel, dropping every packet in its bad state, started stationary."""

    def __init__(self, sc: Scenario, batch: tuple[int, ...]) -> None:
        assert sc.attack.dos.burst is not None
        self.beta_bar = sc.attack.beta_bar
        self.enter, self.stay = gilbert_elliott_probs(sc.attack.beta_bar, sc.attack.dos.burst)
        self.prev = np.zeros(batch, dtype=bool)

    def step(self, k: int, sigma: np.ndarray, uniform: Array) -> BoolArray:
        u = uniform[..., 1]
        beta = u < self.beta_bar if k == 0 else np.where(self.prev, u < self.stay, u < self.enter)
        self.prev = np.asarray(beta)
        return beta


class BudgetedDos:
    """DoS within frequency and duration bounds, placed where it hurts: right after each mode switch.

    In every `window` consecutive steps at most `max_intervals` intervals start and at most `max_steps`
    steps are attacked; an interval lasts `length` steps unless the step budget ends it first. After a
    switch the controller keeps the old mode's gain for as long as the packets are dropped, the
    asynchronous case the paper's guarantee pays for with rho_u; a budget-bound attacker spends its
    budget exactly there. The counts are kept over a ring of the last `window` steps, so the bounds
    hold for every window, not only aligned ones.
    """

    def __init__(self, sc: Scenario, batch: tuple[int, ...]) -> None:
        d = sc.attack.dos
        assert d.window is not None and d.max_intervals is not None and d.max_steps is not None
        assert d.length is not None
        self.d = d
        self.W = d.window
        self.attacked = np.zeros((*batch, self.W), dtype=bool)
        self.started = np.zeros((*batch, self.W), dtype=bool)
        self.n_attacked = np.zeros(batch, dtype=np.int64)
        self.n_started = np.zeros(batch, dtype=np.int64)
        self.remaining = np.zeros(batch, dtype=np.int64)
        self.prev_sigma: np.ndarray | None = None

    def step(self, k: int, sigma: np.ndarray, uniform: Array) -> BoolArray:
        d, slot = self.d, k % self.W
        sigma = np.asarray(sigma)
        # Counts over steps k-W+1 .. k-1: drop what step k-W left in this slot.
        n_att = self.n_attacked - self.attacked[..., slot]
        n_start = self.n_started - self.started[..., slot]
        if d.placement == "after_switch":
            trigger = (sigma != self.prev_sigma) if self.prev_sigma is not None else np.zeros(sigma.shape, dtype=bool)
        else:
            assert d.start_prob is not None
            trigger = uniform[..., 1] < d.start_prob
        start = (self.remaining == 0) & trigger & (n_start < d.max_intervals)
        remaining = np.where(start, d.length, self.remaining)
        beta = (remaining > 0) & (n_att < d.max_steps)
        started = start & beta
        self.remaining = np.where(beta, remaining - 1, 0)
        self.attacked[..., slot] = beta
        self.started[..., slot] = started
        self.n_attacked = n_att + beta
        self.n_started = n_start + started
        self.prev_sigma = sigma.copy()
        return beta


class BernoulliDeception:
    """The paper's deception: alpha(k) i.i.d. with P = alpha_bar, x_a from the scenario's generator."""

    def __init__(self, sc: Scenario, batch: tuple[int, ...]) -> None:
        self.sc = sc
        self.mats = adaptive_matrices(sc) if sc.attack.generator == "adaptive" else None

    def step(self, k: int, x: Array, sigma: np.ndarray, uniform: Array, direction: Array,
             radius: Array) -> tuple[BoolArray, Array]:
        spec = self.sc.attack
        alpha = alpha_flag(spec, uniform)
        if self.mats is not None:
            return alpha, adaptive_value(self.sc, self.mats, x, sigma, direction)
        return alpha, deception_value(spec, x, direction, radius)


class ReplayDeception:
    """Replay: record the true states of a window, later send them again, cyclically, in place of x(k).

    Every replayed value was once a true state, so it looks plausible, and it is not bounded by the
    deception bound; the paper's analysis does not cover it. No randomness: the draws are ignored.
    """

    def __init__(self, sc: Scenario, batch: tuple[int, ...]) -> None:
        d = sc.attack.deception
        assert d.record_from is not None and d.window is not None and d.start is not None
        self.d = d
        self.end = np.inf if d.duration is None else d.start + d.duration
        self.buffer = np.zeros((*batch, d.window, sc.n_x))

    def step(self, k: int, x: Array, sigma: np.ndarray, uniform: Array, direction: Array,
             radius: Array) -> tuple[BoolArray, Array]:
        d = self.d
        assert d.record_from is not None and d.window is not None and d.start is not None
        if d.record_from <= k < d.record_from + d.window:
            self.buffer[..., k - d.record_from, :] = x
        active = d.start <= k < self.end
        x_a = self.buffer[..., (k - d.start) % d.window, :].copy() if active else np.zeros_like(x)
        return np.full(np.shape(x)[:-1], active, dtype=bool), x_a


DOS_PROCESSES: dict[str, Callable[[Scenario, tuple[int, ...]], DosProcess]] = {
    "bernoulli": BernoulliDos, "gilbert_elliott": GilbertElliottDos, "budgeted": BudgetedDos}
DECEPTION_PROCESSES: dict[str, Callable[[Scenario, tuple[int, ...]], DeceptionProcess]] = {
    "bernoulli": BernoulliDeception, "replay": ReplayDeception}


class Attacker:
    """The attacked channel of one run (batch shape ()) or of R runs ((R,)), step by step."""

    def __init__(self, sc: Scenario, draws: AttackDraws) -> None:
        batch = tuple(draws.uniform.shape[:-2])
        self.draws = draws
        self.dos = DOS_PROCESSES[sc.attack.dos.model](sc, batch)
        self.deception = DECEPTION_PROCESSES[sc.attack.deception.model](sc, batch)

    def step(self, k: int, x: Array, sigma: np.ndarray) -> ChannelOutput:
        uniform, direction, radius = self.draws.at(k)
        beta = np.asarray(self.dos.step(k, sigma, uniform))
        alpha, x_a = self.deception.step(k, x, sigma, uniform, direction, radius)
        alpha = np.asarray(alpha)
        measured = np.where(alpha[..., None], x_a, x)
        return ChannelOutput(alpha=alpha, beta=beta, x_a=x_a, delivered=~beta, measured=measured)
