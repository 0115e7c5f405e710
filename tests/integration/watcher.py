"""A plain rclpy reader on a run's domain, as `ros2 topic echo` would be: for tests/integration/test_local_delivery.py.

Subscribes to the plant's state and to /clock, prints "ready", then takes messages until nothing has
come for QUIET_S once it has the state k = --last, or for IDLE_S after the first message (the run
ended: its writers do not wait for a foreign reader, so a slow one can lose the tail), or until
--seconds pass; then prints one line per state received ("k K") and the count of clocks.
"""

from __future__ import annotations

import argparse
import time

import rclpy
from rosgraph_msgs.msg import Clock

from rsw_graph import topics
from rsw_msgs.msg import PlantState

QUIET_S = 0.5  # after x(N): the clocks still queued come in meanwhile
IDLE_S = 5.0  # nothing for this long after the first message: the run is over


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--last", type=int, required=True)
    args = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node("watcher", namespace=topics.NAMESPACE)
    seen: list[int] = []
    clocks = [0]
    node.create_subscription(PlantState, topics.relative(topics.STATE), lambda m: seen.append(int(m.k)),
                             topics.DATA_QOS)
    node.create_subscription(Clock, topics.CLOCK, lambda _m: clocks.__setitem__(0, clocks[0] + 1), topics.DATA_QOS)
    print("ready", flush=True)
    end = time.monotonic() + args.seconds
    last_msg = None
    while time.monotonic() < end:
        before = len(seen) + clocks[0]
        rclpy.spin_once(node, timeout_sec=0.05)
        now = time.monotonic()
        if len(seen) + clocks[0] != before:
            last_msg = now
        elif last_msg is not None and now - last_msg > (QUIET_S if seen and seen[-1] >= args.last else IDLE_S):
            break
    for k in seen:
        print(f"k {k}")
    print(f"clocks {clocks[0]}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
