"""Controller node: u(k) = K_{sigma_bar(k)} xbar(k), holding xbar and sigma_bar under DoS."""

from __future__ import annotations

import numpy as np

from rsw_core import control
from rsw_graph import topics
from rsw_graph.base import LoopNode, stamp
from rsw_msgs.msg import ControlInput, PlantState


class ControllerNode(LoopNode):
    def __init__(self) -> None:
        super().__init__("rsw_controller")
        sc = self.scenario
        self.xbar = sc.xbar0.copy()
        self.sbar = np.int64(sc.switching.initial_mode)
        self.next_k = 0
        self._pub = self.create_publisher(ControlInput, topics.CONTROL, topics.DATA_QOS)
        self._sub = self.create_subscription(PlantState, topics.MEASUREMENT, self._on_measurement, topics.DATA_QOS)
        self.expect_subscribers(self._pub, 1, by_recorder=True)
        self.expect_publishers(self._sub, 1)

    def _on_measurement(self, msg: PlantState) -> None:
        sc = self.scenario
        delivered = len(msg.x) > 0
        if msg.k != self.next_k or (delivered and (len(msg.x) != sc.n_x or not 1 <= msg.mode <= sc.n_modes)):
            self.get_logger().warning(f"rejected measurement for k={msg.k} (expected k={self.next_k})")
            return
        measured = np.asarray(msg.x, dtype=np.float64) if delivered else self.xbar
        if delivered and not np.all(np.isfinite(measured)):
            self.get_logger().warning(f"rejected non-finite measurement for k={msg.k}")
            return
        self.xbar, self.sbar = control.hold(np.bool_(delivered), measured, np.int64(msg.mode), self.xbar, self.sbar)
        u = control.feedback(sc.K, self.sbar, self.xbar)
        out = ControlInput()
        stamp(out.header, msg.k, self.dt_ns)
        out.k = msg.k
        out.u = u.tolist()
        out.controller_mode = int(self.sbar)
        out.held = not delivered
        self._pub.publish(out)
        self.next_k += 1
