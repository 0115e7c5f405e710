"""One process's life: init, nodes on one EventsExecutor, spin until done or a signal, teardown.

Shared by the process host (`python -m rsw_bringup.host NODE[,NODE...]`) and by each node
package's console script (`rsw_plant --ros-args ...`, what `ros2 run rsw_plant rsw_plant`
starts on a full ROS install), so both start, fail and stop a node the same way.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.task import Future

from rsw_graph import local
from rsw_graph.exits import EXIT_ERROR, EXIT_USAGE

TEARDOWN_S = 3.0
LOCAL_CHECK_S = 0.25  # how soon an error under a local delivery (rsw_graph.local) ends the process
NodeFactory = Callable[[Future], Node]
# Called with the (still empty, filled as nodes are made) node list; returns its stop function.
Watch = Callable[[list[Node]], Callable[[], None]]


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _no_raise(signum: int, frame: object) -> None:
    """Python's half of a stop signal: rclpy's handler (which chains here) shuts the context down."""


def quiet_stop_signals() -> None:
    """Make SIGINT/SIGTERM stop the executor without raising KeyboardInterrupt inside a callback.

    rclpy's C handler, installed by `rclpy.init`, shuts the context down and then calls the
    handler that was there before it. Python's default raises KeyboardInterrupt on the main
    thread at the next bytecode, wherever that is: in the recorder, between writing a message and
    counting it (CI saw a file with one step more than its own result said). Blocking the signal
    on the main thread does not help, since DDS's threads receive it and Python still raises it on
    the main thread. A do-nothing Python handler installed before `rclpy.init` leaves only the
    context shutdown, which the executor sees between callbacks (measured here for both signals).
    """
    for s in STOP_SIGNALS:
        signal.signal(s, _no_raise)


class QuietError(RuntimeError):
    """A node failure whose message says it all: reported without a traceback."""


def _report_error(label: str, where: str, exc: BaseException) -> None:
    """One line `LABEL: error in NODES: Type: message` (the launcher quotes it), after the traceback."""
    if not isinstance(exc, QuietError):
        import traceback

        traceback.print_exception(exc)
    print(f"{label}: error in {where}: {type(exc).__name__}: {exc}", file=sys.stderr)


def run(factories: Sequence[NodeFactory], argv: list[str], *, label: str = "rsw", where: str | None = None,
        interrupted_code: int = 0, watch: Watch | None = None) -> int:
    """Spin the nodes the factories make until one completes `done` or a signal arrives.

    Exit codes: 0 when `done` completed, `interrupted_code` when a signal came first (the host
    says 130 so that the launcher can tell a stopped node from a finished one; a console script
    keeps ROS's 0), 1 when a node raised, 2 on SystemExit (bad parameters); `where` names the
    process's nodes in the error line (the host: `plant`, as the launcher quotes it). Every node's
    `close()` (the recorder's finalize) runs before the bounded teardown.
    """
    # rclpy's own handlers turn SIGINT/SIGTERM into a context shutdown, which wakes the
    # executor even while it waits in C++; the recorder is then finalized below.
    quiet_stop_signals()
    rclpy.init(args=argv)
    executor = EventsExecutor()
    local.BUS.attach(executor.create_task)  # the nodes made below hand each other own messages directly
    done = Future()
    nodes: list[Node] = []
    code = 0
    stop_watch = watch(nodes) if watch is not None else None
    try:
        for factory in factories:
            node = factory(done)
            nodes.append(node)
            executor.add_node(node)
        # Without a finisher in this process, `done` never completes: spin until a signal.
        # spin_until_future_complete without a timeout (and spin) stall the 7.1.6
        # EventsExecutor's timers; a finite timeout in a loop does not (measured here).
        while rclpy.ok() and not done.done():
            executor.spin_until_future_complete(done, timeout_sec=LOCAL_CHECK_S)
            if local.BUS.error is not None:  # a node's callback raised under a local delivery
                raise local.BUS.error
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SystemExit as exc:
        print(exc, file=sys.stderr)
        code = EXIT_USAGE
    except Exception as exc:
        # A signal shuts the context down under a running callback, whose next rcl call then
        # fails (seen: pybind11's "Unable to convert call argument" from a publish): that is
        # the signal's doing, not the node's, so it counts as interrupted.
        if rclpy.ok():
            _report_error(label, where or ",".join(n.get_name() for n in nodes) or "start-up", exc)
            code = EXIT_ERROR
    finally:
        if code == 0 and not done.done():
            code = interrupted_code
        # Finalize the recorder's file before anything else can fail or hang on the way out.
        for node in nodes:
            close = getattr(node, "close", None)
            if close is not None:
                try:
                    close()
                except Exception as exc:  # e.g. the disk is full: the recorder logged what the file holds
                    print(f"{label}: error in {node.get_name()}: {type(exc).__name__}: {exc}", file=sys.stderr)
                    code = EXIT_ERROR
        if stop_watch is not None:
            stop_watch()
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
                print(f"{label}: destroying {node.get_name()} failed: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        local.BUS.detach()
        watchdog.cancel()
    return code


def console_main(factory: NodeFactory) -> Callable[[], None]:
    """A console_scripts entry point that runs one node: `rsw_plant --ros-args -p scenario_file:=...`."""

    def main() -> None:
        sys.exit(run([factory], list(sys.argv)))

    return main
