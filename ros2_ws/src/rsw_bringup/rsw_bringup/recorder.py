"""Recorder node: writes the run's topics to one MCAP file the way rosbag2 Jazzy does.

Messages are written as received (raw CDR), schemas are ros2msg texts byte for byte as rosbag2
builds them, each channel carries `topic_type_hash` and `offered_qos_profiles` of the publishers
actually offering (read from the graph when the topic's first message arrives), and a `rosbag2`
Metadata record is written at open and at close. A Metadata record 'rsw_run' makes the file
self-describing; on finish 'rsw_result' says how many steps were recorded and whether the run
completed (both also in the rosbag2 record's custom_data). Chunks are flushed to disk
periodically so a killed run stays readable. With the `foxglove_port` parameter (rsw run
--foxglove) every message written is also served live (rsw_bringup.live), after it is written.

Time: in a lockstep run every message's log_time is simulated time (k * sample_time, what the
plant publishes on /clock), so players replay at simulated speed; in real time it is the wall
clock at receipt. publish_time is the source's own stamp (the message's first Time field): the
DDS source timestamp is out of reach, rclpy 7.1.6's EventsExecutor does not pass MessageInfo.

QoS: each topic is subscribed with the QoS its loop publishers offer. A publisher that offers
something the subscription cannot match (best effort, say) gets a second, best-effort volatile
subscription on that topic, as rosbag2 adapts to offers; that one also receives the matched
publishers' samples, so each of its messages is written only when no matched copy arrived.
"""

from __future__ import annotations

import contextlib
import os
import resource
import time
from collections import Counter, deque
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any, Literal, NoReturn

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Log
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rclpy.task import Future
from rclpy.topic_endpoint_info import TopicEndpointInfo
from rosbags.interfaces import Qos
from rosgraph_msgs.msg import Clock
from std_msgs.msg import UInt64

from rsw_bringup import bagmeta, runinfo
from rsw_bringup.filewriter import InlineWriter, ProcessWriter
from rsw_bringup.live import LiveView
from rsw_bringup.schemas import schema_text, type_hash
from rsw_graph import local, origin, spin, topics
from rsw_graph.base import LoopNode
from rsw_msgs.msg import AttackEvent, ControlInput, DetectorStatus, MonitorAlarm, MonitorStatus, PlantState, PlantStep

MSG_CLASSES = {"rsw_msgs/msg/PlantState": PlantState, "rsw_msgs/msg/ControlInput": ControlInput,
               "rsw_msgs/msg/AttackEvent": AttackEvent, "diagnostic_msgs/msg/DiagnosticArray": DiagnosticArray,
               "rsw_msgs/msg/PlantStep": PlantStep, "rsw_msgs/msg/MonitorStatus": MonitorStatus,
               "rsw_msgs/msg/MonitorAlarm": MonitorAlarm, "rsw_msgs/msg/DetectorStatus": DetectorStatus,
               "rosgraph_msgs/msg/Clock": Clock,
               "rcl_interfaces/msg/Log": Log}
CHUNK_BYTES = 256 * 1024
FLUSH_PERIOD_S = 0.5
# How long a best-effort copy waits for its reliable twin before it is taken for a foreign message.
# Both subscriptions live in one participant, but the reliable KEEP_ALL one can lag behind under
# load (measured: copies over 1 s apart with load average ~5, which wrote 89 loop messages twice).
DEDUP_S = 10.0
# Channel metadata of the messages that are not the run's own (no valid origin tag, or a replay
# of a step already recorded): the same topic, a channel of its own; analysis skips it.
ORIGIN_KEY = "rsw_origin"
FOREIGN = "foreign"
# The run's own nodes (topics.relative names under the run's namespace); any other publisher is listed.
OWN_NODES = frozenset({"rsw_plant", "rsw_attacker", "rsw_controller", "rsw_recorder"})
UNKNOWN = "_NODE_NAMESPACE_UNKNOWN_"  # rmw's name for an endpoint whose node it has not learnt (yet)
PUBLISHER_POLL_TICKS = 2  # the graph's publishers are read once a second (2 x FLUSH_PERIOD_S)
FOREIGN_BYTES_CAP = 1 << 20  # per topic: foreign bytes beyond this are counted, not written
# Space kept free for finalizing: the chunk being built, the summary (schemas, channels,
# statistics, metadata, one index per chunk) and the footer. Below it the recorder stops.
HEADROOM_BYTES = 2 * CHUNK_BYTES + 64 * 1024
HEADROOM_PER_CHUNK = 256
SPACE_CHECK_BYTES = 32 * 1024  # written between two looks at the free space


