"""Online attack monitor: estimates the DoS and deception rates from what the controller sees.

The plant x(k+1) = A_s x(k) + B_s u(k) is noise-free, so once the controller has a verified
state and the packets keep arriving, the model predicts the next state exactly: a delivered
packet that disagrees with the prediction is false data, one that agrees is genuine. A lost
packet breaks the chain (the mode of that slot is unknown); the next packet is taken on trust
and verified by its successor. Only steps with a verified prediction count as tests, so the
deception estimate is exact per test and unbiased (whether a step is tested does not depend on
its own attack). This needs every A_s invertible: a false anchor in a null space would go unseen.

Vectorized over leading batch axes with linalg's fixed-order sums and elementwise ufuncs, so
the monitor node (batch ()) and `run` on R trajectories give bit-identical numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from rsw_core.linalg import Array, matvec, sqnorm

IntArray = np.ndarray

VERDICT_LOST, VERDICT_UNTESTED, VERDICT_CONSISTENT, VERDICT_FLAGGED = 0, 1, 2, 3
ALARM_DOS, ALARM_DECEPTION, ALARM_BOUND = 1, 2, 4
ALARM_KINDS = (ALARM_DOS, ALARM_DECEPTION, ALARM_BOUND)
ALARM_NAMES = {ALARM_DOS: "dos_rate", ALARM_DECEPTION: "deception_rate", ALARM_BOUND: "deception_bound"}


@dataclass(frozen=True)
class MonitorSpec:
    design_alpha: float  # deception rate among delivered packets the controller was designed for
    design_beta: float  # DoS rate the controller was designed for
    bound: float  # deception bound on ||x_a||
    window: int = 100  # sliding window (slots) for the windowed estimates
    z: float = 1.96  # z of the reported (95 %) Wilson intervals
    alarm_z: float = 4.0  # z of the alarm test (checked every step, so much stricter)
    min_samples: int = 30  # no alarm from fewer samples than this (cumulative or window)
    tol: float = 1e-9  # residual test: consistent iff ||y - pred|| <= tol * (1 + ||pred||)


@dataclass(frozen=True)
class MonitorState:
    pred: Array  # (..., n_x) one-step prediction of the current state
    have: np.ndarray  # bool: pred exists (the previous packet arrived)
    verified: np.ndarray  # bool: the chain behind pred is verified
    slots: IntArray  # int64 counters
    lost: IntArray
    tested: IntArray
    flagged: IntArray
    beyond: IntArray
    ring_lost: np.ndarray  # (..., window) bool, slot k at k % window
    ring_tested: np.ndarray
    ring_flagged: np.ndarray
    alarm: IntArray  # the alarm bits after the previous slot (hysteresis)


@dataclass(frozen=True)
class MonitorStatus:
    verdict: IntArray
    residual: Array
    slots: IntArray
    lost: IntArray
    dos_rate: Array
    dos_low: Array
    dos_high: Array
    dos_window_rate: Array
    dos_window_low: Array
    dos_window_high: Array
    tested: IntArray
    flagged: IntArray
    deception_rate: Array
    deception_low: Array
    deception_high: Array
    deception_window_rate: Array
    deception_window_low: Array
    deception_window_high: Array
    beyond_bound: IntArray
    alarm: IntArray  # bit set of ALARM_*
    window_slots: IntArray  # the windowed estimates' sample counts
    window_tested: IntArray

    def alarm_evidence(self, spec: MonitorSpec, kind: int) -> tuple[Array, Array, Array, float]:
        return alarm_details(spec, self, kind)


def wilson(successes: np.ndarray, n: np.ndarray, z: float | Array) -> tuple[Array, Array]:
    """Wilson score interval of successes/n; it stays inside [0, 1] and is sane for p = 0 or 1."""
    n = np.asarray(n, np.float64)
    s, nn = np.where(n > 0, np.asarray(successes, np.float64), 0.0), np.maximum(n, 1.0)
    p, z2 = s / nn, z * z
    denom = 1.0 + z2 / nn
    center = (p + z2 / (2.0 * nn)) / denom
    half = z * np.sqrt(p * (1.0 - p) / nn + z2 / (4.0 * nn * nn)) / denom
    low = np.where(s <= 0.0, 0.0, center - half)
    high = np.where(s >= n, 1.0, center + half)
    return np.where(n > 0, low, np.nan), np.where(n > 0, high, np.nan)


def _rate(s: np.ndarray, n: np.ndarray) -> Array:
    return np.where(n > 0, s / np.maximum(n, 1), np.nan)


def _over(spec: MonitorSpec, s: np.ndarray, n: np.ndarray, design: float) -> np.ndarray:
    """The alarm test: enough samples and even the alarm_z lower bound exceeds the design rate."""
    return (n >= spec.min_samples) & (wilson(s, n, spec.alarm_z)[0] > design)


def initial(spec: MonitorSpec, n_x: int, batch_shape: tuple[int, ...] = ()) -> MonitorState:
    ring = np.zeros((*batch_shape, spec.window), bool)
    zero = np.zeros(batch_shape, np.int64)
    no = np.zeros(batch_shape, bool)
    return MonitorState(pred=np.zeros((*batch_shape, n_x)), have=no, verified=no, slots=zero, lost=zero,
                        tested=zero, flagged=zero, beyond=zero, ring_lost=ring, ring_tested=ring, ring_flagged=ring,
                        alarm=zero)


def _put(ring: np.ndarray, slot: int, value: np.ndarray) -> np.ndarray:
    out = ring.copy()
    out[..., slot] = value
    return out


def step(spec: MonitorSpec, st: MonitorState, A: Array, B: Array, delivered: np.ndarray, y: Array,
         mode: IntArray, u: Array) -> tuple[MonitorState, MonitorStatus]:
    """Judge step k's packet against the prediction, update the counts and predict step k+1."""
    d = np.asarray(delivered, bool)
    y = np.where(d[..., None], np.asarray(y, np.float64), 0.0)  # lost slots may carry anything
    s = np.where(d, np.asarray(mode, np.int64), 1) - 1
    r = np.sqrt(sqnorm(y - st.pred))
    ok = r <= spec.tol * (1.0 + np.sqrt(sqnorm(st.pred)))
    testable = d & st.have
    test = testable & st.verified
    flag = test & ~ok
    beyond = flag & (np.sqrt(sqnorm(y)) > spec.bound * (1.0 + 1e-12))
    verdict = np.where(~d, VERDICT_LOST, np.where(flag, VERDICT_FLAGGED, np.where(
        test, VERDICT_CONSISTENT, VERDICT_UNTESTED))).astype(np.int64)
    # A flagged packet is ignored: the verified prediction is the true state and stays the anchor.
    anchor = np.where(flag[..., None], st.pred, y)
    pred = matvec(A[s], anchor) + matvec(B[s], np.asarray(u, np.float64))
    # Every run of a batch has seen the same number of slots, so one ring position serves all.
    idx = int(np.ravel(st.slots)[0]) % spec.window if np.size(st.slots) else 0
    new = MonitorState(pred=np.where(d[..., None], pred, st.pred), have=d, verified=testable & (st.verified | ok),
                       slots=st.slots + 1, lost=st.lost + ~d, tested=st.tested + test, flagged=st.flagged + flag,
                       beyond=st.beyond + beyond, ring_lost=_put(st.ring_lost, idx, ~d),
                       ring_tested=_put(st.ring_tested, idx, test), ring_flagged=_put(st.ring_flagged, idx, flag),
                       alarm=st.alarm)
    status = _status(spec, new, verdict, np.where(testable, r, np.nan))
    return replace(new, alarm=status.alarm), status


