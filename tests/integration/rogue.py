"""A rogue publisher for the fault tests: bad messages on the loop's input topics.

Waits until the real loop has passed step 20, then sends, on /rsw/controller/measurement and
/rsw/plant/control: wrong-length vectors, NaN, Inf, a far-future step index and a repeated
(past) step index. Exits after `--seconds`.
"""

from __future__ import annotations

import argparse
import math
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy

from rsw_graph import topics
from rsw_msgs.msg import ControlInput, PlantState


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--best-effort", action="store_true", help="offer BEST_EFFORT (the loop's readers never match)")
    ap.add_argument("--namespace", default=topics.NAMESPACE)
    args = ap.parse_args()
    qos = topics.DATA_QOS
    if args.best_effort:
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
    rclpy.init()
    node = rclpy.create_node("rogue", namespace=args.namespace)
    meas = node.create_publisher(PlantState, topics.relative(topics.MEASUREMENT), qos)
    ctl = node.create_publisher(ControlInput, topics.relative(topics.CONTROL), qos)
    latest = [-1]
    node.create_subscription(PlantState, topics.relative(topics.STATE), lambda m: latest.__setitem__(0, m.k),
                             topics.DATA_QOS)
    deadline = time.monotonic() + 30
    while latest[0] < 20 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    end = time.monotonic() + args.seconds
    sent = 0
    while time.monotonic() < end:
        k = max(latest[0], 1)
        bad_meas = [
            PlantState(k=k, x=[1.0, 2.0, 3.0], mode=1),  # wrong length
            PlantState(k=k, x=[math.nan, 0.0], mode=1),  # NaN
            PlantState(k=k, x=[math.inf, 0.0], mode=2),  # Inf
            PlantState(k=10**9, x=[0.0, 0.0], mode=1),  # out of order
            PlantState(k=0, x=[0.0, 0.0], mode=1),  # repeated
        ]
        bad_ctl = [
            ControlInput(k=k, u=[0.0, 0.0, 0.0], controller_mode=1),
            ControlInput(k=k, u=[math.nan], controller_mode=1),
            ControlInput(k=k, u=[math.inf], controller_mode=1),
            ControlInput(k=10**9, u=[0.0], controller_mode=1),
            ControlInput(k=0, u=[0.0], controller_mode=1),
        ]
        for m in bad_meas:
            meas.publish(m)
        for c in bad_ctl:
            ctl.publish(c)
        sent += 1
        rclpy.spin_once(node, timeout_sec=0.02)
    print(f"rogue sent {sent} rounds", flush=True)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
