"""Ring worker: one of the three processes of a token ring A -> B -> C -> A (started by bench).

The ring is the floor the lockstep loop is compared with: three processes handing one token
around, no other work. Two transports:

  python -m rsw_bench.ring rclpy ROLE --executor events|single --cycles N --warmup W
      ROLE publishes on /rsw_ring/<role><next> and subscribes to /rsw_ring/<prev><role>,
      message rsw_msgs/msg/PlantState with a 2-element x, QoS rsw_graph.topics.DATA_QOS.
  python -m rsw_bench.ring udp ROLE --fd FD --next-port P --size BYTES --cycles N --warmup W
      FD is a UDP socket already bound on 127.0.0.1 by the parent (so no port races);
      every hop sends one datagram of BYTES bytes to 127.0.0.1:P.

Protocol with the parent, line based: every worker prints `matched` on stdout once its own
endpoints have matched (rclpy: its publisher sees one subscription and its subscription one
publisher; udp: at once). Role A then waits for `go` on stdin, injects the token, lets it go
round W warm-up cycles, times the next N cycles and prints one JSON line with the result.
Then A sends a stop token round the ring (PlantState.mode 255; udp: k = 2**64 - 1), on
which every worker passes it on and exits 0. SIGINT also ends a worker. Nothing here asserts
on time.
"""

from __future__ import annotations

import argparse
import itertools
import json
import signal
import socket
import statistics
import struct
import sys
import time

ROLES = ("A", "B", "C")
MATCH_TIMEOUT_S = 30.0
STOP_MODE = 255  # PlantState.mode of the token that ends the ring
STOP_K = 2**64 - 1  # the same for UDP: k of the last datagram


def _next(role: str) -> str:
    return ROLES[(ROLES.index(role) + 1) % 3]


def _prev(role: str) -> str:
    return ROLES[(ROLES.index(role) - 1) % 3]


def _say(line: str) -> None:
    sys.stdout.write(line + "\n")
    sys.stdout.flush()


def _wait_go() -> None:
    line = sys.stdin.readline()
    if line.strip() != "go":
        raise SystemExit(f"ring A: expected 'go' on stdin, got {line!r}")


class _Timer:
    """Counts returns of the token to A; times cycles warmup+1 .. warmup+cycles."""

    def __init__(self, cycles: int, warmup: int) -> None:
        self.cycles, self.warmup = cycles, warmup
        self.n = 0
        self.stamps: list[int] = []
        self.cpu_ns: list[int] = []  # this process's CPU time (all threads) at the first and the last stamp

    def lap(self) -> bool:
        """Record one completed cycle; True when the measurement is complete."""
        self.n += 1
        if self.n >= self.warmup:
            self.stamps.append(time.perf_counter_ns())
            if len(self.stamps) == 1 or self.n >= self.warmup + self.cycles:
                self.cpu_ns.append(time.process_time_ns())
        return self.n >= self.warmup + self.cycles

    def result(self) -> dict[str, float | int | None]:
        s = self.stamps
        laps = [b - a for a, b in itertools.pairwise(s)]
        seconds = (s[-1] - s[0]) / 1e9
        laps.sort()
        return {
            "cycles": len(laps),
            "seconds": seconds,
            "cycles_per_s": len(laps) / seconds if seconds > 0 else 0.0,
            "median_us": statistics.median(laps) / 1e3,
            "p99_us": laps[min(len(laps) - 1, int(0.99 * len(laps)))] / 1e3,
            "max_us": laps[-1] / 1e3,
            # A's CPU over the timed cycles: one hop's (every role takes one per cycle), DDS threads included.
            "cpu_us_per_cycle": (self.cpu_ns[-1] - self.cpu_ns[0]) / 1e3 / len(laps) if len(self.cpu_ns) == 2 else None,
        }