def _status(spec: MonitorSpec, st: MonitorState, verdict: IntArray, residual: Array) -> MonitorStatus:
    n_w = np.minimum(st.slots, spec.window)
    lost_w, tested_w, flagged_w = (st.ring_lost.sum(-1), st.ring_tested.sum(-1), st.ring_flagged.sum(-1))
    # One elementwise pass for all eight intervals (four estimates at z, four at alarm_z): the same
    # floats as eight separate calls, at an eighth of the per-call overhead in the node's scalar case.
    succ = np.stack([st.lost, lost_w, st.flagged, flagged_w])
    size = np.stack([st.slots, n_w, st.tested, tested_w])
    zs = np.array([spec.z] * 4 + [spec.alarm_z] * 4).reshape((8,) + (1,) * np.ndim(st.slots))
    low, high = wilson(np.concatenate([succ, succ]), np.concatenate([size, size]), zs)
    rate = _rate(succ, size)
    design = np.array([spec.design_beta, spec.design_beta, spec.design_alpha, spec.design_alpha])
    design = design.reshape((4,) + (1,) * np.ndim(st.slots))
    over = (size >= spec.min_samples) & (low[4:] > design)
    # Hysteresis: raised on strong evidence (the alarm_z lower bound above the design rate),
    # cleared only when neither the cumulative nor the window estimate is above it any more.
    above = rate > design  # NaN (no samples) is not above
    raised = np.where(over[0] | over[1], ALARM_DOS, 0) | np.where(over[2] | over[3], ALARM_DECEPTION, 0)
    held = (np.where(above[0] | above[1], ALARM_DOS, 0) | np.where(above[2] | above[3], ALARM_DECEPTION, 0)) & st.alarm
    alarm = raised | held | np.where(st.beyond >= 1, ALARM_BOUND, 0)
    values = (verdict, residual, st.slots, st.lost, rate[0], low[0], high[0], rate[1], low[1], high[1],
              st.tested, st.flagged, rate[2], low[2], high[2], rate[3], low[3], high[3], st.beyond,
              alarm.astype(np.int64), n_w, tested_w)
    return MonitorStatus(*(np.asarray(v) for v in values))


