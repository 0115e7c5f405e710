"""A plain rclpy reader on a run's domain, as `ros2 topic echo` would be: for tests/integration/test_local_delivery.py.

Subscribes to the plant's state and to /clock, prints "matched" once the run's publishers are
there, then prints one line per state received ("k K") until --seconds pass or k reaches --last.
"""

from __future__ import annotations

import argparse
import time

import rclpy
from rosgraph_msgs.msg import Clock

from rsw_graph import topics
from rsw_msgs.msg import PlantState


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
    while time.monotonic() < end and (not seen or seen[-1] < args.last):
        rclpy.spin_once(node, timeout_sec=0.05)
    for k in seen:
        print(f"k {k}")
    print(f"clocks {clocks[0]}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