class RecorderError(spin.QuietError):
    """The recorder stopped on its own: disk full (the file is finalized and says so), or a write of the file
    failed (it is cut at its last complete chunk); the message says which."""


def free_bytes(f: IO[bytes], written: int) -> int:
    """Bytes this file (`written` bytes so far) may still grow by: free space of its file system, or
    RLIMIT_FSIZE's rest (a writer process inherits the limit)."""
    st = os.fstatvfs(f.fileno())
    free = st.f_bavail * st.f_frsize
    soft, _ = resource.getrlimit(resource.RLIMIT_FSIZE)
    if soft != resource.RLIM_INFINITY:
        free = min(free, soft - written)
    return free


# rcl's /rosout publishers offer reliable, transient local (depth 1000): take their history too.
ROSOUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
CATCH_ALL_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.BEST_EFFORT,
                           durability=DurabilityPolicy.VOLATILE)


def _order(data: bytes) -> Literal["little", "big"]:
    """The CDR encapsulation's byte order (its second byte: 1 little endian, 0 big)."""
    return "little" if data[1] == 1 else "big"


def cdr_step_index(data: bytes) -> int:
    """The `k` field of a serialized rsw message (Header first, then uint64 k), without decoding.

    CDR: 4-byte encapsulation, stamp (int32 sec, uint32 nanosec), frame_id (uint32 length and
    bytes), then k aligned to 8 bytes relative to the end of the encapsulation header.
    """
    order = _order(data)
    _need(data, 16)
    strlen = int.from_bytes(data[12:16], order)
    pos = 16 + strlen
    pos += (-(pos - 4)) % 8
    _need(data, pos + 8)
    return int.from_bytes(data[pos:pos + 8], order)


def cdr_stamp_ns(data: bytes) -> int:
    """The leading builtin_interfaces/Time of a serialized message (every recorded type starts with one)."""
    order = _order(data)
    _need(data, 12)
    sec = int.from_bytes(data[4:8], order, signed=True)
    return sec * 1_000_000_000 + int.from_bytes(data[8:12], order)


def cdr_frame_id(data: bytes) -> bytes:
    """header.frame_id of a serialized message with a std_msgs/Header first (without the NUL)."""
    order = _order(data)
    _need(data, 16)
    n = int.from_bytes(data[12:16], order)
    _need(data, 16 + n)
    return data[16:16 + max(0, n - 1)]


def cdr_peek(data: bytes) -> tuple[int, bool | None, int]:
    """(stamp ns, frame_id is the loop's, k) in one pass: what cdr_stamp_ns, cdr_frame_id and
    cdr_step_index read, each field as its helper gives it or, where the bytes are cut short
    before it, 0, None and -1 (issue 15: the three parses were a sixth of a received message's Python).
    k is meaningful only for the rsw types (Header first, then uint64 k)."""
    n = len(data)
    if n < 12:
        return 0, None, -1
    order = _order(data)
    stamp = (int.from_bytes(data[4:8], order, signed=True) * 1_000_000_000
             + int.from_bytes(data[8:12], order))
    if n < 16:
        return stamp, None, -1
    strlen = int.from_bytes(data[12:16], order)
    frame_ok = data[16:16 + max(0, strlen - 1)] == _FRAME if n >= 16 + strlen else None
    pos = 16 + strlen
    pos += (-(pos - 4)) % 8
    return stamp, frame_ok, int.from_bytes(data[pos:pos + 8], order) if n >= pos + 8 else -1


_FRAME = topics.FRAME_ID.encode()
# Byte offsets from k (8-byte aligned, so fixed): MonitorStatus.alarm (after 19 eight-byte fields and
# verdict's padding) and MonitorAlarm.kind. tests/unit/test_recorder_cdr.py checks them against rclpy.
STATUS_ALARM_AT = 160
ALARM_KIND_AT = 8


def cdr_u8_after_k(data: bytes, at: int) -> int:
    """The uint8 `at` bytes past k in a serialized rsw message, or -1 where the bytes are cut short."""
    n = len(data)
    if n < 16:
        return -1
    pos = 16 + int.from_bytes(data[12:16], _order(data))
    pos += (-(pos - 4)) % 8 + at
    return data[pos] if n > pos else -1


def _need(data: bytes, n: int) -> None:
    """A truncated message is no message: its missing bytes would read as zeros (k = 0, stamp 0)."""
    if len(data) < n:
        raise ValueError(f"message of {len(data)} bytes is cut short ({n} needed)")


