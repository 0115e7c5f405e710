"""rsw_bringup.recorder's module-level helpers: the CDR peeks it does without decoding, and free_bytes.

The CDR inputs are what rclpy's serializer makes of real rsw_msgs messages, so a change of the wire
layout (a field before k, a type that no longer starts with a Header) fails here, not in a graph run.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import pytest
from rclpy.serialization import serialize_message

from rsw_bringup import recorder
from rsw_graph import topics
from rsw_msgs.msg import ControlInput, MonitorAlarm, MonitorStatus, PlantState

RSW_TYPES = sorted(t for t in recorder.MSG_CLASSES if t.startswith("rsw_msgs/"))


def _plant_state(frame_id: str = "rsw", k: int = 0, sec: int = 0, nanosec: int = 0) -> bytes:
    m = PlantState(k=k, x=[1.5, -2.0], mode=2, strategy=1)
    m.header.frame_id = frame_id
    m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec
    return bytes(serialize_message(m))


@pytest.mark.parametrize("frame_id", ["", "r", "rs", "rsw", "abcd", "abcdefg", "abcdefgh", "x" * 37])
def test_every_field_is_found_whatever_the_frame_id_length(frame_id: str) -> None:
    """The padding before k depends on the frame_id's length modulo 8: every residue is covered."""
    data = _plant_state(frame_id, k=123_456, sec=7, nanosec=250)
    assert recorder.cdr_step_index(data) == 123_456
    assert recorder.cdr_stamp_ns(data) == 7_000_000_250
    assert recorder.cdr_frame_id(data) == frame_id.encode()


@pytest.mark.parametrize("k", [0, 1, 2**32, 2**63, 2**64 - 1])
def test_step_index_is_read_as_an_unsigned_64_bit_value(k: int) -> None:
    assert recorder.cdr_step_index(_plant_state(k=k)) == k


@pytest.mark.parametrize(("sec", "nanosec", "ns"), [
    (0, 0, 0),
    (-1, 0, -1_000_000_000),
    (-5, 999_999_999, -4_000_000_001),  # builtin_interfaces/Time: nanosec is added to a negative sec
    (2**31 - 1, 999_999_999, (2**31 - 1) * 1_000_000_000 + 999_999_999),
    (-2**31, 0, -2**31 * 1_000_000_000),
    (0, 2**32 - 1, 2**32 - 1),  # nanosec is unsigned
])
def test_stamp_keeps_sign_of_sec_and_width_of_nanosec(sec: int, nanosec: int, ns: int) -> None:
    assert recorder.cdr_stamp_ns(_plant_state(sec=sec, nanosec=nanosec)) == ns


@pytest.mark.parametrize("type_name", RSW_TYPES)
def test_every_recorded_rsw_type_has_header_then_k(type_name: str) -> None:
    """The recorder counts steps of every rsw type with cdr_step_index: each must start Header, uint64 k."""
    m = recorder.MSG_CLASSES[type_name]()
    m.header.frame_id = topics.FRAME_ID
    m.header.stamp.sec, m.header.stamp.nanosec = 3, 40
    m.k = 2**40 + 9
    data = bytes(serialize_message(m))
    assert (recorder.cdr_step_index(data), recorder.cdr_stamp_ns(data), recorder.cdr_frame_id(data)) == (
        2**40 + 9, 3_000_000_040, topics.FRAME_ID.encode())


def test_frame_id_is_what_the_loop_stamps() -> None:
    """_log_time takes a message's stamp as simulated time only when its frame_id is topics.FRAME_ID."""
    m = ControlInput(k=4, u=[0.25])
    m.header.frame_id = topics.FRAME_ID
    assert recorder.cdr_frame_id(bytes(serialize_message(m))) == topics.FRAME_ID.encode()
    m.header.frame_id = topics.FRAME_ID + "x"
    assert recorder.cdr_frame_id(bytes(serialize_message(m))) != topics.FRAME_ID.encode()


@pytest.mark.parametrize(("frame_id", "pad"), [(b"rsw", 0), (b"rswxy", 6)])
def test_big_endian_encapsulation_is_read_big_endian(frame_id: bytes, pad: int) -> None:
    """CDR_BE (encapsulation 00 00): hand-built, as rclpy on x86 writes only little endian."""
    s = frame_id + b"\0"
    body = (-3).to_bytes(4, "big", signed=True) + (17).to_bytes(4, "big") + len(s).to_bytes(4, "big") + s
    data = b"\x00\x00\x00\x00" + body + b"\0" * pad + (2**33 + 5).to_bytes(8, "big")  # k: 8-aligned after byte 4
    assert recorder.cdr_step_index(data) == 2**33 + 5
    assert recorder.cdr_stamp_ns(data) == -3_000_000_000 + 17
    assert recorder.cdr_frame_id(data) == frame_id


@pytest.mark.parametrize("data", [b"", b"\x00"])
def test_a_buffer_without_an_encapsulation_raises_what_the_recorder_catches(data: bytes) -> None:
    """_record and _accept catch IndexError and ValueError around these peeks."""
    for peek in (recorder.cdr_step_index, recorder.cdr_stamp_ns, recorder.cdr_frame_id):
        with pytest.raises(IndexError):
            peek(data)


