"""Residual detectors for the noisy loop: static chi-square, windowed chi-square and CUSUM.

The residual is that of the one-step predictor, as in rsw_core.monitor: with two consecutive packets
delivered, r(k) = y(k) - A_q y(k-1) - B_q u(k-1) (q the mode packet k-1 carried, y what the controller
received). We use it rather than a steady-state Kalman filter because the controller holds no
estimate of its own (eq. (3) feeds the packet back as it is), the modes switch and DoS gaps break
any filter's steady state. For a genuine pair it is state- and control-free,

    r(k) = w(k-1) + v(k) - A_q v(k-1),  Sigma(q, p) = W_q + V_p + A_q V_q A_q^T  (p = sigma(k)),

so z(k) = r^T Sigma^-1 r is exactly chi-square with n_x degrees of freedom at every tested step
(the static test's threshold is a chi-square quantile), but consecutive z are correlated (both
contain v(k)). The windowed test's threshold (a per-step false-alarm rate) and CUSUM's (a mean time
to false alarm, ARL0) are therefore calibrated by simulation: attack-free runs of the scenario
itself on their own seeded stream (rng.Stream.CALIBRATION), then bisection (see `calibrate`).

Each detector is one small object: `step(state, z, tested)` advances its statistic, `budget(state)`
says how large the next z may be without an alarm (what a stealthy attacker spends), all on arrays of
any batch shape with elementwise operations only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from rsw_core.fields import ScenarioError
from rsw_core.linalg import Array, matvec, modal, sqnorm

if TYPE_CHECKING:
    from rsw_core.scenario import Scenario  # scenario imports this module

DETECTORS = ("chi2", "window_chi2", "cusum")
DEFAULT_WINDOW = 10


def cusum_bias(n_x: int) -> float:
    """CUSUM's default drift b: the mean of z plus one standard deviation, n + sqrt(2 n)."""
    return n_x + math.sqrt(2.0 * n_x)


# ---------------------------------------------------------------- the residual


class ResidualModel:
    """Sigma(q, p) of the genuine residual and its whitening factors, for every mode pair (1-based)."""

    def __init__(self, A: Array, B: Array, process: Array | None, measurement: Array | None) -> None:
        m, n = A.shape[0], A.shape[1]
        W = np.zeros((m, n, n)) if process is None else process
        V = np.zeros((m, n, n)) if measurement is None else measurement
        self.A, self.B, self.n = A, B, n
        self.cov = np.empty((m, m, n, n))  # [q-1, p-1]
        self.white = np.empty((m, m, n, n))  # Sigma^-1/2
        self.root = np.empty((m, m, n, n))  # Sigma^1/2
        for q in range(m):
            for p in range(m):
                c = W[q] + V[p] + A[q] @ V[q] @ A[q].T
                c = (c + c.T) / 2
                lam, vec = np.linalg.eigh(c)
                if lam.min() <= 1e-300 or lam.min() <= 1e-12 * lam.max():
                    raise ScenarioError("noise", "the residual covariance W_q + V_p + A_q V_q A_q^T is singular "
                                                 f"for modes ({q + 1}, {p + 1}); the detectors need noise that "
                                                 "reaches every state (noise.process and/or noise.measurement "
                                                 "positive definite)")
                self.cov[q, p] = c
                self.white[q, p] = (vec / np.sqrt(lam)) @ vec.T
                self.root[q, p] = (vec * np.sqrt(lam)) @ vec.T

    @classmethod
    def of(cls, sc: Scenario) -> ResidualModel:
        """The model of a Scenario (needs noise)."""
        return cls(sc.A, sc.B, sc.noise.process, sc.noise.measurement)

    def predict(self, y_prev: Array, u_prev: Array, q: np.ndarray) -> Array:
        """A_q y(k-1) + B_q u(k-1), (batch, n_x), from y_prev (batch, n_x), u_prev (batch, n_u), 1-based q."""
        return matvec(modal(self.A, q), y_prev) + matvec(modal(self.B, q), u_prev)

    def distance(self, r: Array, q: np.ndarray, p: np.ndarray) -> Array:
        """z = r^T Sigma(q, p)^-1 r = ||Sigma^-1/2 r||^2, shape batch, for r (batch, n_x) and 1-based modes."""
        return np.asarray(sqnorm(matvec(self.white[np.asarray(q) - 1, np.asarray(p) - 1], r)))


