"""Controller node: u(k) = K_{sigma_bar(k)} xbar(k), holding xbar and sigma_bar under DoS.

It also hosts the online attack monitor (rsw_core.monitor) and, with a scenario `detector` block, a
residual detector (rsw_core.detect): both need exactly what the controller has at the moment it acts
(slot k's packet or lost-slot notice and u(k)), so running them here costs no extra DDS hop or
process, and a resilient controller could read them in place.
"""

from __future__ import annotations

import dataclasses
import operator
from typing import cast

import numpy as np
from rclpy.task import Future

from rsw_core import control, detect, monitor
from rsw_graph import codec, spin, topics
from rsw_graph.base import LoopNode
from rsw_msgs.msg import ControlInput, DetectorStatus, MonitorAlarm, MonitorStatus, PlantState


def validate_measurement(msg: PlantState, k: int, n_x: int, n_modes: int, steps: int | None = None) -> str:
    """Why a measurement cannot be slot k's packet or lost-slot notice, or '' if it can."""
    if steps is not None and msg.k > steps:
        return f"step index {msg.k} beyond the run's {steps} steps"
    if msg.k != k:
        return f"step index {msg.k} out of order (expected {k})"
    if len(msg.x) == 0:
        return "" if msg.mode == 0 else f"lost-slot notice with mode {msg.mode} (must be 0)"
    if len(msg.x) != n_x:
        return f"x has length {len(msg.x)}, expected n_x = {n_x}"
    if not codec.all_finite(msg.x):
        return "x is not finite"
    if not 1 <= msg.mode <= n_modes:
        return f"mode {msg.mode} not in 1..{n_modes}"
    return ""


def lost_slots(next_k: int, msg_k: int, steps: int) -> range:
    """Real time: the slots a measurement for step msg_k says were lost, bounded by the run.

    A k beyond the run's steps is no slot of it: catching up to k + 1e9 ran the loop on for
    minutes and recorded rows the loop never had (issue 21); such a message is rejected instead.
    """
    return range(next_k, msg_k) if msg_k <= steps else range(0)


MONITOR_FIELDS = [f for f in MonitorStatus.get_fields_and_field_types() if f not in ("header", "k")]
# The status message's fields after header and k, read off the monitor's status in one C call.
_status_values = operator.attrgetter(*MONITOR_FIELDS)
if [f.name for f in dataclasses.fields(codec.MonitorStatus)][:2 + len(MONITOR_FIELDS)] != ["header", "k",
                                                                                        *MONITOR_FIELDS]:
    raise ImportError("rsw_msgs/MonitorStatus: the codec's field order differs from rclpy's")


