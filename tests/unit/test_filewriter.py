"""The recorder's writer process (rsw_bringup.filewriter): the same file as the inline writer, and its faults.

Real processes, no ROS: the writer process is `python -m rsw_bringup.filewriter`, as the
--in-process recorder starts it.
"""

from __future__ import annotations

import os
import random
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from rsw_bringup.filewriter import InlineWriter, ProcessWriter, WriterError

CHUNK = 16 * 1024


def _feed(w: InlineWriter | ProcessWriter, messages: int, seed: int = 7) -> None:
    """What a recorder does: metadata, schemas and channels as topics appear, messages, flushes."""
    rnd = random.Random(seed)
    w.add_metadata("rsw_run", {"run_id": "abc"})
    s1 = w.register_schema(name="rsw_msgs/msg/PlantState", encoding="ros2msg", data=b"float64[] x")
    c1 = w.register_channel(topic="/rsw/plant/state", message_encoding="cdr", schema_id=s1,
                            metadata={"offered_qos_profiles": "- history: keep_all"})
    c2 = c3 = 0
    for i in range(messages):
        if i == 300:
            s2 = w.register_schema(name="rsw_msgs/msg/ControlInput", encoding="ros2msg", data=b"float64[] u")
            c2 = w.register_channel(topic="/rsw/plant/control", message_encoding="cdr", schema_id=s2, metadata={})
            c3 = w.register_channel(topic="/rsw/plant/control", message_encoding="cdr", schema_id=s2,
                                    metadata={"rsw_origin": "foreign"})
        ch = c1 if not c2 or i % 3 == 0 else (c2 if i % 7 else c3)
        w.add_message(ch, i * 100_000_000, rnd.randbytes(rnd.randint(4, 600)), i * 100_000_000, i)
        if i % 2_000 == 0:
            w.flush()
    w.add_metadata("rsw_result", {"complete": "true"})


def _write(cls: type[InlineWriter] | type[ProcessWriter], path: Path, messages: int) -> None:
    with open(path, "wb") as f:
        w = cls(f, CHUNK)
        try:
            _feed(w, messages)
            w.finish()
        finally:
            w.abort()


def _gone(pid: int, within_s: float = 5.0) -> bool:
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[-1].split()[0]
        except OSError:
            return True
        if state == "Z":
            return True
        time.sleep(0.02)
    return False


def test_the_writer_process_writes_the_inline_writers_file_byte_for_byte(tmp_path: Path) -> None:
    _write(InlineWriter, tmp_path / "inline.mcap", 12_000)
    _write(ProcessWriter, tmp_path / "process.mcap", 12_000)
    a, b = (tmp_path / "inline.mcap").read_bytes(), (tmp_path / "process.mcap").read_bytes()
    assert len(a) > 20 * CHUNK, "several chunks"
    assert a == b
    with open(tmp_path / "process.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == 12_000
        assert [m.name for m in reader.iter_metadata()] == ["rsw_run", "rsw_result"]


def test_a_killed_writer_process_fails_the_next_call_with_its_exit(tmp_path: Path) -> None:
    with open(tmp_path / "x.mcap", "wb") as f:
        w = ProcessWriter(f, CHUNK)
        _feed(w, 1_000)
        w.flush()
        os.kill(w.pid, signal.SIGKILL)
        assert _gone(w.pid)
        with pytest.raises(WriterError, match=rf"writer process \(pid {w.pid}\) exited with signal 9"):
            for i in range(100_000):  # the first write after its death, or the flush, finds the pipe broken
                w.add_message(1, i, b"\x00\x01\x00\x00" + bytes(100), i, i)
            w.flush()
        with pytest.raises(WriterError):  # and every call after it
            w.finish()
        w.abort()


def test_a_stopped_writer_process_fails_the_call_that_waits_for_it(tmp_path: Path) -> None:
    with open(tmp_path / "x.mcap", "wb") as f:
        w = ProcessWriter(f, CHUNK, timeout_s=0.5)
        _feed(w, 500)
        w.flush()
        os.kill(w.pid, signal.SIGSTOP)
        start = time.monotonic()
        with pytest.raises(WriterError, match=r"took no data for 0.5 s"):
            for i in range(1_000_000):  # until the pipe is full
                w.add_message(1, i, bytes(400), i, i)
        assert time.monotonic() - start < 30
        assert _gone(w.pid), "a stopped writer process is ended, not left behind"
        w.abort()


def test_a_failed_write_is_reported_with_the_writer_processs_reason(tmp_path: Path) -> None:
    """RLIMIT_FSIZE stands in for a full disk: the write fails with EFBIG (Python ignores SIGXFSZ)."""
    with open(tmp_path / "x.mcap", "wb") as f:
        w = ProcessWriter(f, CHUNK)
        resource.prlimit(w.pid, resource.RLIMIT_FSIZE, (64 * 1024, resource.RLIM_INFINITY))
        with pytest.raises(WriterError, match=r"the MCAP writer process failed: \[Errno 27\] File too large"):
            _feed(w, 20_000)
            w.finish()
        assert _gone(w.pid)
        w.abort()
    assert 0 < (tmp_path / "x.mcap").stat().st_size <= 64 * 1024


def test_the_writer_process_dies_with_the_recorders_process(tmp_path: Path) -> None:
    code = ("import sys, time\n"
            "from rsw_bringup.filewriter import ProcessWriter\n"
            f"w = ProcessWriter(open({str(tmp_path / 'x.mcap')!r}, 'wb'), 1024)\n"
            "w.flush()\n"
            "print(w.pid, flush=True)\n"
            "time.sleep(60)\n")
    parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert parent.stdout is not None
        child = int(parent.stdout.readline())
        deadline = time.monotonic() + 30
        while not (tmp_path / "x.mcap").stat().st_size and time.monotonic() < deadline:
            time.sleep(0.01)  # its header is on disk once it has flushed: it is past its start-up (die_with)
        assert (tmp_path / "x.mcap").stat().st_size
        os.kill(child, signal.SIGSTOP)  # even a stopped one
        parent.kill()
        parent.wait()
        assert _gone(child), "the writer process outlived the recorder's process"
    finally:
        parent.kill()


def test_a_closed_pipe_without_a_finish_leaves_a_finalized_file(tmp_path: Path) -> None:
    """What the writer process does if its recorder goes without a word (and the kernel kept it alive)."""
    path = tmp_path / "x.mcap"
    with open(path, "wb") as f:
        w = ProcessWriter(f, CHUNK)
        _feed(w, 3_000)
        w.flush()
        os.close(w._fd)  # the recorder's end of the pipe, as its exit would close it
        w._fd = -1
        assert w._proc.wait(timeout=30) == 0
        w.abort()
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == 3_000


def test_the_writer_process_checks_the_ids_the_recorder_handed_out(tmp_path: Path) -> None:
    """Ids are given before the writer process sees the call; a mismatch stops it with a reason."""
    with open(tmp_path / "x.mcap", "wb") as f:
        w = ProcessWriter(f, CHUNK)
        w._schemas = 5  # as if the two sides had counted differently
        w.register_schema(name="a/msg/B", encoding="ros2msg", data=b"int8 b")
        with pytest.raises(WriterError, match=r"schema id 1, the recorder expected 6"):
            w.finish()
        w.abort()
