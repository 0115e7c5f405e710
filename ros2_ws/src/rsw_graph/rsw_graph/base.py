"""Base node: loads the run's scenario from parameters and takes part in the start gate.

No step may be lost to the discovery stall: every node waits until its own endpoints have
matched their expected peers, then announces itself on /rsw/ready; the plant starts step 0
only when every other node has announced and its own endpoints have matched.
"""

from __future__ import annotations

from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.subscription import Subscription
from std_msgs.msg import String

from rsw_core import scenario as scn
from rsw_graph import topics

GATE_PERIOD_S = 0.005
MODES = ("lockstep", "realtime")
ON_MISS = ("hold", "zero")


def stamp(msg_header: object, k: int, dt_ns: int) -> None:
    """Header stamp = simulated time k * sample_time, so recorded contents are reproducible."""
    t = k * dt_ns
    msg_header.frame_id = topics.FRAME_ID  # type: ignore[attr-defined]
    msg_header.stamp.sec = t // 1_000_000_000  # type: ignore[attr-defined]
    msg_header.stamp.nanosec = t % 1_000_000_000  # type: ignore[attr-defined]


class LoopNode(Node):
    """A node of the loop: scenario, run index and recording flag come from parameters."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.declare_parameter("scenario_file", "")
        self.declare_parameter("run_index", 0)
        self.declare_parameter("record", True)
        self.declare_parameter("run_id", "")
        # lockstep (default): the plant waits for u(k). realtime: the plant steps on a wall-clock
        # timer of period_ms; a u(k) not in by the tick is a deadline miss, handled per on_miss.
        self.declare_parameter("mode", "lockstep")
        self.declare_parameter("period_ms", 10.0)
        self.declare_parameter("on_miss", "hold")
        path = self.get_parameter("scenario_file").value
        if not path:
            raise SystemExit(f"{name}: parameter 'scenario_file' is required")
        self.scenario: scn.Scenario = scn.load(str(path))
        self.run_index: int = int(self.get_parameter("run_index").value)
        self.record: bool = bool(self.get_parameter("record").value)
        self.run_id: str = str(self.get_parameter("run_id").value)
        self.mode: str = str(self.get_parameter("mode").value)
        self.period_ms: float = float(self.get_parameter("period_ms").value)
        self.on_miss: str = str(self.get_parameter("on_miss").value)
        if self.mode not in MODES or self.on_miss not in ON_MISS or not self.period_ms > 0:
            raise SystemExit(f"{name}: bad timing parameters mode={self.mode!r} (allowed {MODES}), "
                             f"period_ms={self.period_ms} (> 0), on_miss={self.on_miss!r} (allowed {ON_MISS})")
        self.dt_ns = round(self.scenario.sample_time * 1e9)
        self._expect: list[tuple[Callable[[], int], int, str]] = []
        self._ready_pub = self.create_publisher(String, topics.READY, topics.READY_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.DATA_QOS)
        self.rejected: dict[str, int] = {}
        self._announced = False
        self._gate_timer = self.create_timer(GATE_PERIOD_S, self._gate)
        if self.get_name() != "rsw_recorder":
            self.expect_subscribers(self._diag_pub, 0, by_recorder=True)

    def expect_subscribers(self, pub: Publisher, n_plain: int, by_recorder: bool) -> None:
        n = n_plain + (1 if by_recorder and self.record else 0)
        self._expect.append((pub.get_subscription_count, n, pub.topic_name))

    def expect_publishers(self, sub: Subscription, n: int) -> None:
        self._expect.append((sub.get_publisher_count, n, sub.topic_name))

    def reject(self, topic: str, k: int, reason: str) -> None:
        """Drop a bad message: count it, log it, and report it on the recorded diagnostics topic."""
        self.rejected[topic] = self.rejected.get(topic, 0) + 1
        self.get_logger().warning(f"rejected message on {topic} (k={k}): {reason}")
        status = DiagnosticStatus(level=DiagnosticStatus.WARN, name=self.get_name(), hardware_id="rsw",
                                  message=f"rejected: {reason}")
        status.values = [KeyValue(key="topic", value=topic), KeyValue(key="k", value=str(k)),
                         KeyValue(key="rejected_on_topic", value=str(self.rejected[topic]))]
        arr = DiagnosticArray(status=[status])
        stamp(arr.header, min(k, 2**40), self.dt_ns)
        self._diag_pub.publish(arr)

    def endpoints_matched(self) -> bool:
        return all(count() >= n for count, n, _ in self._expect)

    def _gate(self) -> None:
        if self.endpoints_matched() and self.gate_open():
            self.destroy_timer(self._gate_timer)
            if not self._announced:
                self._announced = True
                self._ready_pub.publish(String(data=self.get_name()))
            self.on_start()

    def gate_open(self) -> bool:
        """Extra start condition; the plant overrides it to wait for the others."""
        return True

    def on_start(self) -> None:
        """Called once when the gate opens."""