@dataclass
class ResidualState:
    """What the residual needs from the previous slot, per run of the batch."""

    y_prev: Array  # (batch, n_x) the last delivered packet's value
    u_prev: Array  # (batch, n_u) the control applied after it
    q_prev: np.ndarray  # (batch) its mode
    have: np.ndarray  # (batch) bool: the previous slot delivered a packet


def residual_initial(batch: tuple[int, ...], n_x: int, n_u: int) -> ResidualState:
    """No packet yet: zeros of shapes (*batch, n_x) and (*batch, n_u), mode 1, nothing to test."""
    return ResidualState(np.zeros((*batch, n_x)), np.zeros((*batch, n_u)), np.ones(batch, dtype=np.int64),
                         np.zeros(batch, dtype=bool))


def residual_step(model: ResidualModel, st: ResidualState, delivered: np.ndarray, y: Array,
                  mode: np.ndarray) -> tuple[Array, np.ndarray, Array]:
    """(z(k), tested(k), r(k)) of shapes batch, batch, (batch, n_x) for slot k's packet.

    Call `residual_control` with u(k) afterwards.
    """
    delivered = np.asarray(delivered, dtype=bool)
    tested = st.have & delivered
    q = np.where(tested, st.q_prev, 1)
    p = np.where(delivered, np.asarray(mode), 1)
    r = y - model.predict(st.y_prev, st.u_prev, q)
    z = np.where(tested, model.distance(r, q, p), 0.0)
    st.y_prev = np.where(delivered[..., None], y, st.y_prev)
    st.q_prev = np.where(delivered, np.asarray(mode), st.q_prev)
    st.have = delivered
    return z, tested, r


def residual_control(st: ResidualState, u: Array) -> None:
    """Record u(k) (batch, n_u), the control applied after slot k's packet."""
    st.u_prev = np.asarray(u, dtype=np.float64)


# ---------------------------------------------------------------- the detectors


class Detector(Protocol):
    """One test on the normalized residual z(k); threshold in the statistic's own units.

    The state is each detector's own (None, WindowState, an array of batch shape), hence Any here.
    """

    @property
    def name(self) -> str:
        """The DETECTORS name (scenario detector.kind, ``rsw detect`` choice)."""
        ...

    @property
    def threshold(self) -> float:
        """The alarm threshold, in the statistic's units."""
        ...

    def initial(self, batch: tuple[int, ...]) -> Any:
        """The statistic's state before any test, for batch shape ``batch``."""
        ...

    def step(self, state: Any, z: Array, tested: np.ndarray) -> tuple[Any, Array, np.ndarray, np.ndarray]:
        """(state, statistic, defined, alarm): alarm where defined and statistic > threshold."""
        ...

    def budget(self, state: Any) -> Array:
        """The largest next z that raises no alarm (inf while the statistic is not yet defined)."""
        ...


@dataclass(frozen=True)
class Chi2:
    """Static chi-square: alarm when z(k) > threshold."""

    threshold: float
    name: str = "chi2"

    def initial(self, batch: tuple[int, ...]) -> None:
        """No state: the static test looks at z(k) alone."""
        return None

    def step(self, state: None, z: Array, tested: np.ndarray) -> tuple[None, Array, np.ndarray, np.ndarray]:
        """The statistic is z itself, defined wherever the step was tested."""
        return None, z, tested, tested & (z > self.threshold)

    def budget(self, state: None) -> Array:
        """The threshold: any z up to it passes."""
        return np.asarray(self.threshold)