def run_metadata(node: LoopNode) -> dict[str, str]:
    """The `rsw_run` record (rsw_bringup.runinfo.RunInfo) of the node's run."""
    sc = node.scenario
    return runinfo.encode(runinfo.RunInfo(
        scenario=sc.to_yaml(), name=sc.name, A=sc.A.tolist(), B=sc.B.tolist(), K=sc.K.tolist(), x0=sc.x0.tolist(),
        seed=sc.seed, steps=sc.steps, law=sc.switching.law, run_id=node.run_id, run_index=node.run_index,
        mode=node.mode, period_ms=node.period_ms, on_miss=node.on_miss, namespace=node.get_namespace()))


def _local_fields(msg: Any) -> tuple[int, bool, int]:
    """(stamp ns, frame_id is the loop's, k or -1) of a codec message, as the cdr_* helpers read its bytes."""
    head = getattr(msg, "header", None)
    if head is None:  # rosgraph_msgs/Clock: its Time leads the bytes
        stamp = msg.clock
        return stamp.sec * 1_000_000_000 + stamp.nanosec, False, -1
    stamp = head.stamp
    return stamp.sec * 1_000_000_000 + stamp.nanosec, head.frame_id == topics.FRAME_ID, getattr(msg, "k", -1)


class _Topic:
    """One recorded topic: its subscriptions, its channel once registered, what it has written."""

    def __init__(self, key: str, type_name: str) -> None:
        self.key = key  # the default-namespace name the run's bookkeeping uses (topics.STATE, ...)
        self.full = key  # the name in the graph and in the file (set once subscribed)
        self.type_name = type_name
        self.channel: int | None = None
        self.profiles: list[Qos] = []
        self.type_hash = ""
        self.count = 0
        self.catch_all: Subscription | None = None
        self.primary_seen: deque[tuple[float, bytes]] = deque()  # only while a catch-all exists
        self.primary_bag: Counter[bytes] = Counter()
        self.pending: deque[tuple[float, int, bytes, bool]] = deque()  # catch-all messages awaiting dedup
        self.foreign_channel: int | None = None
        self.foreign_publishers: dict[str, runinfo.ForeignPublisher] = {}  # by GID, as the graph showed them
        self.nameless_looks: dict[str, int] = {}  # by GID: looks in a row its node had no name
        self.foreign = 0  # messages not from the run's own nodes (all of them, written or not)
        self.foreign_bytes = 0  # of those, written
        self.local: local.Reader | None = None  # own messages from nodes of this process (rsw_graph.local)
        self.looked_count = -2  # the publisher count at the last tick (RecorderNode._tick)
        # Looked up once, not per message: what the origin tag binds (None: untagged topic), whether
        # the topic's own stamps are the run's time (the loop's topics and /clock), its per-step set.
        loop = key not in topics.GLOBAL_RECORDED
        self.tag_topic = topics.relative(key) if loop and key != topics.DIAGNOSTICS else None
        self.loop = loop
        self.is_clock = key == topics.CLOCK
        self.is_alarm = key == topics.ALARM  # counted by (k, kind), against what the statuses imply
        self.is_status = key == topics.MONITOR  # its alarm bits say how many alarms there are
        self.seen: set[int] | None = None  # the distinct steps recorded, for a per-step topic
        self.expected = 0


