"""Plant node: steps x(k+1) = A_sigma x + B_sigma u in lockstep, sigma decided here."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
from std_msgs.msg import String

from rsw_core import plant, supervisor, switching
from rsw_graph import topics
from rsw_graph.base import LoopNode, stamp
from rsw_msgs.msg import ControlInput, PlantState, PlantStep


def validate_control(msg: ControlInput, k: int, n_u: int, n_modes: int) -> str:
    """Why a control message cannot be u(k) for the current step, or '' if it can."""
    if msg.k != k:
        return f"step index {msg.k} out of order (expected {k})"
    if len(msg.u) != n_u:
        return f"u has length {len(msg.u)}, expected n_u = {n_u}"
    if not all(map(math.isfinite, msg.u)):
        return "u is not finite"
    if not 1 <= msg.controller_mode <= n_modes:
        return f"controller_mode {msg.controller_mode} not in 1..{n_modes}"
    return ""


class PlantNode(LoopNode):
    """Publishes x(k) and sigma(k); advances to k+1 only when u(k) has arrived."""

    def __init__(self) -> None:
        super().__init__("rsw_plant")
        sc = self.scenario
        self.sigma = switching.time_schedule(sc.switching, sc.n_modes, sc.steps, sc.seed, self.run_index)
        self.k = 0
        self.x = sc.x0.copy()
        # Under the state/mixed laws the supervisor decides sigma(k) and the strategy from x(k).
        self.sup = sc.supervisor_spec()
        self.sup_state = supervisor.initial(self.sup, sc.switching.initial_mode, ()) if self.sup else None
        self.strategy = 1 if self.sup_state is None else int(self.sup_state.strategy)
        self.finished = False
        self._pub = self.create_publisher(PlantState, topics.STATE, topics.DATA_QOS)
        self._sub = self.create_subscription(ControlInput, topics.CONTROL, self._on_control, topics.DATA_QOS)
        self.expect_subscribers(self._pub, 1, by_recorder=True)
        self.expect_publishers(self._sub, 1)
        self._peers = {"rsw_attacker", "rsw_controller"} | ({"rsw_recorder"} if self.record else set())
        self._seen: set[str] = set()
        self.create_subscription(String, topics.READY, lambda m: self._seen.add(m.data), topics.READY_QOS)
        self._started = False
        self.on_finished: Callable[[], None] | None = None
        self._pending: np.ndarray | None = None  # real time: u(k) received before the tick
        self._last_u = np.zeros(sc.n_u)
        self.misses = 0
        if self.mode == "realtime":
            self._applied = self.create_publisher(PlantStep, topics.APPLIED, topics.DATA_QOS)
            self.expect_subscribers(self._applied, 0, by_recorder=True)

    def gate_open(self) -> bool:
        return self._peers <= self._seen

    def on_start(self) -> None:
        if not self._started:
            self._started = True
            self.get_logger().info(f"all endpoints matched; starting {self.scenario.steps} {self.mode} steps")
            self._publish()
            if self.mode == "realtime":
                self._tick_timer = self.create_timer(self.period_ms / 1000.0, self._tick)

    def _publish(self) -> None:
        if self.sup is not None and self.sup_state is not None:
            self.sup_state = supervisor.step(self.sup, self.sup_state, self.x, self.k)
            self.sigma[self.k] = int(self.sup_state.mode)
            self.strategy = int(self.sup_state.strategy)
        msg = PlantState()
        stamp(msg.header, self.k, self.dt_ns)
        msg.k = self.k
        msg.x = self.x.tolist()
        msg.mode = int(self.sigma[self.k])
        msg.strategy = self.strategy
        self._pub.publish(msg)

    def _on_control(self, msg: ControlInput) -> None:
        if self.finished:
            return
        sc = self.scenario
        reason = validate_control(msg, self.k, sc.n_u, sc.n_modes)
        if reason:
            self.reject(topics.CONTROL, int(msg.k), reason)
            return
        u = np.asarray(msg.u, dtype=np.float64)
        if self.mode == "realtime":
            self._pending = u  # applied at the next tick, if it is still step k then
            return
        self._advance(u)

    def _tick(self) -> None:
        """Real-time step: apply u(k) if it made the deadline, else the miss policy."""
        if self.finished:
            return
        tick = time.monotonic_ns()
        miss = self._pending is None
        if miss:
            self.misses += 1
            u = self._last_u if self.on_miss == "hold" else np.zeros(self.scenario.n_u)
        else:
            u = self._pending  # type: ignore[assignment]
        self._pending = None
        rec = PlantStep()
        stamp(rec.header, self.k, self.dt_ns)
        rec.k = self.k
        rec.u = u.tolist()
        rec.deadline_miss = miss
        rec.tick_ns = tick
        self._applied.publish(rec)
        self._last_u = u
        self._advance(u)

    def _advance(self, u: np.ndarray) -> None:
        sc = self.scenario
        self.x = plant.step(sc.A, sc.B, self.sigma[self.k], self.x, u)
        self.k += 1
        self._publish()
        if self.k >= sc.steps:
            self.finished = True
            if self.mode == "realtime":
                self._tick_timer.cancel()
                self.get_logger().info(f"{self.misses} of {sc.steps} deadlines missed")
            self.get_logger().info(f"ran {sc.steps} steps; final ||x|| = {float(np.linalg.norm(self.x)):.6g}")
            if self.on_finished is not None:
                self.on_finished()