@dataclass
class WindowState:
    """The windowed test's ring of tested z's and how many it holds."""

    ring: Array  # (window, batch) the last tested z's, oldest first
    count: np.ndarray  # (batch) tests so far (capped at window)


@dataclass(frozen=True)
class WindowChi2:
    """Windowed chi-square: alarm when the sum of the last `window` tested z's exceeds the threshold."""

    threshold: float
    window: int = DEFAULT_WINDOW
    name: str = "window_chi2"

    def initial(self, batch: tuple[int, ...]) -> WindowState:
        """An empty ring (window, *batch) and no tests."""
        return WindowState(np.zeros((self.window, *batch)), np.zeros(batch, dtype=np.int64))

    def step(self, state: WindowState, z: Array, tested: np.ndarray) -> tuple[WindowState, Array, np.ndarray,
                                                                              np.ndarray]:
        """Push z where tested; defined once the ring is full (sum of the last `window` tested z)."""
        shifted = np.concatenate([state.ring[1:], np.asarray(z)[None]], axis=0)
        state.ring = np.where(tested, shifted, state.ring)
        state.count = np.where(tested, np.minimum(state.count + 1, self.window), state.count)
        total = state.ring[0]
        for i in range(1, self.window):  # fixed order: any batch shape gives the same sum
            total = total + state.ring[i]
        defined = tested & (state.count >= self.window)
        return state, total, defined, defined & (total > self.threshold)

    def budget(self, state: WindowState) -> Array:
        """Threshold minus the window's newest window-1 z's (inf until the ring fills)."""
        rest = state.ring[1]
        for i in range(2, self.window):
            rest = rest + state.ring[i]
        if self.window == 1:
            rest = np.zeros_like(state.ring[0])
        full = state.count + 1 >= self.window
        return np.where(full, self.threshold - rest, np.inf)


@dataclass(frozen=True)
class Cusum:
    """CUSUM on z: S(k) = max(0, S(k-1) + z(k) - bias); alarm when S > threshold, then S restarts at 0."""

    threshold: float
    bias: float
    name: str = "cusum"

    def initial(self, batch: tuple[int, ...]) -> Array:
        """S = 0, shape batch."""
        return np.zeros(batch)

    def step(self, state: Array, z: Array, tested: np.ndarray) -> tuple[Array, Array, np.ndarray, np.ndarray]:
        """S(k) = max(0, S + z - bias) where tested; the returned state restarts at 0 after an alarm."""
        s = np.where(tested, np.maximum(0.0, state + z - self.bias), state)
        alarm = tested & (s > self.threshold)
        return np.where(alarm, 0.0, s), s, tested, alarm

    def budget(self, state: Array) -> Array:
        """threshold + bias - S: the largest z that keeps S at or below the threshold."""
        return np.asarray(self.threshold + self.bias - state)


def make(name: str, threshold: float, n_x: int, window: int = DEFAULT_WINDOW, bias: float | None = None) -> Detector:
    """The detector named ``name`` (DETECTORS); cusum's bias defaults to cusum_bias(n_x)."""
    if name == "chi2":
        return Chi2(threshold)
    if name == "window_chi2":
        return WindowChi2(threshold, window)
    if name == "cusum":
        return Cusum(threshold, cusum_bias(n_x) if bias is None else bias)
    raise ValueError(f"unknown detector {name!r}; known: {', '.join(DETECTORS)}")


# ---------------------------------------------------------------- running a detector over trajectories


@dataclass(frozen=True)
class Trace:
    """A detector over R runs x N slots: the normalized residual, the statistic and the alarms."""

    z: Array  # (R, N)
    tested: np.ndarray  # (R, N)
    statistic: Array  # (R, N)
    defined: np.ndarray  # (R, N)
    alarm: np.ndarray  # (R, N)


