"""Online attack monitor: estimates the DoS and deception rates from what the controller sees.

The plant x(k+1) = A_s x(k) + B_s u(k) is noise-free, so once the controller has a verified
state and the packets keep arriving, the model predicts the next state exactly: a delivered
packet that disagrees with the prediction is false data, one that agrees is genuine. A lost
packet breaks the chain (the mode of that slot is unknown); the next packet is taken on trust
and verified by its successor. Only steps with a verified prediction count as tests, so the
deception estimate is exact per test and unbiased (whether a step is tested does not depend on
its own attack). This needs every A_s invertible: a false anchor in a null space would go unseen.

Written once over two kinds of operand (see _Ops): Python scalars for one run (batch (), the
controller node, about 10 us a slot) and numpy arrays for a batch ((R,), `run`, the simulator),
with linalg's fixed-order sums and IEEE elementwise operations only, so both give bit-identical
numbers. The window estimates keep running sums of their rings instead of summing the rings.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from rsw_core.linalg import Array, caffine, csqdist, csqnorm

IntArray = np.ndarray

VERDICT_LOST, VERDICT_UNTESTED, VERDICT_CONSISTENT, VERDICT_FLAGGED = 0, 1, 2, 3
ALARM_DOS, ALARM_DECEPTION, ALARM_BOUND = 1, 2, 4
ALARM_KINDS = (ALARM_DOS, ALARM_DECEPTION, ALARM_BOUND)
ALARM_NAMES = {ALARM_DOS: "dos_rate", ALARM_DECEPTION: "deception_rate", ALARM_BOUND: "deception_bound"}


@dataclass(frozen=True)
class MonitorSpec:
    """The monitor's settings: the design rates its alarms test against and the intervals' z."""

    design_alpha: float  # deception rate among delivered packets the controller was designed for
    design_beta: float  # DoS rate the controller was designed for
    bound: float  # deception bound on ||x_a||
    window: int = 100  # sliding window (slots) for the windowed estimates
    z: float = 1.96  # z of the reported (95 %) Wilson intervals
    alarm_z: float = 4.0  # z of the alarm test (checked every step, so much stricter)
    min_samples: int = 30  # no alarm from fewer samples than this (cumulative or window)
    tol: float = 1e-9  # residual test: consistent iff ||y - pred|| <= tol * (1 + ||pred||)


@dataclass(slots=True)
class MonitorState:
    """One run's (batch ()) monitor state as Python scalars, or R runs' ((R,)) as arrays.

    The rings are written in place: `step` consumes the state it is given (nothing keeps old states).
    """

    # n_x components of the one-step prediction of the current state, each a float or of batch shape
    pred: tuple[float | np.ndarray, ...]
    have: np.ndarray | bool  # pred exists (the previous packet arrived)
    verified: np.ndarray | bool  # the chain behind pred is verified
    slots: IntArray | int  # counters
    lost: IntArray | int
    tested: IntArray | int
    flagged: IntArray | int
    beyond: IntArray | int
    ring_lost: np.ndarray | list[bool]  # (window, *batch) bool, slot k at k % window
    ring_tested: np.ndarray | list[bool]
    ring_flagged: np.ndarray | list[bool]
    lost_w: IntArray | int  # the rings' sums, kept up to date step by step (exact integers)
    tested_w: IntArray | int
    flagged_w: IntArray | int
    alarm: IntArray | int  # the alarm bits after the previous slot (hysteresis)
    # One run only: the window estimates by (successes, samples, design); the window bounds both
    # counts, so after a while every slot's window estimates are found here instead of computed.
    memo: dict[tuple[int, int, float], tuple[float, float, float, bool, bool]] | None = None
    # One run only: the cumulative deception estimate with its (flagged, tested), reused while a slot
    # is untested (its counts unchanged: 38 % of example1's slots).
    last_deception: tuple[int, int, tuple[float, float, float, bool, bool]] | None = None


@dataclass(slots=True)
class MonitorStatus:
    """What the monitor publishes for a slot: Python scalars for one run (batch ()), arrays for a batch."""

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
        """See ``alarm_details``: (estimate, low, high, design) behind alarm ``kind``."""
        return alarm_details(spec, self, kind)


class _Ops:
    """The few non-operator functions the monitor's math needs, for one kind of operand.

    The monitor is written once against this interface; `+ - * / <= & | ^` work on both kinds.
    On Python floats every operation is the same IEEE double operation numpy applies elementwise
    (sqrt is correctly rounded in both), so one run as scalars equals its row of a batch bit for bit,
    at a tenth of the cost of numpy on 0-d arrays (the controller node's case).
    """

    def __init__(self, where: Any, sqrt: Any, minimum: Any, maximum: Any, f64: Any) -> None:
        self.where, self.sqrt, self.minimum, self.maximum, self.f64 = where, sqrt, minimum, maximum, f64


def _py_where(cond: Any, a: Any, b: Any) -> Any:
    return a if cond else b


SCALAR = _Ops(_py_where, math.sqrt, min, max, float)
BATCH = _Ops(np.where, np.sqrt, np.minimum, np.maximum, lambda v: np.asarray(v, np.float64))


Prepared = tuple[Any, Any, Any, Any, Any, Any, Any, Any]


def _prepare(ops: _Ops, successes: Any, n: Any) -> Prepared:
    """What every interval of successes/n starts from, as floats: s, n, n > 0, nn = max(n, 1), p = s / nn,
    and the interval's terms without z (p (1 - p) / nn, 2 nn, 4 nn nn), so an estimate's two
    intervals compute them once (the same operations in the same order: the same doubles)."""
    n = ops.f64(n)
    pos = n > 0
    s, nn = ops.where(pos, ops.f64(successes), 0.0), ops.maximum(n, 1.0)
    p = s / nn
    return s, n, pos, nn, p, p * (1.0 - p) / nn, 2.0 * nn, 4.0 * nn * nn


def _wilson(ops: _Ops, prepared: Prepared, z: Any, with_high: bool = True) -> tuple[Any, Any]:
    s, n, pos, nn, p, spread, two_nn, four_nn2 = prepared
    z2 = z * z
    denom = 1.0 + z2 / nn
    center = (p + z2 / two_nn) / denom
    half = z * ops.sqrt(spread + z2 / four_nn2) / denom
    low = ops.where(pos, ops.where(s <= 0.0, 0.0, center - half), math.nan)
    if not with_high:
        return low, None
    return low, ops.where(pos, ops.where(s >= n, 1.0, center + half), math.nan)


def wilson(successes: np.ndarray, n: np.ndarray, z: float | Array) -> tuple[Array, Array]:
    """(low, high) Wilson score interval of successes/n (same shapes); inside [0, 1], sane for p = 0 or 1."""
    low, high = _wilson(BATCH, _prepare(BATCH, successes, n), z)
    return low, high


def _estimate(spec: MonitorSpec, ops: _Ops, successes: Any, n: Any, design: float) -> tuple[Any, ...]:
    """(rate, low, high at z, over: the alarm test, above: rate > design) of one estimate successes/n.

    The alarm test: enough samples and even the alarm_z lower bound exceeds the design rate. The
    rate is s / max(n, 1) of the same doubles the interval uses (NaN without samples, never above).
    """
    prepared = _prepare(ops, successes, n)
    low, high = _wilson(ops, prepared, spec.z)
    alarm_low = _wilson(ops, prepared, spec.alarm_z, with_high=False)[0]
    rate = ops.where(prepared[2], prepared[4], math.nan)
    return rate, low, high, (n >= spec.min_samples) & (alarm_low > design), rate > design


def _over(spec: MonitorSpec, s: np.ndarray, n: np.ndarray, design: float) -> np.ndarray:
    """The alarm test of `_estimate` on arrays."""
    return np.asarray(_estimate(spec, BATCH, s, n, design)[3])


def initial(spec: MonitorSpec, n_x: int, batch_shape: tuple[int, ...] = ()) -> MonitorState:
    """The state before slot 0: Python scalars for batch_shape () (the node), arrays otherwise."""
    if batch_shape == ():
        return MonitorState(pred=(0.0,) * n_x, have=False, verified=False, slots=0, lost=0, tested=0, flagged=0,
                            beyond=0, ring_lost=[False] * spec.window, ring_tested=[False] * spec.window,
                            ring_flagged=[False] * spec.window, lost_w=0, tested_w=0, flagged_w=0, alarm=0,
                            memo={})

    def ring() -> np.ndarray:
        return np.zeros((spec.window, *batch_shape), bool)

    zero = np.zeros(batch_shape, np.int64)
    no = np.zeros(batch_shape, bool)
    return MonitorState(pred=tuple(np.zeros(batch_shape) for _ in range(n_x)), have=no, verified=no, slots=zero,
                        lost=zero, tested=zero, flagged=zero, beyond=zero, ring_lost=ring(), ring_tested=ring(),
                        ring_flagged=ring(), lost_w=zero, tested_w=zero, flagged_w=zero, alarm=zero)


MEMO_LIMIT = 1 << 16  # entries; a window of 100 needs at most 2 x 101 x 101


def _window_estimate(spec: MonitorSpec, ops: _Ops, memo: dict[Any, tuple[Any, ...]] | None, successes: Any, n: Any,
                     design: float) -> tuple[Any, ...]:
    """`_estimate` of a window count, looked up in the one-run memo when there is one (same floats)."""
    if memo is None:
        return _estimate(spec, ops, successes, n, design)
    key = (successes, n, design)
    hit = memo.get(key)
    if hit is None:
        hit = _estimate(spec, ops, successes, n, design)
        if len(memo) < MEMO_LIMIT:
            memo[key] = hit
    return hit


def step(spec: MonitorSpec, st: MonitorState, A: Array | list[list[list[float]]], B: Array | list[list[list[float]]],
         delivered: bool | np.ndarray, y: Sequence[float] | Array, mode: int | np.ndarray,
         u: Sequence[float] | Array) -> tuple[MonitorState, MonitorStatus]:
    """Judge step k's packet against the prediction, update the counts and predict step k+1.

    Batch shape () (the node: scalars, A and B may be given as nested lists) or (R,) (arrays):
    A (m, n_x, n_x), B (m, n_x, n_u), y (*batch, n_x) as received, u (*batch, n_u), mode 1-based.
    """
    d: Any
    y_c: list[Any]
    u_c: list[Any]
    s: Any
    A_s: Any
    B_s: Any
    if not isinstance(delivered, np.ndarray) or delivered.ndim == 0:
        ops = SCALAR
        d = bool(delivered)
        y_c = list(map(float, y)) if d else [0.0] * len(st.pred)  # lost slots may carry anything
        u_c = list(map(float, u))
        s = (int(mode) if d else 1) - 1
        A_s = (A if isinstance(A, list) else A.tolist())[s]
        B_s = (B if isinstance(B, list) else B.tolist())[s]
    else:
        ops = BATCH
        d = np.asarray(delivered, bool)
        yy = np.where(d[..., None], np.asarray(y, np.float64), 0.0)
        y_c = [yy[..., j] for j in range(yy.shape[-1])]
        uu = np.asarray(u, np.float64)
        u_c = [uu[..., j] for j in range(uu.shape[-1])]
        s = np.where(d, np.asarray(mode, np.int64), 1) - 1
        A_all, B_all = np.asarray(A)[s], np.asarray(B)[s]
        A_s = [[A_all[..., i, j] for j in range(A_all.shape[-1])] for i in range(A_all.shape[-2])]
        B_s = [[B_all[..., i, j] for j in range(B_all.shape[-1])] for i in range(B_all.shape[-2])]
    where, sqrt = ops.where, ops.sqrt
    pred0 = st.pred
    r = sqrt(csqdist(y_c, pred0))
    ok = r <= spec.tol * (1.0 + sqrt(csqnorm(pred0)))
    testable = d & st.have
    test = testable & st.verified
    flag = test & (ok ^ True)
    beyond = flag & (sqrt(csqnorm(y_c)) > spec.bound * (1.0 + 1e-12))
    lost = d ^ True
    verdict = where(lost, VERDICT_LOST, where(flag, VERDICT_FLAGGED, where(test, VERDICT_CONSISTENT,
                                                                            VERDICT_UNTESTED)))
    # A flagged packet is ignored: the verified prediction is the true state and stays the anchor.
    anchor = (pred0 if flag else y_c) if ops is SCALAR else [where(flag, p, v) for p, v in zip(pred0, y_c, strict=True)]
    pred = caffine(A_s, anchor, B_s, u_c)
    # Every run of a batch has seen the same number of slots, so one ring position serves all.
    idx = (int(np.ravel(st.slots)[0]) if np.size(st.slots) else 0) if ops is BATCH else st.slots
    idx %= spec.window
    # Window sums: drop what slot k - window left at idx, add slot k (read before the ring is written).
    lost_w = st.lost_w - st.ring_lost[idx] + lost
    tested_w = st.tested_w - st.ring_tested[idx] + test
    flagged_w = st.flagged_w - st.ring_flagged[idx] + flag
    st.ring_lost[idx], st.ring_tested[idx], st.ring_flagged[idx] = lost, test, flag
    slots = st.slots + 1
    n_w = ops.minimum(slots, spec.window)
    lost_n, tested_n, flagged_n, beyond_n = st.lost + lost, st.tested + test, st.flagged + flag, st.beyond + beyond
    # The four estimates: (successes, samples, design rate) cumulative and over the window.
    last = st.last_deception
    if last is not None and last[0] == flagged_n and last[1] == tested_n:
        deception = last[2]
    else:
        deception = _estimate(spec, ops, flagged_n, tested_n, spec.design_alpha)
        if st.memo is not None:
            last = (flagged_n, tested_n, deception)
    est = (_estimate(spec, ops, lost_n, slots, spec.design_beta),
           _window_estimate(spec, ops, st.memo, lost_w, n_w, spec.design_beta),
           deception,
           _window_estimate(spec, ops, st.memo, flagged_w, tested_w, spec.design_alpha))
    rate, low, high, over, above = zip(*est, strict=True)
    # Hysteresis: raised on strong evidence (the alarm_z lower bound above the design rate),
    # cleared only when neither the cumulative nor the window estimate is above it any more.
    raised = where(over[0] | over[1], ALARM_DOS, 0) | where(over[2] | over[3], ALARM_DECEPTION, 0)
    held = (where(above[0] | above[1], ALARM_DOS, 0) | where(above[2] | above[3], ALARM_DECEPTION, 0)) & st.alarm
    alarm = raised | held | where(beyond_n >= 1, ALARM_BOUND, 0)
    # where(d, pred, pred0): on a scalar d one branch, not a call per component (issue 15).
    keep = (tuple(pred) if d else pred0) if ops is SCALAR else tuple(
        where(d, p, q) for p, q in zip(pred, pred0, strict=True))
    new = MonitorState(keep, d, testable & (st.verified | ok), slots, lost_n, tested_n, flagged_n, beyond_n,
                       st.ring_lost, st.ring_tested, st.ring_flagged, lost_w, tested_w, flagged_w, alarm, st.memo,
                       last)
    values: tuple[Any, ...] = (
        verdict, where(testable, r, math.nan), slots, lost_n, rate[0], low[0], high[0], rate[1], low[1], high[1],
        tested_n, flagged_n, rate[2], low[2], high[2], rate[3], low[3], high[3], beyond_n, alarm, n_w, tested_w)
    if ops is BATCH:
        dtypes = _BATCH_DTYPES
        values = tuple(np.asarray(v, dt) for v, dt in zip(values, dtypes, strict=True))
    return new, MonitorStatus(*values)


_BATCH_DTYPES = tuple(np.float64 if f.type in ("Array", "Array | float") else np.int64 for f in fields(MonitorStatus))


def alarm_details(spec: MonitorSpec, status: MonitorStatus, kind: int) -> tuple[Array, Array, Array, float]:
    """(estimate, low, high at alarm_z, design) behind an alarm: the cumulative test if it fired, else the window."""
    if kind == ALARM_BOUND:
        nan = np.full(np.shape(status.beyond_bound), np.nan)
        return np.asarray(status.beyond_bound, np.float64), nan, nan.copy(), spec.bound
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