def test_a_truncated_message_is_refused_not_read_as_zeros() -> None:
    """The first 16 bytes of a PlantState used to give k = 0, so a cut message counted as step 0."""
    msg = PlantState(k=41, x=[1.0, 2.0], mode=1)
    msg.header.frame_id = "rsw"
    data = serialize_message(msg)
    # Bytes each peek needs: the stamp ends at 12, frame_id "rsw\0" at 20, k (8-aligned after the
    # 4-byte encapsulation, so at 20) at 28.
    needs = {recorder.cdr_stamp_ns: 12, recorder.cdr_frame_id: 20, recorder.cdr_step_index: 28}
    for cut in range(2, 29):
        for peek, need in needs.items():
            if cut < need:
                with pytest.raises(ValueError, match="cut short"):
                    peek(data[:cut])
            else:
                peek(data[:cut])
    assert recorder.cdr_step_index(data[:28]) == 41


@pytest.mark.parametrize("frame_id", ["", "r", "rsw", "abcd", "abcdefgh", "x" * 37])
def test_alarm_bits_and_alarm_kind_are_found_past_k(frame_id: str) -> None:
    """The recorder counts the alarms a run owes from each status's alarm bits, and tells alarms apart by
    kind: both read at fixed offsets past k, checked on rclpy's own bytes with every other field set."""
    st = MonitorStatus(k=9, verdict=3, residual=0.5, slots=11, lost=2, dos_rate=0.1, dos_low=0.01, dos_high=0.3,
                       dos_window_rate=0.2, dos_window_low=0.02, dos_window_high=0.4, tested=7, flagged=1,
                       deception_rate=0.14, deception_low=0.05, deception_high=0.5, deception_window_rate=0.1,
                       deception_window_low=0.03, deception_window_high=0.6, beyond_bound=3, alarm=5,
                       window_slots=200, window_tested=150)
    al = MonitorAlarm(k=9, kind=4, raised=True, estimate=0.2, low=0.1, high=0.3, design=0.05)
    for m, at, want in ((st, recorder.STATUS_ALARM_AT, 5), (al, recorder.ALARM_KIND_AT, 4)):
        m.header.frame_id = frame_id
        data = bytes(serialize_message(m))
        assert recorder.cdr_u8_after_k(data, at) == want
        cut = next(n for n in range(len(data)) if recorder.cdr_u8_after_k(data[:n + 1], at) == want)
        assert recorder.cdr_u8_after_k(data[:cut], at) == -1  # a cut message has no such byte


def _peeks_one_by_one(data: bytes) -> tuple[int, bool | None, int]:
    """What the recorder read with the three helpers, each failure as its fallback (0, None, -1)."""
    out: list[object] = []
    for peek, fallback in ((recorder.cdr_stamp_ns, 0), (recorder.cdr_frame_id, None), (recorder.cdr_step_index, -1)):
        try:
            v = peek(data)
            out.append(v == topics.FRAME_ID.encode() if peek is recorder.cdr_frame_id else v)
        except (IndexError, ValueError):
            out.append(fallback)
    return out[0], out[1], out[2]  # type: ignore[return-value]


def _samples() -> list[bytes]:
    s = b"rswxy\0"
    big = (b"\x00\x00\x00\x00" + (-3).to_bytes(4, "big", signed=True) + (17).to_bytes(4, "big")
           + len(s).to_bytes(4, "big") + s + b"\0" * 6 + (2**33 + 5).to_bytes(8, "big"))
    out = [big, *(_plant_state(f, k=2**40 + 3, sec=-5, nanosec=9) for f in ("", "r", "rsw", "abcdefgh", "x" * 37))]
    for type_name in RSW_TYPES:
        m = recorder.MSG_CLASSES[type_name]()
        m.header.frame_id = topics.FRAME_ID
        m.k = 77
        out.append(bytes(serialize_message(m)))
    return out


def test_one_pass_peek_reads_what_the_three_helpers_read_at_every_cut() -> None:
    """cdr_peek (one parse per received message, issue 15) against the helpers it replaced on the receive
    path, on whole messages of every rsw type, little and big endian, and on every prefix of them."""
    for data in _samples():
        assert recorder.cdr_peek(data)[1] in (True, False)
        for cut in range(len(data) + 1):
            assert recorder.cdr_peek(data[:cut]) == _peeks_one_by_one(data[:cut]), (data, cut)


def test_free_bytes_is_the_file_systems_free_space_without_a_size_limit(tmp_path: Path) -> None:
    if resource.getrlimit(resource.RLIMIT_FSIZE)[0] != resource.RLIM_INFINITY:
        pytest.skip("this process runs with a file size limit")
    with tempfile.TemporaryFile(dir=tmp_path) as f:
        f.write(b"x" * 1000)
        before = os.fstatvfs(f.fileno())
        got = recorder.free_bytes(f, f.tell())
        after = os.fstatvfs(f.fileno())
    # The disk is shared: the free space may move between the looks, but got is one of its values.
    lo, hi = sorted((before.f_bavail * before.f_frsize, after.f_bavail * after.f_frsize))
    assert lo <= got <= hi


def test_free_bytes_is_capped_by_the_soft_file_size_limit(tmp_path: Path) -> None:
    """Under RLIMIT_FSIZE the room left is the limit minus what the file holds, as its writer counts it
    (lowered in a child process, so this test process never runs with a limit)."""
    script = textwrap.dedent(f"""
        import os, resource, sys
        from rsw_bringup.recorder import free_bytes
        soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
        resource.setrlimit(resource.RLIMIT_FSIZE, (1 << 20, hard))
        with open(os.path.join({str(tmp_path)!r}, "f.bin"), "wb") as f:
            f.write(b"x" * 1000)
            f.flush()
            at_1000 = free_bytes(f, f.tell())
            f.seek(0)
            at_0 = free_bytes(f, f.tell())
        print(at_1000, at_0)
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == [str((1 << 20) - 1000), str(1 << 20)]
