"""Delivery between the nodes of one process (the --in-process composition), like rclcpp's intra-process comms.

Why: rclpy has no intra-process delivery, so in one process every own message still went into
Fast DDS's history and came out once per reader (a write, then a take and a dispatch by the
executor per reader): publish and the executor's own work were a quarter of an in-process step
(docs/SPEED.md). Here an own message whose readers live in the same process is handed to them
in the order sent, on the process's executor (one task per batch, never inside the sender's
callback, so the loop does not recurse). DDS still carries it whenever the graph shows a matched
reader outside the process (another process of the run, `ros2 topic echo`, a foreign peer); the
local readers' own DDS subscriptions then drop those echoes. Every endpoint is still a DDS
endpoint, so the graph, the start gate and the recorder's publisher lists see what they saw
before, and a foreign message still arrives (and is turned away) through DDS.
"""

from __future__ import annotations

from collections import Counter, deque
from collections.abc import Callable
from typing import Any

BATCH = 64  # deliveries per executor task (about 20 lockstep steps); see Bus._drain
MAX_ECHOES = 4096  # echoes a reader waits for at most (reliable QoS delivers them; a bound all the same)


class Reader:
    """One subscription's local end: `handle(plain, msg)` runs on the executor for each local message.

    `msg` is the sender's own message object (rsw_graph.codec; its arrays are read-only copies), so a
    local reader need not decode what it could only decode to the same values; `plain` is its untagged CDR.
    """

    def __init__(self, handle: Callable[[bytes, Any], None]) -> None:
        self.handle = handle
        self._echoes: Counter[bytes] = Counter()

    def expect_echo(self, data: bytes) -> None:
        if len(self._echoes) >= MAX_ECHOES:
            self._echoes.clear()
        self._echoes[data] += 1

    def is_echo(self, data: bytes) -> bool:
        """True (once per copy) for bytes this process sent to this topic over DDS as well as locally."""
        if not self._echoes or data not in self._echoes:
            return False
        self._echoes[data] -= 1
        if not self._echoes[data]:
            del self._echoes[data]
        return True


class Bus:
    """The process's local readers by topic and the queue of messages to hand them."""

    def __init__(self) -> None:
        self._readers: dict[str, list[Reader]] = {}
        self._queue: deque[tuple[Reader, bytes, Any]] = deque()
        self._schedule: Callable[[Callable[[], None]], Any] | None = None
        self._scheduled = False
        self.error: BaseException | None = None

    def attach(self, schedule: Callable[[Callable[[], None]], Any]) -> None:
        """Deliver through `schedule` (the executor's create_task); without it nothing is local."""
        self._readers.clear()
        self._queue.clear()
        self._scheduled = False
        self.error = None
        self._schedule = schedule

    def detach(self) -> None:
        self._schedule = None
        self._readers.clear()
        self._queue.clear()

    def reader(self, topic: str, handle: Callable[[bytes, Any], None]) -> Reader | None:
        """Register a local reader of `topic` (its full name); None when this process has no executor attached."""
        if self._schedule is None:
            return None
        r = Reader(handle)
        self._readers.setdefault(topic, []).append(r)
        return r

    def readers(self, topic: str) -> list[Reader]:
        """The local readers of `topic`: the live list (readers made later join it); [] after an error."""
        return self._readers.setdefault(topic, []) if self.ok else []

    @property
    def ok(self) -> bool:
        return self._schedule is not None and self.error is None

    def post(self, readers: list[Reader], plain: bytes, msg: Any) -> None:
        for r in readers:
            self._queue.append((r, plain, msg))
        if not self._scheduled and self._schedule is not None:
            self._scheduled = True
            self._schedule(self._drain)

    def _drain(self) -> None:
        """Up to BATCH deliveries, those queued meanwhile included, then the executor's turn again.

        A lockstep loop never empties the queue (each delivery sends the next message), so the
        bound is what lets timers and DDS (the start gate, flow control, signals) in; in real time
        the queue empties within a period. Never raises (a raising task crashes rclpy 7.1.6's
        EventsExecutor): the first error stops delivery and rsw_graph.spin reports it.
        """
        queue = self._queue
        for _ in range(BATCH):
            if not queue:
                break
            r, plain, msg = queue.popleft()
            try:
                r.handle(plain, msg)
            except BaseException as exc:  # handed to spin.run, which fails the process
                self.error = exc
                queue.clear()
                break
        self._scheduled = bool(queue) and self._schedule is not None
        if self._scheduled:
            self._schedule(self._drain)  # type: ignore[misc]


BUS = Bus()