def residuals(model: ResidualModel, delivered: np.ndarray, received: Array, mode: np.ndarray,
              u: Array) -> tuple[Array, np.ndarray]:
    """z (R, N) and tested (R, N) of recorded slots (delivered, received value, packet mode, u(k))."""
    R, N = delivered.shape
    st = residual_initial((R,), received.shape[-1], u.shape[-1])
    z, tested = np.zeros((N, R)), np.zeros((N, R), dtype=bool)
    for k in range(N):
        z[k], tested[k], _ = residual_step(model, st, delivered[:, k], received[:, k], mode[:, k])
        residual_control(st, u[:, k])
    return np.ascontiguousarray(z.T), np.ascontiguousarray(tested.T)


def run(det: Detector, z: Array, tested: np.ndarray) -> Trace:
    """The detector over (R, N) z and tested, slot by slot: the Trace of its statistic and alarms."""
    R, N = z.shape
    state = det.initial((R,))
    stat, defined, alarm = np.zeros((N, R)), np.zeros((N, R), dtype=bool), np.zeros((N, R), dtype=bool)
    for k in range(N):
        state, stat[k], defined[k], alarm[k] = det.step(state, z[:, k], tested[:, k])
    return Trace(z=z, tested=tested, statistic=np.ascontiguousarray(stat.T), defined=np.ascontiguousarray(defined.T),
                 alarm=np.ascontiguousarray(alarm.T))


def false_alarm_rate(tr: Trace) -> float:
    """Alarms per step where the statistic is defined (attack-free runs)."""
    n = int(tr.defined.sum())
    return float(tr.alarm.sum()) / n if n else math.nan


# ---------------------------------------------------------------- thresholds


def chi2_threshold(fa_rate: float, n_x: int) -> float:
    """The static test's threshold: P(chi2_n > tau) = fa_rate, exactly (z is chi-square at every test)."""
    from scipy.stats import chi2

    return float(chi2.isf(fa_rate, n_x))


def calibrate(name: str, z: Array, tested: np.ndarray, n_x: int, fa_rate: float | None = None,
              arl0: float | None = None, window: int = DEFAULT_WINDOW, bias: float | None = None) -> float:
    """A threshold for a target per-step false-alarm rate (chi2, window_chi2) or ARL0 (cusum).

    z, tested: normalized residuals of attack-free calibration runs. chi2 takes the exact quantile.
    window_chi2 takes the empirical (1 - fa_rate) quantile of its statistic. CUSUM bisects the threshold
    h (the alarm count is monotone in h) until the calibration runs' mean time between false alarms
    (tested steps per alarm, with restart after each alarm) is ARL0; a target rate is read as ARL0 =
    1 / fa_rate. Monte Carlo error: with M alarms in the calibration runs the achieved rate is within
    about 2 / sqrt(M) of the target (relative) for independent alarms, and clustered alarms (overlapping windows,
    CUSUM excursions) count for fewer, so the runs should hold very many times ARL0 steps.
    """
    if name == "chi2":
        rate = fa_rate if fa_rate is not None else 1.0 / float(arl0)  # type: ignore[arg-type]
        return chi2_threshold(rate, n_x)
    if name == "window_chi2":
        rate = fa_rate if fa_rate is not None else 1.0 / float(arl0)  # type: ignore[arg-type]
        tr = run(WindowChi2(math.inf, window), z, tested)
        vals = tr.statistic[tr.defined]
        return float(np.quantile(vals, 1.0 - rate))
    target = arl0 if arl0 is not None else 1.0 / float(fa_rate)  # type: ignore[arg-type]
    b = cusum_bias(n_x) if bias is None else bias
    tests = int(tested.sum())

    def arl(h: float) -> float:
        alarms = int(run(Cusum(h, b), z, tested).alarm.sum())
        return tests / alarms if alarms else math.inf

    lo, hi = 0.0, 1.0
    while arl(hi) < target:
        lo, hi = hi, hi * 2.0
        if hi > 1e6:
            break
    for _ in range(40):
        mid = (lo + hi) / 2
        if arl(mid) < target:
            lo = mid
        else:
            hi = mid
    return hi
