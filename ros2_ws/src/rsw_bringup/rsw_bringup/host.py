"""Process host: runs one or more rsw nodes in one process with one EventsExecutor.

`python -m rsw_bringup.host plant --ros-args ...` is one node per process (the default
layout); `host plant,attacker,controller,recorder` is the --in-process composition.
The process exits 0 when its recorder has finalized a complete run, 130 on SIGINT/SIGTERM
before that (after finalizing the recorder's file), 1 when a node failed: rsw_graph.spin.run,
the same life as each node's console script.
"""

from __future__ import annotations

import functools
import os
import re
import resource
import sys

import rclpy
from rclpy.node import Node
from rclpy.task import Future

from rsw_bringup import heartbeat, lifetime
from rsw_graph import spin
from rsw_graph.exits import EXIT_INTERRUPTED

NODE_NAMES = ("plant", "attacker", "controller", "recorder")


def die_with_launcher() -> None:
    """SIGKILL this process when the launcher that started it dies (even SIGKILLed, even if we are stopped).

    Without it a launcher killed with SIGKILL leaves its nodes running (or stopped) for good.
    The launcher names itself in RSW_PARENT_PID; if it is already gone, exit now. (A wrapper
    that forks, e.g. a command prefix of the several-hosts layout, becomes the parent instead.)
    """
    parent = os.environ.get("RSW_PARENT_PID", "")
    if parent.isdigit():
        lifetime.die_with(int(parent))


def make_node(name: str, done: Future) -> Node:
    """The node called `name`, made by its package's factory (the one its console script uses)."""
    factory: spin.NodeFactory
    if name == "plant":
        from rsw_plant import plant_node as module
    elif name == "attacker":
        from rsw_attacker import attacker_node as module  # type: ignore[no-redef]
    elif name == "controller":
        from rsw_controller import controller_node as module  # type: ignore[no-redef]
    elif name == "recorder":
        from rsw_bringup import recorder as module  # type: ignore[no-redef]
    else:
        raise SystemExit(f"unknown node '{name}'; known: {', '.join(NODE_NAMES)}")
    factory = module.make
    return factory(done)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else argv)
    plain = rclpy.utilities.remove_ros_args(argv)
    if len(plain) != 2:
        print("usage: python -m rsw_bringup.host NODE[,NODE...] --ros-args ...", file=sys.stderr)
        return 2
    names = plain[1].split(",")
    unknown = [n for n in names if n not in NODE_NAMES]
    if unknown:
        print(f"unknown node '{unknown[0]}'; known: {', '.join(NODE_NAMES)}", file=sys.stderr)
        return 2
    die_with_launcher()
    factories = [functools.partial(make_node, name) for name in names]
    code = spin.run(factories, argv, label="rsw host", where=",".join(names), interrupted_code=EXIT_INTERRUPTED,
                    watch=functools.partial(heartbeat.start, names))
    report_cpu(",".join(names))
    return code


CPU_LINE = "rsw host: {names} used {user:.3f} s user and {system:.3f} s system CPU"
_CPU_RE = re.compile(r"rsw host: (\S+) used ([0-9.]+) s user and ([0-9.]+) s system CPU")


def cpu_seconds(log_text: str) -> dict[str, float]:
    """CPU seconds (user + system) by process, from the report_cpu lines of node logs ("plant": 1.9)."""
    return {m.group(1): float(m.group(2)) + float(m.group(3)) for m in _CPU_RE.finditer(log_text)}


def report_cpu(names: str) -> None:
    """The process's CPU time (all its threads: the executor's and DDS's; and its recorder's writer
    process, rsw_bringup.filewriter, which has exited by now), last in its log.

    What a node process costs, read by `rsw bench` (the difference of two runs' lines is the CPU a
    step costs each process: issue 15) and by anyone reading the logs of a slow run.
    """
    ru, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    print(CPU_LINE.format(names=names, user=ru.ru_utime + kids.ru_utime, system=ru.ru_stime + kids.ru_stime),
          file=sys.stderr, flush=True)

if __name__ == "__main__":
    sys.exit(main())
