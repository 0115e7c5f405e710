"""Hand a real RecorderNode the messages of a recorded run, some held back to the end (test_recorder_completion).

The messages go in through the recorder's local readers (rsw_graph.local), as the --in-process
composition hands them: a chosen order, which DDS cannot be made to produce on demand. After the
messages that come first, the recorder must not call the run complete; after the held-back ones it
must, by itself. Prints one JSON line: {"closed_early": bool, "completed": bool, "fed_last": int}.

usage: refeed.py SOURCE.mcap PARAMS.yaml HOLD   (HOLD: clock-tail | last-alarm | last-sensor | last-detector)
"""

from __future__ import annotations

import json
import sys
from typing import Any

import rclpy
from mcap.reader import make_reader
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message

from rsw_bringup import recorder
from rsw_graph import local, topics

HELD: dict[str, tuple[str, int]] = {  # what is held back: a topic and how many of its last messages
    "clock-tail": (topics.CLOCK, 40),
    "last-alarm": (topics.ALARM, 1),
    "last-sensor": (topics.SENSOR, 1),
    "last-detector": (topics.DETECTOR, 1),
}


def main() -> None:
    source, params, hold = sys.argv[1], sys.argv[2], sys.argv[3]
    held_topic, n_held = HELD[hold]
    msgs: list[tuple[str, bytes, Any]] = []
    with open(source, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            if channel.topic == topics.ROSOUT or schema is None:
                continue  # wall-clock lines the recorder's own logging writes anew
            cls = recorder.MSG_CLASSES[schema.name]
            msgs.append((channel.topic, message.data, deserialize_message(message.data, cls)))
    held = [i for i, (t, _, _) in enumerate(msgs) if t == held_topic][-n_held:]
    assert len(held) == n_held, f"{source} has fewer than {n_held} messages on {held_topic}"
    held_at = set(held)
    first = [m for i, m in enumerate(msgs) if i not in held_at]
    last = [msgs[i] for i in held]
    rclpy.init(args=["--ros-args", "--params-file", params])
    executor = SingleThreadedExecutor()
    local.BUS.attach(executor.create_task)  # as rsw_graph.spin does: the recorder's local readers exist
    completed: list[bool] = []
    node = recorder.RecorderNode(on_complete=lambda: completed.append(True))
    try:
        for topic, data, msg in first:
            (reader,) = local.BUS.readers(topic)
            reader.handle(data, msg)
        closed_early = node.closed
        for topic, data, msg in last:
            (reader,) = local.BUS.readers(topic)
            reader.handle(data, msg)
        print(json.dumps({"closed_early": closed_early, "completed": bool(completed) and node.closed,
                          "fed_last": len(last)}))
    finally:
        if not node.closed:
            node.close()
        node.destroy_node()
        local.BUS.detach()
        executor.shutdown()
        rclpy.shutdown()


if __name__ == "__main__":
    main()
