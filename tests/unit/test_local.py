"""Local delivery between the nodes of one process (rsw_graph.local), without an executor: a list of tasks stands in."""

from __future__ import annotations

from collections.abc import Callable

from rsw_graph import local


def _bus() -> tuple[local.Bus, list[Callable[[], None]]]:
    tasks: list[Callable[[], None]] = []
    bus = local.Bus()
    bus.attach(tasks.append)
    return bus, tasks


def _run(tasks: list[Callable[[], None]], limit: int = 10_000) -> int:
    n = 0
    while tasks and n < limit:
        tasks.pop(0)()
        n += 1
    return n


def test_messages_reach_local_readers_in_order_and_never_inside_the_senders_call() -> None:
    bus, tasks = _bus()
    got: list[tuple[str, bytes]] = []
    a = bus.reader("/rsw/a", lambda p, m: got.append(("a", p)))
    b = bus.reader("/rsw/a", lambda p, m: got.append(("b", p)))
    assert a is not None and b is not None and bus.readers("/rsw/a") == [a, b] and bus.readers("/rsw/x") == []
    bus.post([a, b], b"1", None)
    bus.post([a, b], b"2", None)
    assert got == [] and len(tasks) == 1  # one task for the batch, nothing run yet
    _run(tasks)
    assert got == [("a", b"1"), ("b", b"1"), ("a", b"2"), ("b", b"2")]


def test_a_closed_loop_yields_to_the_executor_every_batch() -> None:
    """Lockstep never empties the queue: each delivery sends the next message, yet each task ends."""
    bus, tasks = _bus()
    seen: list[int] = []
    ring: list[local.Reader] = []

    def hop(_plain: bytes, k: int) -> None:
        seen.append(k)
        if k < 1000:
            bus.post(ring, b"", k + 1)

    r = bus.reader("/rsw/ring", hop)
    assert r is not None
    ring.append(r)
    bus.post(ring, b"", 0)
    n = _run(tasks)
    assert seen == list(range(1001))
    assert n == -(-1001 // local.BATCH)  # ceil: one task per BATCH deliveries


def test_an_error_in_a_reader_stops_delivery_and_is_kept_for_the_process() -> None:
    bus, tasks = _bus()
    got: list[bytes] = []

    def bad(p: bytes, _m: object) -> None:
        if p == b"2":
            raise ValueError("boom")
        got.append(p)

    r = bus.reader("/rsw/a", bad)
    assert r is not None
    for p in (b"1", b"2", b"3"):
        bus.post([r], p, None)
    _run(tasks)  # the task itself never raises (a raising task crashes rclpy 7.1.6's EventsExecutor)
    assert got == [b"1"] and isinstance(bus.error, ValueError)
    assert bus.readers("/rsw/a") == []  # from now on senders go over DDS only


def test_echoes_are_dropped_once_per_copy() -> None:
    bus, _ = _bus()
    r = bus.reader("/rsw/a", lambda p, m: None)
    assert r is not None
    r.expect_echo(b"x")
    r.expect_echo(b"x")
    assert r.is_echo(b"x") and r.is_echo(b"x") and not r.is_echo(b"x")
    assert not r.is_echo(b"y")  # a foreign message is no echo


def test_without_an_executor_nothing_is_local() -> None:
    bus = local.Bus()
    assert bus.reader("/rsw/a", lambda p, m: None) is None and bus.readers("/rsw/a") == []
    b2, _tasks = _bus()
    assert b2.reader("/rsw/a", lambda p, m: None) is not None
    b2.detach()
    assert b2.readers("/rsw/a") == [] and b2.reader("/rsw/a", lambda p, m: None) is None