def run_rclpy(role: str, executor_kind: str, cycles: int, warmup: int) -> int:
    import rclpy
    from rclpy.duration import Duration
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rclpy.task import Future

    from rsw_graph import topics
    from rsw_msgs.msg import PlantState

    rclpy.init(args=sys.argv)
    executor = EventsExecutor() if executor_kind == "events" else SingleThreadedExecutor()
    node = Node(f"rsw_ring_{role.lower()}")
    done = Future()
    timer = _Timer(cycles, warmup)
    pub = node.create_publisher(PlantState, f"/rsw_ring/{role.lower()}{_next(role).lower()}", topics.DATA_QOS)

    def forward(msg: PlantState) -> None:
        if msg.mode == STOP_MODE:  # the stop token: pass it on once, then leave
            if role != "A":
                pub.publish(msg)
            if not done.done():
                done.set_result(True)
            return
        out = PlantState()
        out.k = msg.k + 1
        out.x = [msg.x[0], msg.x[1]]
        out.mode = 1
        out.strategy = 1
        if role == "A" and timer.lap():
            _say(json.dumps(timer.result()))
            out.mode = STOP_MODE
        pub.publish(out)

    sub = node.create_subscription(PlantState, f"/rsw_ring/{_prev(role).lower()}{role.lower()}", forward,
                                   topics.DATA_QOS)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + MATCH_TIMEOUT_S
        while pub.get_subscription_count() < 1 or sub.get_publisher_count() < 1:
            if not rclpy.ok():
                return 0
            if time.monotonic() > deadline:
                print(f"ring {role}: endpoints not matched within {MATCH_TIMEOUT_S:.0f} s", file=sys.stderr)
                return 3
            time.sleep(0.005)
        _say("matched")
        if role == "A":
            _wait_go()
            first = PlantState()
            first.x = [0.5, -0.25]
            first.mode = 1
            first.strategy = 1
            pub.publish(first)
        # spin()/spin_until_future_complete() without a timeout stall the 7.1.6 EventsExecutor.
        while rclpy.ok() and not done.done():
            executor.spin_until_future_complete(done, timeout_sec=1.0)
        if done.done() and role != "A":
            pub.wait_for_all_acked(Duration(seconds=2))  # the stop token must reach the next worker
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        executor.shutdown(timeout_sec=1.0)
        rclpy.try_shutdown()
    return 0


def run_udp(role: str, fd: int, next_port: int, size: int, cycles: int, warmup: int) -> int:
    sock = socket.socket(fileno=fd)
    dest = ("127.0.0.1", next_port)
    fmt = struct.Struct("<Qdd")
    buf = bytearray(max(size, fmt.size))
    try:
        _say("matched")
        if role != "A":
            while True:
                n = sock.recv_into(buf)
                k, x0, x1 = fmt.unpack_from(buf)
                if k != STOP_K:
                    fmt.pack_into(buf, 0, k + 1, x0, x1)
                sock.sendto(memoryview(buf)[:n], dest)
                if k == STOP_K:
                    return 0
        _wait_go()
        sock.settimeout(10.0)
        timer = _Timer(cycles, warmup)
        fmt.pack_into(buf, 0, 0, 0.5, -0.25)
        sock.sendto(buf, dest)
        while True:
            try:
                n = sock.recv_into(buf)
            except TimeoutError:
                print("ring A: token lost (no datagram for 10 s)", file=sys.stderr)
                return 4
            k, x0, x1 = fmt.unpack_from(buf)
            if k == STOP_K:
                return 0
            if timer.lap():
                _say(json.dumps(timer.result()))
                k = STOP_K - 1
            fmt.pack_into(buf, 0, k + 1, x0, x1)
            sock.sendto(memoryview(buf)[:n], dest)
    except KeyboardInterrupt:
        return 0
    finally:
        sock.close()


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    # rclpy's --ros-args (if any) are not ours.
    if "--ros-args" in argv:
        argv = argv[: argv.index("--ros-args")]
    p = argparse.ArgumentParser(prog="python -m rsw_bench.ring")
    p.add_argument("transport", choices=("rclpy", "udp"))
    p.add_argument("role", choices=ROLES)
    p.add_argument("--executor", choices=("events", "single"), default="events")
    p.add_argument("--cycles", type=int, default=3000)
    p.add_argument("--warmup", type=int, default=300)
    p.add_argument("--fd", type=int)
    p.add_argument("--next-port", type=int)
    p.add_argument("--size", type=int, default=54)
    a = p.parse_args(argv)
    if a.cycles < 2 or a.warmup < 1:
        p.error("--cycles must be >= 2 and --warmup >= 1")
    if a.transport == "rclpy":
        return run_rclpy(a.role, a.executor, a.cycles, a.warmup)
    if a.fd is None or a.next_port is None:
        p.error("udp needs --fd and --next-port")
    signal.signal(signal.SIGINT, signal.default_int_handler)
    return run_udp(a.role, a.fd, a.next_port, a.size, a.cycles, a.warmup)


if __name__ == "__main__":
    sys.exit(main())