class RecorderNode(LoopNode):
    """Records every step; calls on_complete once all N steps of every topic are in."""

    def __init__(self, on_complete: Callable[[], None] | None = None) -> None:
        super().__init__("rsw_recorder")
        path = self.params.output
        if not path:
            raise SystemExit("rsw_recorder: parameter 'output' is required")
        self.path = path
        self._on_complete = on_complete
        n = self.scenario.steps
        # x(N) is published too; every other topic has exactly one message per step.
        per_step = topics.PER_STEP_REALTIME if self.mode == "realtime" else topics.PER_STEP
        self.expected = {t: (n + 1 if t == topics.STATE else n) for t in per_step}
        # The other topics whose count the scenario fixes: the file is complete only with all of them
        # too. Completion on the loop's topics alone lost the tail of /clock in CI: a sample lost on
        # the way waits for its writer's next heartbeat (seconds) to be resent, and in the meantime
        # the loop, paced by its own topics, finished and the file closed without the rest.
        sc = self.scenario
        if self.mode == "lockstep":
            self.expected[topics.CLOCK] = n + 1  # k * sample_time for k = 0..N
        if sc.noise.measurement is not None:
            self.expected[topics.SENSOR] = n
        if self.mode == "lockstep" and sc.detector is not None:
            self.expected[topics.DETECTOR] = n
        # Alarms are few, but their number follows from the statuses: one per bit that changes from
        # the previous slot's (monitor.alarm_edges). Lockstep only: there every slot has a status.
        self._alarm_bits = bytearray(n) if self.mode == "lockstep" else None
        self._alarms_seen: set[int] = set()  # k * 8 + kind of the run's own alarms
        self._horizon_ns = n * self.dt_ns
        self._sim_now = 0
        # Distinct step indices seen per topic: a rogue publisher's duplicates or out-of-range
        # steps are recorded but can neither complete a run early nor keep it from completing.
        self._seen_k: dict[str, set[int]] = {t: set() for t in self.expected}
        self.closed = False
        self._done_pending = False
        self.error = ""  # why the recorder stopped before the run completed (disk full)
        self._start_ns: int | None = None
        self._end_ns = 0
        self._unchecked, self._space_checked = 0, False
        self._file: IO[bytes] = open(path, "wb")  # noqa: SIM115 - closed in close()
        try:  # --in-process: the records are built by a writer process on the idle core (rsw_bringup.filewriter)
            self._writer: InlineWriter | ProcessWriter = (
                ProcessWriter if self.params.file_writer == "process" else InlineWriter)(self._file, CHUNK_BYTES)
        except BaseException:
            self._file.close()
            raise
        self._run_meta = run_metadata(self)
        self._writer.add_metadata(runinfo.RUN_RECORD, self._run_meta)
        self._writer.add_metadata("rosbag2", {"serialized_metadata": bagmeta.dump(bagmeta.bag_metadata(
            Path(path).name, [], 0, 0, self._custom_data({})))})
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, _Topic] = {}
        for key, type_name in {**topics.RECORDED, **topics.GLOBAL_RECORDED}.items():
            name = key if key in topics.GLOBAL_RECORDED else topics.relative(key)
            qos = ROSOUT_QOS if key == topics.ROSOUT else topics.DATA_QOS
            t = _Topic(key, type_name)
            sub = self.create_subscription(MSG_CLASSES[type_name], name, self._callback(t, primary=True), qos,
                                           raw=True)
            t.full = sub.topic_name
            t.seen, t.expected = self._seen_k.get(key), self.expected.get(key, 0)
            if key in topics.RECORDED or key == topics.CLOCK:  # what nodes send through rsw_graph.codec
                t.local = local.BUS.reader(sub.topic_name, self._local_callback(t))
            self._topics[key] = t
            if key in per_step:
                self.expect_publishers(sub, 1)
        self._live: LiveView | None = None
        if self.params.foxglove_port:  # rsw run --foxglove: every recorded topic, live (rsw_bringup.live)
            self._live = LiveView(self.params.foxglove_host, self.params.foxglove_port,
                                  {t.full: t.type_name for t in self._topics.values()},
                                  warn=self.get_logger().warning)
            self.get_logger().info(f"live view: Foxglove WebSocket server on "
                                   f"ws://{self.params.foxglove_host}:{self._live.port}")
        # Lockstep flow control (topics.RECORDER_WINDOW): the plant waits for this, nobody else.
        self._progress_pub: Publisher | None = None
        self._progress_sent = 0
        if self.mode == "lockstep":
            self._progress_pub = self.create_publisher(UInt64, topics.relative(topics.PROGRESS), topics.PUB_QOS)
            self.expect_subscribers(self._progress_pub, 1, by_recorder=False)
        self._ticks = 0
        self._own_prefixes: set[bytes] = set()  # GUID prefixes of the run's nodes' participants
        self._prefix_names: dict[bytes, set[str]] = {}  # other participants: the node names they showed
        self.create_timer(FLUSH_PERIOD_S, self._tick)

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic (the run's own; foreign ones are counted apart)."""
        return {t.key: t.count for t in self._topics.values()}

    # ------------------------------------------------------------ file

    def _custom_data(self, result: dict[str, str]) -> dict[str, str]:
        out = {f"rsw_run.{k}": v for k, v in self._run_meta.items()}
        out.update({f"rsw_result.{k}": v for k, v in result.items()})
        return out

    def _schema_id(self, type_name: str) -> int:
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding="ros2msg", data=schema_text(type_name).encode())
        return self._schemas[type_name]

    def _graph_publishers(self, t: _Topic) -> list[TopicEndpointInfo] | None:
        """The graph's publishers of t; None once a signal shut the context down (finalizing)."""
        try:
            return self.get_publishers_info_by_topic(t.full)
        except Exception:
            return None

    def _publisher_count(self, t: _Topic) -> int:
        """The graph's publisher count of t (one C call), -1 once the context is gone."""
        try:
            return self.count_publishers(t.full)
        except Exception:
            return -1

    def _offers(self, t: _Topic, infos: list[TopicEndpointInfo] | None = None) -> tuple[list[Qos], str]:
        """QoS of every publisher now offering the topic, and the type hash they report."""
        infos = self._graph_publishers(t) if infos is None else infos
        if infos is None:  # what the last tick saw
            return t.profiles, t.type_hash
        self._note_publishers(t, infos)
        profiles = [bagmeta.qos(i.qos_profile) for i in infos if i.topic_type == t.type_name]
        hashes = [str(i.topic_type_hash) for i in infos if i.topic_type == t.type_name]
        return profiles, next((h for h in hashes if h != "INVALID"), "")

    def _note_publishers(self, t: _Topic, infos: list[TopicEndpointInfo]) -> None:
        """Who, besides the run's nodes, publishes on t: message info carries no publisher GID here
        (rsw_graph.origin), so the graph's endpoints are the only names foreign messages can get.

        rmw learns an endpoint before the name of its node, so an endpoint seen nameless may be one of
        the run's own: it is never listed when its participant (GID prefix) showed one of the run's
        node names, takes its participant's name when that showed one other name, and is otherwise
        listed nameless once it stayed so over two looks (see _listed_publishers).
        """
        ns = self.get_namespace()
        for i in infos:
            raw = bytes(i.endpoint_gid)[:16]
            gid = ".".join(f"{b:02x}" for b in raw)
            if i.node_namespace == ns and i.node_name in OWN_NODES:
                self._own_prefixes.add(raw[:12])
                t.foreign_publishers.pop(gid, None)
                continue
            nameless = i.node_namespace.startswith(UNKNOWN)
            node = f"{i.node_namespace.rstrip('/')}/{i.node_name}"
            if not nameless:
                self._prefix_names.setdefault(raw[:12], set()).add(node)
            q = i.qos_profile
            entry = runinfo.ForeignPublisher(node=node, gid=gid,
                                             reliability=q.reliability.name.lower(),
                                             durability=q.durability.name.lower())
            looks = t.nameless_looks.get(gid, 0) + 1 if nameless else 0
            t.nameless_looks[gid] = looks
            if gid not in t.foreign_publishers or not nameless:
                t.foreign_publishers[gid] = entry

    def _listed_publishers(self, t: _Topic) -> list[runinfo.ForeignPublisher]:
        """t's foreign publishers; a nameless one takes the name its participant showed elsewhere."""
        out = []
        for gid, entry in t.foreign_publishers.items():
            raw = bytes(int(b, 16) for b in gid.split("."))
            if entry["node"].startswith(UNKNOWN):
                if raw[:12] in self._own_prefixes:
                    continue
                names = self._prefix_names.get(raw[:12], set())
                if len(names) == 1:
                    entry = runinfo.ForeignPublisher(node=next(iter(names)), gid=gid, reliability=entry["reliability"],
                                                     durability=entry["durability"])
                elif t.nameless_looks.get(gid, 0) < 2:
                    continue
            out.append(entry)
        return out

    def _channel(self, t: _Topic) -> int:
        if t.channel is None:
            t.profiles, t.type_hash = self._offers(t)
            if not t.type_hash:  # nobody offers it (yet): the hash of the definition we record
                t.type_hash = type_hash(t.type_name)
            t.channel = self._writer.register_channel(
                topic=t.full, message_encoding="cdr", schema_id=self._schema_id(t.type_name),
                metadata={"offered_qos_profiles": bagmeta.qos_string(t.profiles), "topic_type_hash": t.type_hash})
        return t.channel

    def _foreign_channel(self, t: _Topic) -> int:
        if t.foreign_channel is None:
            self._channel(t)
            t.foreign_channel = self._writer.register_channel(
                topic=t.full, message_encoding="cdr", schema_id=self._schema_id(t.type_name),
                metadata={"offered_qos_profiles": bagmeta.qos_string(t.profiles), "topic_type_hash": t.type_hash,
                          ORIGIN_KEY: FOREIGN})
        return t.foreign_channel

    def _write_foreign(self, t: _Topic, data: bytes, log_time: int, stamp_ns: int) -> None:
        """Record a message that is not the run's own, apart and capped (forensics, not the run)."""
        t.foreign += 1
        if t.foreign_bytes + len(data) > FOREIGN_BYTES_CAP:
            return
        self._check_space(len(data))
        try:
            self._writer.add_message(self._foreign_channel(t), log_time, data, max(0, stamp_ns), t.foreign - 1)
        except OSError as exc:
            self._write_failed(exc)
        t.foreign_bytes += len(data)

    def _origin(self, t: _Topic, data: bytes) -> tuple[bool, bytes]:
        """Whether a message is the run's own, and its untagged bytes (what is recorded)."""
        # Diagnostics (a nested type) go out untagged: their origin is unknown, as before issue 21.
        if self._key is None or t.tag_topic is None:
            return True, data
        plain = origin.verify(self._key, t.tag_topic, data)
        return (False, data) if plain is None else (True, plain)

    def _log_time(self, t: _Topic, data: bytes, stamp_ns: int, frame_ok: bool | None = None) -> int:
        """Simulated time in lockstep (a loop message's own stamp, else the latest step's), else wall clock.

        frame_ok: whether the header's frame_id is the loop's, when known (else read from the bytes).
        """
        if self.mode == "realtime":
            return time.time_ns()
        if 0 <= stamp_ns <= self._horizon_ns and (
                t.is_clock or (t.loop and (frame_ok if frame_ok is not None else cdr_frame_id(data) == _FRAME))):
            self._sim_now = max(self._sim_now, stamp_ns)
            return stamp_ns
        return self._sim_now

    def _write(self, t: _Topic, data: bytes, log_time: int, stamp_ns: int) -> None:
        self._check_space(len(data))
        try:
            self._writer.add_message(t.channel if t.channel is not None else self._channel(t), log_time, data,
                                     stamp_ns if stamp_ns > 0 else 0, t.count)
        except OSError as exc:
            self._write_failed(exc)
        t.count += 1
        if self._live is not None:  # after the file has it: the live view never changes what is recorded
            self._live.log(t.full, data, log_time)
        if self._start_ns is None or log_time < self._start_ns:
            self._start_ns = log_time
        if log_time > self._end_ns:
            self._end_ns = log_time

    # ------------------------------------------------------------ receiving

    def _callback(self, t: _Topic, primary: bool) -> Callable[[bytes], None]:
        def on_message(data: bytes) -> None:
            if self.closed:
                return
            if primary and t.local is not None and t.local.is_echo(data):
                return  # recorded from the local delivery already
            # A stop signal cannot interrupt this (spin.quiet_stop_signals): a message written is
            # a message counted, so rsw_result matches the file.
            self._record(t, data, primary)
            if self._done_pending:
                self.close()

        return on_message

    def _local_callback(self, t: _Topic) -> Callable[[bytes, object], None]:
        """A message a node of this process sent: recorded as if the primary subscription had it."""
        def on_local(plain: bytes, msg: object) -> None:
            if self.closed:
                return
            self._record(t, plain, True, msg=msg)
            if self._done_pending:
                self.close()

        return on_local

    def _record(self, t: _Topic, data: bytes, primary: bool, msg: Any = None) -> None:
        """One received message; with `msg`, the untagged bytes a node of this process sent and the message
        object they encode (rsw_graph.local): no tag to check, and its stamp, frame and step are read
        from the object instead of parsed out of the bytes (the same values: the bytes encode it)."""
        frame_ok: bool | None
        if msg is not None:
            own, stamp_ns, frame_ok, k = True, *_local_fields(msg)
        else:
            own, data = self._origin(t, data)
            stamp_ns, frame_ok, k = cdr_peek(data)
        # A foreign message's stamp says nothing about the run's time.
        log_time = self._log_time(t, data, stamp_ns, frame_ok) if own else (
            time.time_ns() if self.mode == "realtime" else self._sim_now)
        if not primary:  # decided once any copy from a matched publisher had time to arrive
            t.pending.append((time.monotonic(), log_time, data, own))
            return
        if t.catch_all is not None:
            t.primary_seen.append((time.monotonic(), data))
            t.primary_bag[data] += 1
        self._accept(t, data, log_time, stamp_ns, own, k)

    def _accept(self, t: _Topic, data: bytes, log_time: int, stamp_ns: int, own: bool, k: int | None = None) -> None:
        """Write one message and count its step: the one place both happen, so they always agree."""
        seen = t.seen
        if t.is_clock:  # no k field: its step is its time
            k = stamp_ns // self.dt_ns if stamp_ns % self.dt_ns == 0 else -1
        elif k is None:
            k = cdr_peek(data)[2] if seen is not None or t.is_alarm else -1
        # A replay of a tagged message (an untagged one, /clock, cannot be told from the original).
        if own and self._key is not None and t.tag_topic is not None and (
                k in seen if seen is not None else t.is_alarm and self._alarm_key(data, k) in self._alarms_seen):
            own = False  # already recorded
        if not own:
            self._write_foreign(t, data, log_time, stamp_ns)
            return
        self._write(t, data, log_time, stamp_ns)
        if t.is_alarm:
            self._note_alarm(data, k)
            return
        if seen is None or k < 0:
            return
        if k < t.expected:
            seen.add(k)
            if t.is_status and self._alarm_bits is not None:
                self._alarm_bits[k] = max(0, cdr_u8_after_k(data, STATUS_ALARM_AT))
            # The steps held are the fewest of any per-step topic: only worth counting once this one is far enough.
            if (self._progress_pub is not None and not self.closed  # closing: nobody waits for it
                    and len(seen) >= self._progress_sent + topics.PROGRESS_EVERY):
                held = min(len(v) for v in self._seen_k.values())
                if held >= self._progress_sent + topics.PROGRESS_EVERY:
                    self._progress_sent = held
                    self.send(self._progress_pub, UInt64(data=held))
            if len(seen) == t.expected and self.complete():
                self._done_pending = True

    @staticmethod
    def _alarm_key(data: bytes, k: int) -> int:
        return k * 8 + cdr_u8_after_k(data, ALARM_KIND_AT) if k >= 0 else -1

    def _note_alarm(self, data: bytes, k: int) -> None:
        """Count one of the run's own alarms; the last one missing may be what completes the file."""
        key = self._alarm_key(data, k)
        if self._alarm_bits is None or not 0 <= k < len(self._alarm_bits) or key in self._alarms_seen:
            return
        self._alarms_seen.add(key)
        if self.complete():
            self._done_pending = True

    def _alarms_expected(self) -> int:
        """The alarm messages the statuses imply (each changed bit from the slot before, from 0)."""
        bits = self._alarm_bits
        if bits is None:
            return 0
        prev, total = 0, 0
        for b in bits:
            total += (prev ^ b).bit_count()
            prev = b
        return total

    def _write_failed(self, exc: OSError) -> NoReturn:
        """A write of the file failed (the disk, or the writer process): stop, finalizing what can be."""
        self.error = self.error or f"writing {self.path} failed: {exc}"
        self.close()  # raises RecorderError if the file cannot be finalized either
        raise RecorderError(self.error) from exc

    def _check_space(self, incoming: int) -> None:
        """Stop before the disk is full, while the file can still be finalized with what fit."""
        if self.closed:  # finalizing: the headroom kept for it is what these last writes use
            return
        # fstatvfs, getrlimit and tell cost about 3 µs a message (issue 15): look once per
        # SPACE_CHECK_BYTES written, keeping that much more headroom, so the margin is as before.
        self._unchecked += incoming
        if self._unchecked < SPACE_CHECK_BYTES and self._space_checked:
            return
        self._unchecked, self._space_checked = 0, True
        written = self._writer.written()
        need = (HEADROOM_BYTES + SPACE_CHECK_BYTES + HEADROOM_PER_CHUNK * (written // CHUNK_BYTES + 1)
                + self._writer.in_flight() + incoming)
        free = free_bytes(self._file, written)
        if free < need:
            self.error = (f"disk full: {free} bytes left for {self.path}, the recorder keeps {need} to finalize "
                          "the file; recording stopped")
            self.close()
            raise RecorderError(self.error)

    def _settle(self, t: _Topic, older_than: float) -> None:
        """Write the catch-all messages no matched copy accounted for; forget old matched copies."""
        while t.pending and t.pending[0][0] <= older_than:
            _, log_time, data, own = t.pending.popleft()
            if t.primary_bag[data] > 0:
                t.primary_bag[data] -= 1
            else:
                try:
                    stamp_ns = cdr_stamp_ns(data)
                except (IndexError, ValueError):
                    stamp_ns = 0
                self._accept(t, data, log_time, stamp_ns, own)
        horizon = older_than - DEDUP_S
        while t.primary_seen and t.primary_seen[0][0] <= horizon:
            _, data = t.primary_seen.popleft()
            if t.primary_bag[data] > 0:
                t.primary_bag[data] -= 1
                if not t.primary_bag[data]:
                    del t.primary_bag[data]

    def _adapt(self, t: _Topic, infos: list[TopicEndpointInfo]) -> None:
        """Add a best-effort volatile subscription when a publisher offers what ours cannot match."""
        if t.catch_all is not None:
            return
        strong = ROSOUT_QOS if t.key == topics.ROSOUT else topics.DATA_QOS
        for info in infos:
            q = info.qos_profile
            if ((q.reliability == ReliabilityPolicy.BEST_EFFORT and strong.reliability == ReliabilityPolicy.RELIABLE)
                    or (q.durability == DurabilityPolicy.VOLATILE
                    and strong.durability == DurabilityPolicy.TRANSIENT_LOCAL)):
                name = t.full if t.key in topics.GLOBAL_RECORDED else topics.relative(t.key)
                t.catch_all = self.create_subscription(MSG_CLASSES[t.type_name], name,
                                                       self._callback(t, primary=False), CATCH_ALL_QOS, raw=True)
                self.get_logger().warning(f"{t.full}: a publisher offers {q.reliability.name.lower()}/"
                                          f"{q.durability.name.lower()}; recording it with a best-effort subscription")
                return

    def _tick(self) -> None:
        if self.closed:
            return
        now = time.monotonic()
        self._ticks += 1
        for t in self._topics.values():
            poll = self._ticks % PUBLISHER_POLL_TICKS == 0
            # One look at the graph per topic serves all three: each look costs about 1 ms of Python in
            # rclpy (its endpoint and QoS objects), 8 % of an in-process step when made twice (issue 15).
            # Between polls a topic whose publisher count is unchanged needs none: a new publisher (one
            # _adapt must see) changes the count, a swap of one for another is caught by the next poll.
            count = self._publisher_count(t)
            settled = t.channel is not None and not poll and (t.catch_all is not None or count == t.looked_count)
            infos = None if settled else self._graph_publishers(t)
            t.looked_count = count
            if infos is not None:
                if t.channel is None:  # remembered for close(), which may run after the context is gone
                    t.profiles, t.type_hash = self._offers(t, infos)
                elif poll:
                    self._note_publishers(t, infos)  # foreign publishers
                self._adapt(t, infos)
            if t.catch_all is not None:
                self._settle(t, now - DEDUP_S)
        try:
            self._writer.flush()
        except OSError as exc:
            self._write_failed(exc)

    def complete(self) -> bool:
        if not all(len(self._seen_k[t]) == n for t, n in self.expected.items()):
            return False
        return self._alarm_bits is None or len(self._alarms_seen) == self._alarms_expected()

    # ------------------------------------------------------------ finishing

    def close(self) -> None:
        """Finalize the file (summary, footer); safe to call more than once."""
        if self.closed:
            return
        self.closed = True
        if self._live is not None:
            self._live.close()
        for t in self._topics.values():
            self._settle(t, float("inf"))
            self._channel(t)  # every topic has a channel, with or without messages
            self._offers(t)  # the last look at who else publishes (nothing once the context is gone)
        complete = self.complete()
        steps_recorded = min(len(self._seen_k[t]) for t in self.expected if t not in (topics.STATE, topics.CLOCK))
        result = runinfo.RunResult(complete=complete, steps_recorded=steps_recorded,
                                   counts={t.full: t.count for t in self._topics.values()})
        if self.error:
            result["error"] = self.error
        foreign = {t.full: t.foreign for t in self._topics.values() if t.foreign}
        if foreign:
            result["foreign"] = foreign
        pubs = {t.full: listed for t in self._topics.values() if (listed := self._listed_publishers(t))}
        if pubs:
            result["foreign_publishers"] = pubs
        raw = runinfo.encode(result)
        try:
            self._writer.add_metadata(runinfo.RESULT_RECORD, raw)
            entries = [bagmeta.topic_entry(t.full, t.type_name, t.profiles, t.type_hash, t.count)
                       for t in self._topics.values()]
            start = self._start_ns or 0
            self._writer.add_metadata("rosbag2", {"serialized_metadata": bagmeta.dump(bagmeta.bag_metadata(
                Path(self.path).name, entries, start, self._end_ns, self._custom_data(raw)))})
            self._writer.finish()
        except OSError as exc:  # the disk filled faster than the headroom check could see
            self.error = self.error or f"writing {self.path} failed: {exc}"
            self.get_logger().error(f"{self.error}; the file is truncated at its last complete chunk "
                                    "(rsw inspect reads it, rsw recover rewrites it)")
            raise RecorderError(self.error) from exc
        finally:
            # If its buffer cannot be written either, the chunks before it are on disk.
            self._writer.abort()
            with contextlib.suppress(OSError):
                self._file.close()
        self.get_logger().info(f"wrote {self.path} ({steps_recorded} steps, complete={complete})")
        if complete and self._on_complete is not None:
            self._on_complete()


def make(done: Future) -> RecorderNode:
    return RecorderNode(on_complete=lambda: done.set_result(True))


main = spin.console_main(make)