def alarm_details(spec: MonitorSpec, status: MonitorStatus, kind: int) -> tuple[Array, Array, Array, float]:
    """(estimate, low, high at alarm_z, design) behind an alarm: the cumulative test if it fired, else the window."""
    if kind == ALARM_BOUND:
        nan = np.full(np.shape(status.beyond_bound), np.nan)
        return status.beyond_bound.astype(np.float64), nan, nan.copy(), spec.bound
    if kind == ALARM_DOS:
        s, n, design = status.lost, status.slots, spec.design_beta
        rate, rate_w, n_w = status.dos_rate, status.dos_window_rate, status.window_slots
    elif kind == ALARM_DECEPTION:
        s, n, design = status.flagged, status.tested, spec.design_alpha
        rate, rate_w, n_w = status.deception_rate, status.deception_window_rate, status.window_tested
    else:
        raise ValueError(f"unknown alarm kind {kind}")
    s_w = np.where(n_w > 0, np.rint(np.nan_to_num(rate_w) * n_w), 0.0)
    cum = _over(spec, s, n, design)
    low, high = wilson(np.where(cum, s, s_w), np.where(cum, n, n_w), spec.alarm_z)
    return np.where(cum, rate, rate_w), low, high, design


def alarm_edges(prev: int, now: int) -> list[tuple[int, bool]]:
    """(kind, raised) for every alarm bit that changed between two scalar bit sets."""
    return [(kind, bool(now & kind)) for kind in ALARM_KINDS if (prev ^ now) & kind]


def run(spec: MonitorSpec, A: Array, B: Array, delivered: np.ndarray, y: Array, mode: IntArray,
        u: Array) -> dict[str, np.ndarray]:
    """The monitor over whole trajectories (R, N, ...): `step` on the batch, each status field stacked to (R, N)."""
    R, N = np.shape(delivered)
    st = initial(spec, np.shape(y)[-1], (R,))
    out: list[MonitorStatus] = []
    for k in range(N):
        st, status = step(spec, st, A, B, delivered[:, k], y[:, k], mode[:, k], u[:, k])
        out.append(status)
    return {f.name: np.stack([getattr(o, f.name) for o in out], axis=1) for f in fields(MonitorStatus)}