class ControllerNode(LoopNode):
    def __init__(self) -> None:
        super().__init__("rsw_controller")
        sc = self.scenario
        # One run as Python floats and ints (control.step_one, monitor.step's scalar binding).
        self.xbar: list[float] = sc.xbar0.tolist()
        self.sbar = int(sc.switching.initial_mode)
        self._K = sc.K.tolist()
        self.next_k = 0
        self.strategy_law = sc.strategy_law
        self._pub = self.create_publisher(ControlInput, topics.relative(topics.CONTROL), topics.PUB_QOS)
        self.mon_spec = sc.monitor_spec()
        self.mon = monitor.initial(self.mon_spec, sc.n_x)
        self._A, self._B = sc.A.tolist(), sc.B.tolist()  # the monitor's scalar path reads nested lists
        self._mon_pub = self.create_publisher(MonitorStatus, topics.relative(topics.MONITOR), topics.PUB_QOS)
        self._alarm_pub = self.create_publisher(MonitorAlarm, topics.relative(topics.ALARM), topics.PUB_QOS)
        self.expect_subscribers(self._mon_pub, 0, by_recorder=True)
        self.expect_subscribers(self._alarm_pub, 0, by_recorder=True)
        self.det = sc.detector_spec()
        if self.det is not None:
            self.res_model = detect.ResidualModel.of(sc)
            self.res = detect.residual_initial((), sc.n_x, sc.n_u)
            self.det_state = self.det.initial(())
            self._det_pub = self.create_publisher(DetectorStatus, topics.relative(topics.DETECTOR), topics.PUB_QOS)
            self.expect_subscribers(self._det_pub, 0, by_recorder=True)
        self._sub = self.subscribe(PlantState, topics.relative(topics.MEASUREMENT), self._on_measurement,
                                             topics.DATA_QOS)
        self.expect_subscribers(self._pub, 1, by_recorder=True)
        self.expect_publishers(self._sub, 1)

    def _on_measurement(self, msg: PlantState) -> None:
        sc = self.scenario
        if self.mode == "realtime" and msg.k > self.next_k:
            for k in lost_slots(self.next_k, int(msg.k), sc.steps):  # the slots in between were dropped for real
                self._observe(k, False, self.xbar, 0, [0.0] * self.scenario.n_u)
                self.next_k = k + 1
        reason = validate_measurement(msg, self.next_k, sc.n_x, sc.n_modes, sc.steps)
        if reason:
            # As if nothing had arrived: keep waiting for slot k's packet or notice.
            self.reject(topics.MEASUREMENT, int(msg.k), reason)
            return
        delivered = len(msg.x) > 0
        measured: list[float] = msg.x.tolist() if delivered else self.xbar
        self.xbar, self.sbar, u = control.step_one(self._K, self.strategy_law, delivered, measured, int(msg.mode),
                                                   int(msg.strategy), self.xbar, self.sbar)
        out = codec.ControlInput(header=codec.header(msg.k, self.dt_ns), k=msg.k, u=codec.f64(u),
                                 controller_mode=self.sbar, held=not delivered)
        self.send(self._pub, out)
        self._observe(int(msg.k), delivered, measured, int(msg.mode), u)
        self.next_k += 1

    def _observe(self, k: int, delivered: bool, y: list[float], mode: int, u: list[float]) -> None:
        """One step of the monitor (and the detector); its status every step, an alarm message when a bit changes."""
        if self.det is not None:
            self._detect(k, delivered, y, mode, u)
        before = int(self.mon.alarm)
        self.mon, st = monitor.step(self.mon_spec, self.mon, self._A, self._B, delivered, y, mode, u)
        # One run's status is Python floats and ints already, of the message fields' types.
        out = codec.MonitorStatus(codec.header(k, self.dt_ns), k, *_status_values(st))
        self.send(self._mon_pub, out)
        for kind, raised in monitor.alarm_edges(before, int(st.alarm)):
            est, low, high, design = monitor.alarm_details(self.mon_spec, st, kind)
            al = codec.MonitorAlarm(header=codec.header(k, self.dt_ns), k=k, kind=kind, raised=raised,
                                    estimate=float(est), low=float(low), high=float(high), design=float(design))
            self.send(self._alarm_pub, al)
            what = "raised" if raised else "cleared"
            self.get_logger().warning(f"monitor alarm {monitor.ALARM_NAMES[kind]} {what} at "
                                      f"k={k}: estimate {float(est):.4g} [{float(low):.4g}, {float(high):.4g}] "
                                      f"vs design {design:.4g}")


    def _detect(self, k: int, delivered: bool, y: list[float], mode: int, u: list[float]) -> None:
        """The detector's step on slot k (batch (), the simulator's code): its status every step."""
        assert self.det is not None
        z, tested, _ = detect.residual_step(self.res_model, self.res, cast(np.ndarray, np.bool_(delivered)),
                                            np.asarray(y, np.float64), cast(np.ndarray, np.int64(mode)))
        detect.residual_control(self.res, np.asarray(u, np.float64))
        self.det_state, stat, defined, alarm = self.det.step(self.det_state, z, tested)
        out = codec.DetectorStatus(header=codec.header(k, self.dt_ns), k=k, tested=bool(tested), z=float(z),
                                   statistic=float(stat), defined=bool(defined), alarm=bool(alarm),
                                   threshold=float(self.det.threshold))
        self.send(self._det_pub, out)
        if alarm:
            self.get_logger().warning(f"detector {self.det.name} alarm at k={k}: statistic {float(stat):.4g} > "
                                      f"{self.det.threshold:.4g}")


def make(done: Future) -> ControllerNode:
    return ControllerNode()


main = spin.console_main(make)
