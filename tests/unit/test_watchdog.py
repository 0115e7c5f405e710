"""The launcher's watchdog decisions from heartbeats alone (no ROS, no processes)."""

from __future__ import annotations

from rsw_bringup.watchdog import Watchdog

GROUPS = {"plant": ["plant"], "attacker": ["attacker"], "controller": ["controller"], "recorder": ["recorder"]}


def beats(seq: int, p: int, a: int, c: int, r: int, announced: bool = True) -> dict:
    return {g: {"pid": 1, "seq": seq, "nodes": {g: {"created": True, "announced": announced, "progress": v}}}
            for g, v in zip(GROUPS, (p, a, c, r), strict=True)}


RUNNING = dict.fromkeys(GROUPS, "S")


def test_progress_keeps_the_run_alive_and_a_frozen_ring_names_whose_turn_it_is() -> None:
    dog = Watchdog(GROUPS, timeout_s=2.0, started_at=0.0)
    t, k = 0.0, 0
    for t10 in range(1, 40):  # 3.9 s of steady progress
        t, k = t10 / 10, k + 5
        assert dog.check(t, beats(t10, k + 1, k + 1, k + 1, k + 1), RUNNING) is None
    # the controller never answers x(k): everybody's progress freezes, beats go on
    p = k + 2
    frozen = beats(100, p, p, p - 1, p)
    assert dog.check(t + 0.1, frozen, RUNNING) is None
    seq = 101
    stall = None
    for t10 in range(2, 30):
        seq += 1
        frozen = beats(seq, p, p, p - 1, p)
        stall = dog.check(t + t10 / 10, frozen, RUNNING)
        if stall:
            break
    assert stall is not None and stall.nodes == ("controller",)
    assert f"u({p - 1})" in stall.message and "no progress for 2 s" in stall.message


def test_a_stopped_process_is_named_before_the_ring_analysis() -> None:
    dog = Watchdog(GROUPS, timeout_s=1.0, started_at=0.0)
    assert dog.check(0.1, beats(1, 5, 5, 5, 5), RUNNING) is None
    states = {**RUNNING, "attacker": "T"}
    stall = None
    for i in range(2, 30):
        stall = dog.check(i / 10, beats(1, 5, 5, 5, 5), states)
        if stall:
            break
    assert stall is not None and stall.nodes == ("attacker",) and "stopped" in stall.message


def test_a_recorder_frozen_alone_is_named_while_the_loop_runs() -> None:
    dog = Watchdog(GROUPS, timeout_s=1.0, started_at=0.0)
    stall = None
    for i in range(1, 40):
        stall = dog.check(i / 10, beats(i, 10 * i, 10 * i, 10 * i, 7), RUNNING)
        if stall:
            break
    assert stall is not None and stall.nodes == ("recorder",)


def test_start_up_without_announcements_says_who_is_missing() -> None:
    dog = Watchdog(GROUPS, timeout_s=1.0, started_at=0.0, start_timeout_s=3.0)
    stall = None
    for i in range(1, 60):
        b = beats(i, 0, 0, 0, 0, announced=False)
        b["plant"]["nodes"]["plant"]["announced"] = True
        stall = dog.check(i / 10, b, RUNNING)
        if stall:
            break
    assert stall is not None and abs(i / 10 - 3.1) < 0.15, i  # the start-up limit, not timeout_s
    assert "start-up made no progress for 3 s" in stall.message
    assert set(stall.nodes) == {"attacker", "controller", "recorder"}
    assert "endpoints not matched" in stall.message


def test_waiting_nodes_get_a_fresh_clock_when_step_zero_is_out() -> None:
    dog = Watchdog(GROUPS, timeout_s=1.0, started_at=0.0, start_timeout_s=10.0)
    for i in range(1, 50):  # a 5 s start-up: nobody's progress changes
        assert dog.check(i / 10, beats(i, 0, 0, 0, 0), RUNNING) is None
    assert dog.check(5.0, beats(60, 1, 0, 0, 0), RUNNING) is None  # x(0) published
    assert dog.check(5.5, beats(61, 1, 1, 1, 1), RUNNING) is None


def test_real_time_names_the_frozen_node_while_the_plant_keeps_stepping() -> None:
    dog = Watchdog(GROUPS, timeout_s=0.5, realtime=True, started_at=0.0)
    stall = None
    for i in range(1, 40):
        stall = dog.check(i / 10, beats(i, 10 * i, 10 * i, 42, 10 * i), RUNNING)
        if stall:
            break
    assert stall is not None and stall.nodes == ("controller",)
