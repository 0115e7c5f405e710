"""Read a recorded run back into arrays (rclpy's own CDR deserializer, not the test readers).

A file without its summary (writer killed) is read with the non-seeking reader up to its
last complete chunk and reported as truncated.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from rclpy.serialization import deserialize_message

from rsw_bringup.recorder import MSG_CLASSES
from rsw_graph import topics


@dataclass
class RecordedRun:
    path: Path
    metadata: dict[str, dict[str, str]]
    messages: dict[str, list[object]] = field(default_factory=dict)
    truncated: bool = False
    raw_counts: dict[str, int] = field(default_factory=dict)

    @property
    def info(self) -> dict[str, str]:
        return self.metadata.get("rsw_run", {})

    @property
    def result(self) -> dict[str, str]:
        return self.metadata.get("rsw_result", {})

    @property
    def planned_steps(self) -> int:
        return int(json.loads(self.info.get("steps", "0")))

    def steps(self) -> int:
        return len(self.messages.get(topics.CONTROL, []))

    def complete(self) -> bool:
        return (not self.truncated and json.loads(self.result.get("complete", "false"))
                and self.steps() == self.planned_steps)

    def states(self) -> np.ndarray:
        return np.array([m.x for m in self.messages.get(topics.STATE, [])])  # type: ignore[attr-defined]

    def counts(self) -> dict[str, int]:
        """Messages per topic as recorded, a rogue publisher's included."""
        return dict(self.raw_counts)


def read_run(path: str | Path) -> RecordedRun:
    p = Path(path)
    classes = {t: MSG_CLASSES[n] for t, n in topics.RECORDED.items()}
    run = RecordedRun(path=p, metadata={}, messages={t: [] for t in topics.RECORDED})
    with open(p, "rb") as f:
        try:
            reader = make_reader(f)
            for rec in reader.iter_metadata():
                run.metadata[rec.name] = dict(rec.metadata)
            items = reader.iter_messages(log_time_order=False)
            for _schema, channel, message in items:
                if channel.topic in classes:
                    run.messages[channel.topic].append(deserialize_message(message.data, classes[channel.topic]))
            return _own(run)
        except (McapError, ValueError, EOFError, AssertionError):
            pass
    # No summary/footer: stream through the chunks that made it to disk.
    run = RecordedRun(path=p, metadata={}, messages={t: [] for t in topics.RECORDED}, truncated=True)
    with open(p, "rb") as f:
        try:
            from mcap.records import Metadata

            reader2 = NonSeekingReader(f)
            for _schema, channel, message in reader2.iter_messages(log_time_order=False):
                if channel.topic in classes:
                    run.messages[channel.topic].append(deserialize_message(message.data, classes[channel.topic]))
        except (McapError, ValueError, EOFError, AssertionError):
            pass
    with open(p, "rb") as f:
        try:
            from mcap.stream_reader import StreamReader

            for rec in StreamReader(f).records:
                if isinstance(rec, Metadata):
                    run.metadata[rec.name] = dict(rec.metadata)
        except (McapError, ValueError, EOFError, AssertionError):
            pass
    return _own(run)


def _own(run: RecordedRun) -> RecordedRun:
    """Keep the loop's own messages (frame_id), first per step, in step order; count the rest."""
    run.raw_counts = {t: len(v) for t, v in run.messages.items()}
    for topic, msgs in run.messages.items():
        if topic not in topics.PER_STEP:
            continue
        by_k: dict[int, object] = {}
        for m in msgs:
            if m.header.frame_id == topics.FRAME_ID:  # type: ignore[attr-defined]
                by_k.setdefault(int(m.k), m)  # type: ignore[attr-defined]
        run.messages[topic] = [by_k[k] for k in sorted(by_k)]
    return run
