"""Controller node: u(k) = K_{sigma_bar(k)} xbar(k), holding xbar and sigma_bar under DoS.

It also hosts the online attack monitor (rsw_core.monitor): the monitor needs exactly what the
controller has at the moment it acts (slot k's packet or lost-slot notice and u(k)), so running it
here costs no extra DDS hop or process, and a resilient controller could read it in place.
"""

from __future__ import annotations

import math

import numpy as np

from rsw_core import control, monitor
from rsw_graph import topics
from rsw_graph.base import LoopNode, stamp
from rsw_msgs.msg import ControlInput, MonitorAlarm, MonitorStatus, PlantState


def validate_measurement(msg: PlantState, k: int, n_x: int, n_modes: int) -> str:
    """Why a measurement cannot be slot k's packet or lost-slot notice, or '' if it can."""
    if msg.k != k:
        return f"step index {msg.k} out of order (expected {k})"
    if len(msg.x) == 0:
        return "" if msg.mode == 0 else f"lost-slot notice with mode {msg.mode} (must be 0)"
    if len(msg.x) != n_x:
        return f"x has length {len(msg.x)}, expected n_x = {n_x}"
    if not all(map(math.isfinite, msg.x)):
        return "x is not finite"
    if not 1 <= msg.mode <= n_modes:
        return f"mode {msg.mode} not in 1..{n_modes}"
    return ""


MONITOR_FIELDS = [f for f in MonitorStatus.get_fields_and_field_types() if f not in ("header", "k")]


class ControllerNode(LoopNode):
    def __init__(self) -> None:
        super().__init__("rsw_controller")
        sc = self.scenario
        self.xbar = sc.xbar0.copy()
        self.sbar = np.int64(sc.switching.initial_mode)
        self.next_k = 0
        self._pub = self.create_publisher(ControlInput, topics.CONTROL, topics.DATA_QOS)
        self.mon_spec = sc.monitor_spec()
        self.mon = monitor.initial(self.mon_spec, sc.n_x)
        self._mon_pub = self.create_publisher(MonitorStatus, topics.MONITOR, topics.DATA_QOS)
        self._alarm_pub = self.create_publisher(MonitorAlarm, topics.ALARM, topics.DATA_QOS)
        self.expect_subscribers(self._mon_pub, 0, by_recorder=True)
        self.expect_subscribers(self._alarm_pub, 0, by_recorder=True)
        self._sub = self.create_subscription(PlantState, topics.MEASUREMENT, self._on_measurement, topics.DATA_QOS)
        self.expect_subscribers(self._pub, 1, by_recorder=True)
        self.expect_publishers(self._sub, 1)

    def _on_measurement(self, msg: PlantState) -> None:
        sc = self.scenario
        if self.mode == "realtime" and msg.k > self.next_k:
            while self.next_k < msg.k:  # the slots in between were dropped for real
                self._observe(self.next_k, False, self.xbar, 0, np.zeros(self.scenario.n_u))
                self.next_k += 1
        reason = validate_measurement(msg, self.next_k, sc.n_x, sc.n_modes)
        if reason:
            # As if nothing had arrived: keep waiting for slot k's packet or notice.
            self.reject(topics.MEASUREMENT, int(msg.k), reason)
            return
        delivered = len(msg.x) > 0
        measured = np.asarray(msg.x, dtype=np.float64) if delivered else self.xbar
        self.xbar, self.sbar = control.hold(np.bool_(delivered), measured, np.int64(msg.mode), self.xbar, self.sbar)
        if sc.switching.law == "time":
            u = control.feedback(sc.K, self.sbar, self.xbar)
        else:  # Section 3.2: the strategy travels with the packet; under DoS u = 0 either way
            u = control.switched_feedback(sc.K, np.int64(msg.strategy), np.bool_(delivered), measured, self.sbar)
        out = ControlInput()
        stamp(out.header, msg.k, self.dt_ns)
        out.k = msg.k
        out.u = u.tolist()
        out.controller_mode = int(self.sbar)
        out.held = not delivered
        self._pub.publish(out)
        self._observe(int(msg.k), delivered, measured, int(msg.mode), u)
        self.next_k += 1

    def _observe(self, k: int, delivered: bool, y: np.ndarray, mode: int, u: np.ndarray) -> None:
        """One step of the monitor; its status every step, an alarm message when a bit changes."""
        sc = self.scenario
        before = int(self.mon.alarm)
        self.mon, st = monitor.step(self.mon_spec, self.mon, sc.A, sc.B, np.bool_(delivered), y, np.int64(mode), u)
        out = MonitorStatus()
        stamp(out.header, k, self.dt_ns)
        out.k = k
        for name in MONITOR_FIELDS:
            value = getattr(st, name)
            setattr(out, name, float(value) if value.dtype.kind == "f" else int(value))
        self._mon_pub.publish(out)
        for kind, raised in monitor.alarm_edges(before, int(st.alarm)):
            est, low, high, design = monitor.alarm_details(self.mon_spec, st, kind)
            al = MonitorAlarm(k=k, kind=kind, raised=raised, estimate=float(est), low=float(low), high=float(high),
                              design=float(design))
            stamp(al.header, k, self.dt_ns)
            self._alarm_pub.publish(al)
            what = "raised" if raised else "cleared"
            self.get_logger().warning(f"monitor alarm {monitor.ALARM_NAMES[kind]} {what} at "
                                      f"k={k}: estimate {float(est):.4g} [{float(low):.4g}, {float(high):.4g}] "
                                      f"vs design {design:.4g}")
