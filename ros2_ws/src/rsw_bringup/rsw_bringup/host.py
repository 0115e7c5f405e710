"""Process host: runs one or more rsw nodes in one process with one EventsExecutor.

`python -m rsw_bringup.host plant --ros-args ...` is one node per process (the default
layout); `host plant,attacker,controller,recorder` is the --in-process composition.
The process exits 0 when its recorder has finalized a complete run, or on SIGINT/SIGTERM
(after finalizing the recorder's file).
"""

from __future__ import annotations

import os
import sys
import threading

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.task import Future

NODE_NAMES = ("plant", "attacker", "controller", "recorder")
TEARDOWN_S = 3.0


def make_node(name: str, done: Future) -> Node:
    if name == "plant":
        from rsw_plant.plant_node import PlantNode

        node = PlantNode()
        if not node.record:  # nobody else knows when an unrecorded run is over
            node.on_finished = lambda: done.set_result(True)
        return node
    if name == "attacker":
        from rsw_attacker.attacker_node import AttackerNode

        return AttackerNode()
    if name == "controller":
        from rsw_controller.controller_node import ControllerNode

        return ControllerNode()
    if name == "recorder":
        from rsw_bringup.recorder import RecorderNode

        return RecorderNode(on_complete=lambda: done.set_result(True))
    raise SystemExit(f"unknown node '{name}'; known: {', '.join(NODE_NAMES)}")


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else argv)
    plain = rclpy.utilities.remove_ros_args(argv)
    if len(plain) != 2:
        print("usage: python -m rsw_bringup.host NODE[,NODE...] --ros-args ...", file=sys.stderr)
        return 2
    names = plain[1].split(",")
    # rclpy's own handlers turn SIGINT/SIGTERM into a context shutdown, which wakes the
    # executor even while it waits in C++; the recorder is then finalized below.
    rclpy.init(args=argv)
    executor = EventsExecutor()
    done = Future()
    nodes: list[Node] = []
    code = 0
    try:
        for name in names:
            node = make_node(name, done)
            nodes.append(node)
            executor.add_node(node)
        # Without a finisher in this process, `done` never completes: spin until a signal.
        # spin_until_future_complete without a timeout (and spin) stall the 7.1.6
        # EventsExecutor's timers; a finite timeout in a loop does not (measured here).
        while rclpy.ok() and not done.done():
            executor.spin_until_future_complete(done, timeout_sec=1.0)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SystemExit as exc:
        print(exc, file=sys.stderr)
        code = 2
    finally:
        # Finalize the recorder's file before anything else can fail or hang on the way out.
        for node in nodes:
            close = getattr(node, "close", None)
            if close is not None:
                close()
        # Tearing down DDS entities whose peer was killed can block (seen: a node stuck here
        # until SIGKILL); the file is safe by now, so bound the teardown.
        sys.stdout.flush()
        sys.stderr.flush()
        watchdog = threading.Timer(TEARDOWN_S, os._exit, args=(code,))
        watchdog.daemon = True
        watchdog.start()
        for node in nodes:
            try:
                node.destroy_node()
            except Exception as exc:  # shutting down: report it and keep going
                print(f"rsw host: destroying {node.get_name()} failed: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        watchdog.cancel()
    return code


if __name__ == "__main__":
    sys.exit(main())
