"""Base node: loads the run's scenario from parameters and takes part in the start gate.

No step may be lost to the discovery stall: every node says hello on /rsw/ready with its
participant's GUID prefix, waits until its own endpoints have matched their expected peers on the
run's participants (those that said hello), then says ready (both MACed under the run key:
rsw_graph.origin.gate_token); the plant starts step 0 only when every other node has said ready
and its own endpoints have matched.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import InvalidHandle
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile
from rclpy.subscription import Subscription
from std_msgs.msg import String

from rsw_core import scenario as scn
from rsw_graph import codec, local, origin, params, topics
from rsw_graph.params import RunParams

GATE_PERIOD_S = 0.005
GRAPH_LOOK_S = 0.05  # how often a sender with local readers asks the graph about readers elsewhere
LOG_EVERY_S = 1.0  # a repeated warning (rejections, failed publishes) is logged at most this often per topic


def stamp(msg_header: object, k: int, dt_ns: int) -> None:
    """Header stamp = simulated time k * sample_time, so recorded contents are reproducible."""
    t = k * dt_ns
    msg_header.frame_id = topics.FRAME_ID  # type: ignore[attr-defined]
    msg_header.stamp.sec = t // 1_000_000_000  # type: ignore[attr-defined]
    msg_header.stamp.nanosec = t % 1_000_000_000  # type: ignore[attr-defined]


def own_prefix(node: Node) -> bytes | None:
    """The 12-byte GUID prefix of the node's DDS participant, from an endpoint only it can have made.

    rclpy shows no GID of a node's own endpoints, but the graph does: a publisher on a topic named
    with 96 random bits, asked for right after it is made, can only be this participant's (local
    endpoints enter the graph at once). None if the graph says otherwise.
    """
    pub = node.create_publisher(String, f"_rsw_gate_{os.urandom(12).hex()}", 1)
    try:
        infos = node.get_publishers_info_by_topic(pub.topic_name)
        return bytes(infos[0].endpoint_gid)[:12] if len(infos) == 1 else None
    finally:
        node.destroy_publisher(pub)


class _Route:
    """Where a publisher's own messages go, looked up once (rclpy's topic_name is a call into rcl)."""

    def __init__(self, topic: str, relative: str) -> None:
        self.relative = relative  # what the origin tag binds
        self.readers = local.BUS.readers(topic)  # this process's readers (a live list)
        self._look_at = 0.0
        self._elsewhere = False

    def elsewhere(self, pub: Publisher) -> bool:
        """Whether the graph shows a matched reader outside this process (looked at every GRAPH_LOOK_S).

        Each local reader has its DDS reader too, so more matched readers than local ones means one
        elsewhere: another process of the run, a `ros2 topic echo`, a foreign peer. A reader that
        appears waits at most GRAPH_LOOK_S for its first message, as it would for discovery.
        """
        now = time.monotonic()
        if now >= self._look_at:
            self._look_at = now + GRAPH_LOOK_S
            self._elsewhere = pub.get_subscription_count() > len(self.readers)
        return self._elsewhere


class LoopNode(Node):
    """A node of the loop: scenario, run index and recording flag come from parameters."""

    def __init__(self, name: str) -> None:
        # The default namespace keeps the recorded-run contract's names; `-r __ns:=NS` moves the loop.
        super().__init__(name, namespace=topics.NAMESPACE)
        # The run's parameters, typed and read-only (rsw_graph.params: the launcher writes the same fields).
        self.params: RunParams = params.declare(self)
        why = self.params.check()
        if why:
            raise SystemExit(f"{name}: {why}")
        try:
            self.scenario: scn.Scenario = scn.load(self.params.scenario_file)
        except (OSError, scn.ScenarioError) as exc:
            raise SystemExit(f"{name}: parameter 'scenario_file': {exc}") from None
        self.run_index: int = self.params.run_index
        self.record: bool = self.params.record
        self.run_id: str = self.params.run_id
        self.mode: str = self.params.mode
        self.period_ms: float = self.params.period_ms
        self.on_miss: str = self.params.on_miss
        self.dt_ns = round(self.scenario.sample_time * 1e9)
        self._expect: list[tuple[Callable[[], int], Callable[[str], list[Any]], int, str]] = []
        self._ready_pub = self.create_publisher(String, topics.relative(topics.READY), topics.READY_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, topics.relative(topics.DIAGNOSTICS), topics.PUB_QOS)
        self.rejected: dict[str, int] = {}
        self.publish_failures: dict[str, int] = {}
        # Messages that are not the run's own (no valid origin tag: rsw_graph.origin), per topic.
        self.foreign: dict[str, int] = {}
        self._key = origin.key_from_env()
        self._rel: dict[str, str] = {}
        self._routes: dict[Publisher, _Route] = {}
        self._last_log: dict[str, float] = {}
        self._announced = False
        # The start gate (topics.READY): this participant's GUID prefix, the prefixes the run's other
        # nodes said hello from, and which of them said ready. Matched endpoints count only if the
        # graph shows them on one of these participants, so a decoy's endpoints open no gate.
        self._prefix = own_prefix(self)
        self._run_prefixes: set[bytes] = {self._prefix} if self._prefix else set()
        self.ready_peers: set[str] = set()
        self._gate_sub = self.create_subscription(String, topics.relative(topics.READY), self._on_gate,
                                                  topics.READY_QOS)
        self._ready_pub.publish(String(data=self._gate_token("hello")))
        # rclpy declares use_sim_time writable; a peer that set it froze a real-time plant, then
        # drove it from a rogue /clock (issue 21). The run's time source is fixed at start.
        self.add_on_set_parameters_callback(self._fixed_time_source)
        self._gate_timer = self.create_timer(GATE_PERIOD_S, self._gate)
        if self.get_name() != "rsw_recorder":
            self.expect_subscribers(self._diag_pub, 0, by_recorder=True)

    def _fixed_time_source(self, changes: list[Any]) -> SetParametersResult:
        if any(p.name == "use_sim_time" for p in changes):
            return SetParametersResult(successful=False,
                                       reason="use_sim_time is fixed for the run (rsw_graph.base.LoopNode)")
        return SetParametersResult(successful=True)

    def expect_subscribers(self, pub: Publisher, n_plain: int, by_recorder: bool) -> None:
        n = n_plain + (1 if by_recorder and self.record else 0)
        self._expect.append((pub.get_subscription_count, self.get_subscriptions_info_by_topic, n, pub.topic_name))

    def expect_publishers(self, sub: Subscription, n: int) -> None:
        self._expect.append((sub.get_publisher_count, self.get_publishers_info_by_topic, n, sub.topic_name))

    def _gate_token(self, kind: str) -> str:
        return origin.gate_token(self._key, kind, self.get_name(), self.run_id,
                                 self._prefix.hex() if self._prefix else "")

    def _on_gate(self, msg: String) -> None:
        """A hello or ready of this run's own nodes; anything else on the gate is foreign."""
        fields = origin.gate_fields(self._key, str(msg.data), self.run_id)
        if fields is None:
            self.on_foreign(self._gate_sub.topic_name, len(msg.data))
            return
        kind, name, prefix = fields
        if kind == "hello" and prefix:
            with contextlib.suppress(ValueError):
                self._run_prefixes.add(bytes.fromhex(prefix))
        elif kind == "ready":
            self.ready_peers.add(name)

    def send(self, pub: Publisher, msg: object) -> None:
        """Publish; a failure is counted and reported, never raised into the loop.

        An own message (rsw_graph.codec) goes out as its CDR bytes, tagged under the run key if it
        has a header (/clock has none); anything else (diagnostics, progress) as rclpy serializes
        it, untagged. Readers in this process get it directly (rsw_graph.local). With
        PUB_QOS a publish does not wait for any reader, so a failure should not happen; if DDS
        refuses a sample anyway, the loop goes on (its own peers notice a missing step) and the
        file says why on /rsw/diagnostics.
        """
        try:
            if codec.is_message(msg):
                route = self._routes.get(pub)
                if route is None:
                    route = self._routes[pub] = _Route(pub.topic_name, self._relative(pub.topic_name))
                plain = codec.encode(msg)
                readers = route.readers
                local_ok = bool(readers) and local.BUS.ok
                if local_ok:
                    local.BUS.post(readers, plain, msg)
                if local_ok and not route.elsewhere(pub):
                    return  # nobody outside this process: no tag to compute, nothing for DDS
                data = (plain if self._key is None or not codec.has_header(msg)
                        else origin.sign(self._key, route.relative, plain))
                if local_ok:
                    for r in readers:
                        r.expect_echo(data)
                pub.publish(data)
            else:
                pub.publish(msg)
        except (RuntimeError, InvalidHandle) as exc:  # rclpy's RCLError is a RuntimeError
            if not self.context.ok():
                raise  # shutting down: the signal's doing (rsw_graph.spin)
            topic = pub.topic_name
            n = self.publish_failures[topic] = self.publish_failures.get(topic, 0) + 1
            if self._due(f"publish {topic}"):
                self.get_logger().error(f"publish on {topic} failed ({n} so far): {exc}")
                if pub is not self._diag_pub:
                    self._diagnose(DiagnosticStatus.ERROR, f"publish failed: {exc}", topic, -1,
                                   [KeyValue(key="publish_failures", value=str(n))])

    def _relative(self, full: str) -> str:
        """'/ns/plant/state' -> 'plant/state' (what the origin tag binds: the same in every namespace)."""
        rel = self._rel.get(full)
        if rel is None:
            ns = self.get_namespace().rstrip("/") + "/"
            rel = self._rel[full] = full[len(ns):] if full.startswith(ns) else full
        return rel

    def subscribe(self, cls: type, name: str, callback: Callable[[Any], None], qos: QoSProfile) -> Subscription:
        """A loop subscription that hands `callback` only the run's own messages (origin tag checked).

        `callback` gets the message decoded by rsw_graph.codec. Anything else is counted per topic
        and reported (rate-limited) on /rsw/diagnostics: a forged message, well-formed or not,
        never reaches the loop's checks or its state. Without a run key (a node started by hand)
        the origin is unknown and only bytes that do not decode are turned away.
        """
        key = self._key
        decode = codec.decoder(cls)
        topic = rel = ""  # bound once the subscription exists (rclpy's topic_name is a call into rcl)
        mine: local.Reader | None = None

        def on_raw(data: bytes) -> None:
            if mine is not None and mine.is_echo(data):
                return  # delivered in this process already (rsw_graph.local)
            plain = data if key is None else origin.verify(key, rel, data)
            msg = None
            if plain is not None:
                try:
                    msg = decode(plain)
                except Exception:  # no such message (only without a key: tagged bytes are own ones)
                    msg = None
            if msg is None:
                self.on_foreign(topic, len(data))
                return
            callback(msg)

        def on_local(_plain: bytes, msg: Any) -> None:
            callback(msg)  # sent by a node of this process: its origin is known, and what it decodes to

        sub = self.create_subscription(cls, name, on_raw, qos, raw=True)
        topic = sub.topic_name
        rel = self._relative(topic)
        mine = local.BUS.reader(topic, on_local)
        return sub

    def on_foreign(self, topic: str, size: int) -> None:
        """A message not from the run's own nodes: counted; a diagnostic at most once per second per topic."""
        n = self.foreign[topic] = self.foreign.get(topic, 0) + 1
        if self._due(f"foreign {topic}"):
            self.get_logger().warning(f"ignored {n} foreign message(s) on {topic} so far (no valid origin tag)")
            self._diagnose(DiagnosticStatus.WARN, "foreign messages ignored (no valid origin tag)", topic, -1,
                           [KeyValue(key="foreign_on_topic", value=str(n)), KeyValue(key="bytes", value=str(size))])

    def _due(self, key: str) -> bool:
        """Rate limit of repeated warnings: True at most once per LOG_EVERY_S per key."""
        now = time.monotonic()
        if now - self._last_log.get(key, -LOG_EVERY_S) < LOG_EVERY_S:
            return False
        self._last_log[key] = now
        return True

    def _diagnose(self, level: bytes, message: str, topic: str, k: int, extra: list[KeyValue]) -> None:
        status = DiagnosticStatus(level=level, name=self.get_name(), hardware_id="rsw", message=message)
        status.values = [KeyValue(key="topic", value=topic), KeyValue(key="k", value=str(k)), *extra]
        arr = DiagnosticArray(status=[status])
        stamp(arr.header, min(max(k, 0), 2**40), self.dt_ns)
        self.send(self._diag_pub, arr)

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
        self.send(self._diag_pub, arr)

    def endpoints_matched(self) -> bool:
        """Every expected peer endpoint matched, and as many of them on the run's own participants.

        Without a known prefix of its own (see own_prefix) the node falls back to the matched counts.
        """
        for count, infos, n, topic in self._expect:
            if count() < n:
                return False
            if n and self._prefix is not None:
                own = sum(1 for i in infos(topic) if bytes(i.endpoint_gid)[:12] in self._run_prefixes)
                if own < n:
                    return False
        return True

    def _gate(self) -> None:
        if self.endpoints_matched() and self.gate_open():
            self.destroy_timer(self._gate_timer)
            if not self._announced:
                self._announced = True
                self._ready_pub.publish(String(data=self._gate_token("ready")))
            self.on_start()

    def gate_open(self) -> bool:
        """Extra start condition; the plant overrides it to wait for the others."""
        return True

    def on_start(self) -> None:
        """Called once when the gate opens."""
