"""Plant node: steps x(k+1) = A_sigma x + B_sigma u in lockstep, sigma decided here."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import cast

import numpy as np
from rclpy.publisher import Publisher
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from std_msgs.msg import UInt64

from rsw_core import noise, plant, supervisor, switching
from rsw_graph import codec, spin, topics
from rsw_graph.base import LoopNode
from rsw_msgs.msg import ControlInput, PlantState, PlantStep


def validate_control(msg: ControlInput, k: int, n_u: int, n_modes: int) -> str:
    """Why a control message cannot be u(k) for the current step, or '' if it can."""
    if msg.k != k:
        return f"step index {msg.k} out of order (expected {k})"
    if len(msg.u) != n_u:
        return f"u has length {len(msg.u)}, expected n_u = {n_u}"
    if not codec.all_finite(msg.u):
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
        self.x: list[float] = sc.x0.tolist()  # one run as Python floats (plant.step_one)
        self._A, self._B = sc.A.tolist(), sc.B.tolist()
        # Under the state/mixed laws the supervisor decides sigma(k) and the strategy from x(k).
        self.sup = sc.supervisor_spec()
        self.sup_state = supervisor.initial(self.sup, sc.switching.initial_mode, ()) if self.sup else None
        self.strategy = 1 if self.sup_state is None else int(self.sup_state.strategy)
        self.finished = False
        self.noise = noise.Noise(sc.noise, sc.seed, self.run_index, None, sc.steps, sc.n_x)
        self._pub = self.create_publisher(PlantState, topics.relative(topics.STATE), topics.PUB_QOS)
        # With measurement noise the sensor's y(k) = x(k) + v(k) goes out on its own topic, to the attacker
        # (the channel); /rsw/plant/state keeps the true state.
        self._sensor: Publisher | None = None
        if sc.noise.measurement is not None:
            self._sensor = self.create_publisher(PlantState, topics.relative(topics.SENSOR), topics.PUB_QOS)
            self.expect_subscribers(self._sensor, 1, by_recorder=True)
        self._sub = self.subscribe(ControlInput, topics.relative(topics.CONTROL), self._on_control,
                                             topics.DATA_QOS)
        self.expect_subscribers(self._pub, 1 if self._sensor is None else 0, by_recorder=True)
        self.expect_publishers(self._sub, 1)
        self._peers = {"rsw_attacker", "rsw_controller"} | ({"rsw_recorder"} if self.record else set())
        self._started = False
        # Lockstep flow control: what the recorder holds (topics.PROGRESS); the plant does not
        # publish x(k) more than RECORDER_WINDOW steps ahead of it, so no writer's bounded
        # history (topics.PUB_QOS) ever overwrites a sample the recorder has not taken.
        self._recorded = 0
        self._held = False
        if self.record and self.mode == "lockstep":
            self.create_subscription(UInt64, topics.relative(topics.PROGRESS), self._on_progress, topics.DATA_QOS)
        self.on_finished: Callable[[], None] | None = None
        self._pending: list[float] | None = None  # real time: u(k) received before the tick
        self._last_u = [0.0] * sc.n_u
        self.misses = 0
        # Lockstep runs carry simulated time on /clock (one per step, k * sample_time), so ROS tools
        # and the recording replay at simulated speed; real-time runs live on the wall clock.
        self._clock_pub: Publisher | None = None
        if self.mode == "lockstep":
            self._clock_pub = self.create_publisher(Clock, topics.CLOCK, topics.PUB_QOS)
            self.expect_subscribers(self._clock_pub, 0, by_recorder=True)
        if self.mode == "realtime":
            self._applied = self.create_publisher(PlantStep, topics.relative(topics.APPLIED), topics.PUB_QOS)
            self.expect_subscribers(self._applied, 0, by_recorder=True)

    def gate_open(self) -> bool:
        return self._peers <= self.ready_peers

    def on_start(self) -> None:
        if not self._started:
            self._started = True
            self.get_logger().info(f"all endpoints matched; starting {self.scenario.steps} {self.mode} steps")
            self._publish()
            if self.mode == "realtime":
                self._tick_timer = self.create_timer(self.period_ms / 1000.0, self._tick)

    def _on_progress(self, msg: UInt64) -> None:
        self._recorded = max(self._recorded, int(msg.data))
        if self._held and self.k - self._recorded <= topics.RECORDER_WINDOW:
            self._held = False
            self._publish()

    def _publish(self) -> None:
        if self.record and self._clock_pub is not None and self.k - self._recorded > topics.RECORDER_WINDOW:
            self._held = True  # published when the recorder catches up (_on_progress)
            return
        if self.sup is not None and self.sup_state is not None:
            self.sup_state = supervisor.step(self.sup, self.sup_state, np.asarray(self.x), self.k)
            self.sigma[self.k] = int(self.sup_state.mode)
            self.strategy = int(self.sup_state.strategy)
        head = codec.header(self.k, self.dt_ns)
        mode = int(self.sigma[self.k])
        if self._sensor is not None and self.k < self.scenario.steps:
            sensed = self.noise.sensed(self.k, cast(np.ndarray, np.int64(mode)), np.asarray(self.x))
            self.send(self._sensor, codec.PlantState(header=head, k=self.k, x=codec.f64(sensed), mode=mode,
                                                     strategy=self.strategy))
        self.send(self._pub, codec.PlantState(header=head, k=self.k, x=codec.f64(self.x), mode=mode,
                                              strategy=self.strategy))
        # /clock last: what the attacker waits for goes first (the loop's critical path; 1.08x the
        # recorded loop's speed, issue 15). No reader may count on an order between two writers
        # anyway, and the recorder's file waits for both.
        if self._clock_pub is not None:
            self.send(self._clock_pub, codec.Clock(clock=head.stamp))

    def _on_control(self, msg: ControlInput) -> None:
        if self.finished:
            return
        sc = self.scenario
        reason = validate_control(msg, self.k, sc.n_u, sc.n_modes)
        if reason:
            self.reject(topics.CONTROL, int(msg.k), reason)
            return
        u: list[float] = msg.u.tolist()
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
            u = self._last_u if self.on_miss == "hold" else [0.0] * self.scenario.n_u
        else:
            u = self._pending  # type: ignore[assignment]
        self._pending = None
        rec = codec.PlantStep(header=codec.header(self.k, self.dt_ns), k=self.k, u=codec.f64(u), deadline_miss=miss,
                              tick_ns=tick)
        self.send(self._applied, rec)
        self._last_u = u
        self._advance(u)

    def _advance(self, u: list[float]) -> None:
        sc = self.scenario
        mode = int(self.sigma[self.k])
        w = self.noise.process(self.k, cast(np.ndarray, np.int64(mode)))
        self.x = plant.step_one(self._A, self._B, mode, self.x, u, None if w is None else w.tolist())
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


def make(done: Future) -> PlantNode:
    """The plant; without a recorder nobody else knows when the run is over, so it finishes it."""
    node = PlantNode()
    if not node.record:
        node.on_finished = lambda: done.set_result(True)
    return node


main = spin.console_main(make)
