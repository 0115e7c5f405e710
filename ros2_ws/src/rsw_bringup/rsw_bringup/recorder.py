"""Recorder node: writes the loop's topics to one MCAP file the way rosbag2 does.

Messages are written as received (raw CDR), schemas are ros2msg with dependencies, channels
carry offered_qos_profiles. A Metadata record 'rsw_run' makes the file self-describing; on
finish a second one, 'rsw_result', says how many steps were recorded and whether the run
completed. Chunks are flushed to disk periodically so a killed run stays readable.
"""

from __future__ import annotations

import json
import os
import signal
import time
from collections.abc import Callable
from typing import IO

from diagnostic_msgs.msg import DiagnosticArray
from mcap.writer import CompressionType, Writer

from rsw_bringup.schemas import schema_text
from rsw_graph import topics
from rsw_graph.base import LoopNode
from rsw_msgs.msg import AttackEvent, ControlInput, MonitorAlarm, MonitorStatus, PlantState, PlantStep

MSG_CLASSES = {"rsw_msgs/msg/PlantState": PlantState, "rsw_msgs/msg/ControlInput": ControlInput,
               "rsw_msgs/msg/AttackEvent": AttackEvent, "diagnostic_msgs/msg/DiagnosticArray": DiagnosticArray,
               "rsw_msgs/msg/PlantStep": PlantStep, "rsw_msgs/msg/MonitorStatus": MonitorStatus,
               "rsw_msgs/msg/MonitorAlarm": MonitorAlarm}
CHUNK_BYTES = 256 * 1024
FLUSH_PERIOD_S = 0.5
STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}


def cdr_step_index(data: bytes) -> int:
    """The `k` field of a serialized rsw message (Header first, then uint64 k), without decoding.

    CDR: 4-byte encapsulation, stamp (int32 sec, uint32 nanosec), frame_id (uint32 length and
    bytes), then k aligned to 8 bytes relative to the end of the encapsulation header.
    """
    little = data[1] == 1
    order = "little" if little else "big"
    strlen = int.from_bytes(data[12:16], order)
    pos = 16 + strlen
    pos += (-(pos - 4)) % 8
    return int.from_bytes(data[pos:pos + 8], order)


def run_metadata(node: LoopNode) -> dict[str, str]:
    sc = node.scenario
    return {
        "scenario": sc.to_yaml(),
        "name": sc.name,
        "A": json.dumps(sc.A.tolist()),
        "B": json.dumps(sc.B.tolist()),
        "K": json.dumps(sc.K.tolist()),
        "x0": json.dumps(sc.x0.tolist()),
        "seed": json.dumps(sc.seed),
        "steps": json.dumps(sc.steps),
        "law": json.dumps(sc.switching.law),
        "run_id": json.dumps(node.run_id),
        "run_index": json.dumps(node.run_index),
        "mode": json.dumps(node.mode),
        "period_ms": json.dumps(node.period_ms),
        "on_miss": json.dumps(node.on_miss),
    }


class RecorderNode(LoopNode):
    """Records every step; calls on_complete once all N steps of every topic are in."""

    def __init__(self, on_complete: Callable[[], None] | None = None) -> None:
        super().__init__("rsw_recorder")
        self.declare_parameter("output", "")
        path = str(self.get_parameter("output").value)
        if not path:
            raise SystemExit("rsw_recorder: parameter 'output' is required")
        self.path = path
        self._on_complete = on_complete
        n = self.scenario.steps
        # x(N) is published too; every other topic has exactly one message per step.
        per_step = topics.PER_STEP_REALTIME if self.mode == "realtime" else topics.PER_STEP
        self.expected = {t: (n + 1 if t == topics.STATE else n) for t in per_step}
        self.counts = dict.fromkeys(topics.RECORDED, 0)
        # Distinct step indices seen per topic: a rogue publisher's duplicates or out-of-range
        # steps are recorded but can neither complete a run early nor keep it from completing.
        self._seen_k: dict[str, set[int]] = {t: set() for t in self.expected}
        self.closed = False
        self._done_pending = False
        self._file: IO[bytes] = open(path, "wb")  # noqa: SIM115 - closed in close()
        self._writer = Writer(self._file, chunk_size=CHUNK_BYTES, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library="rsw recorder")
        self._writer.add_metadata("rsw_run", run_metadata(self))
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        for topic, type_name in topics.RECORDED.items():
            sid = self._schema_id(type_name)
            self._channels[topic] = self._writer.register_channel(
                topic=topic, message_encoding="cdr", schema_id=sid,
                metadata={"offered_qos_profiles": topics.qos_yaml(topics.DATA_QOS)})
            sub = self.create_subscription(MSG_CLASSES[type_name], topic, self._callback(topic),
                                           topics.DATA_QOS, raw=True)
            if topic in per_step:
                self.expect_publishers(sub, 1)
        self.create_timer(FLUSH_PERIOD_S, self._flush)

    def _schema_id(self, type_name: str) -> int:
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding="ros2msg", data=schema_text(type_name).encode())
        return self._schemas[type_name]

    def _callback(self, topic: str) -> Callable[[bytes], None]:
        channel = self._channels[topic]

        def on_message(data: bytes) -> None:
            if self.closed:
                return
            # A SIGINT lands as KeyboardInterrupt between any two bytecodes; defer it so a message
            # is never written without being counted (rsw_result must match the file).
            signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
            try:
                self._record(topic, channel, data)
            finally:
                signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
            if self._done_pending:
                self.close()

        return on_message

    def _record(self, topic: str, channel: int, data: bytes) -> None:
        now = time.time_ns()
        seq = self.counts[topic]
        self._writer.add_message(channel, log_time=now, data=data, publish_time=now, sequence=seq)
        self.counts[topic] = seq + 1
        seen = self._seen_k.get(topic)
        if seen is None:
            return
        try:
            k = cdr_step_index(data)
        except (IndexError, ValueError):
            return
        if k < self.expected[topic]:
            seen.add(k)
            if len(seen) == self.expected[topic] and self.complete():
                self._done_pending = True

    def complete(self) -> bool:
        return all(len(self._seen_k[t]) == n for t, n in self.expected.items())

    def _flush(self) -> None:
        if not self.closed:
            self._file.flush()

    def close(self) -> None:
        """Finalize the file (summary, footer); safe to call more than once."""
        if self.closed:
            return
        self.closed = True
        complete = self.complete()
        steps_recorded = min(len(self._seen_k[t]) for t in self.expected if t != topics.STATE)
        self._writer.add_metadata("rsw_result", {
            "complete": json.dumps(complete),
            "steps_recorded": json.dumps(steps_recorded),
            "counts": json.dumps(self.counts),
        })
        self._writer.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        self.get_logger().info(f"wrote {self.path} ({steps_recorded} steps, complete={complete})")
        if complete and self._on_complete is not None:
            self._on_complete()
