"""Where the recorder's MCAP records are built: in its own process, or in a writer process beside it.

mcap's Writer is pure Python: about 10 µs a message in the loop, 29 % of an --in-process step
(issue 15). In that layout the loop runs on one core and the second one idles, so there the
recorder hands its records to `python -m rsw_bringup.filewriter` down a pipe, in batches, and that
process calls the same Writer with the same arguments in the same order: the file is byte for
byte the one the inline writer makes (tests/unit/test_filewriter.py). The process layout keeps
the inline writer: its four processes already use both cores.

Faults (docs/FAULTS.md). The writer process dies with the recorder's (PR_SET_PDEATHSIG), which
leaves the file cut at its last whole chunk, as a killed recorder does. A writer process that
exits, fails a write (a full disk) or takes no data for `timeout_s` makes the recorder's next call
raise WriterError, an OSError like any failed write of the file, naming what happened.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import pickle
import select
import signal
import struct
import subprocess
import sys
import termios
import time
from typing import IO, Any

from mcap.writer import CompressionType, Writer

from rsw_bringup.lifetime import die_with

PROFILE = "ros2"
LIBRARY = "rsw recorder"
BATCH = 256  # messages per pipe write (one pickle): about 0.6 µs a message to hand over, not 10 to write
TIMEOUT_S = 5.0  # a writer process that takes nothing for this long has failed (the loop's stall limit is 10 s)
FINISH_TIMEOUT_S = 60.0  # for the writer process to write what is queued, the summary, and fsync
PIPE_BYTES = 1 << 20  # asked of the kernel for the pipe (unprivileged limit); the default is 64 KiB
READ_AHEAD_BYTES = 64 * 1024  # at most what the writer process holds read but not yet in its chunk
_F_SETPIPE_SZ = 1031
_FRAME = struct.Struct("<I")


class WriterError(OSError):
    """The writer process cannot take the file's records: it exited, failed a write or hangs."""


class InlineWriter:
    """mcap's Writer on the recorder's open file, in the recorder's process."""

    def __init__(self, file: IO[bytes], chunk_size: int) -> None:
        self._file = file
        w = Writer(file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        w.start(profile=PROFILE, library=LIBRARY)
        self.add_metadata = w.add_metadata
        self.add_message = w.add_message  # (channel_id, log_time, data, publish_time, sequence)
        self._w = w

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        return self._w.register_schema(name=name, encoding=encoding, data=data)

    def register_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str]) -> int:
        return self._w.register_channel(topic=topic, message_encoding=message_encoding, schema_id=schema_id,
                                        metadata=metadata)

    def flush(self) -> None:
        self._file.flush()

    def finish(self) -> None:
        """Summary and footer, then on disk (fsync)."""
        self._w.finish()
        self._file.flush()
        os.fsync(self._file.fileno())

    def written(self) -> int:
        """Bytes of the file so far."""
        return self._file.tell()

    def in_flight(self) -> int:
        """Bytes handed over but not yet in the file (beyond the chunk being built): none here."""
        return 0

    def abort(self) -> None:
        """Give up the file as it is (its complete chunks are on disk)."""


class ProcessWriter:
    """The same calls as InlineWriter, carried out by a writer process on the same open file.

    Schema and channel ids are the ones mcap's Writer will give (1, 2, ... in order of
    registration); the writer process checks that they are.
    """

    def __init__(self, file: IO[bytes], chunk_size: int, timeout_s: float = TIMEOUT_S) -> None:
        self._file = file
        self._timeout_s = timeout_s
        self._pending: list[tuple[Any, ...]] = []
        self._unsent = 0
        self._schemas = 0
        self._channels = 0
        self._error: WriterError | None = None
        self._done = False
        read_fd, self._fd = os.pipe()
        try:
            with contextlib.suppress(OSError):
                fcntl.fcntl(self._fd, _F_SETPIPE_SZ, PIPE_BYTES)
            self._proc = subprocess.Popen(
                [sys.executable, "-m", __name__, str(file.fileno()), str(chunk_size), str(os.getpid())],
                stdin=read_fd, stdout=subprocess.PIPE, pass_fds=(file.fileno(),))
        except BaseException:
            os.close(self._fd)
            raise
        finally:
            os.close(read_fd)
        os.set_blocking(self._fd, False)
        self.pid = self._proc.pid

    # ------------------------------------------------------------ the calls

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._pending.append(("metadata", name, data))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        self._schemas += 1
        self._pending.append(("schema", self._schemas, name, encoding, data))
        return self._schemas

    def register_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str]) -> int:
        self._channels += 1
        self._pending.append(("channel", self._channels, topic, message_encoding, schema_id, metadata))
        return self._channels

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0) -> None:
        pending = self._pending
        pending.append((channel_id, log_time, data, publish_time, sequence))
        self._unsent += len(data)
        if len(pending) >= BATCH:
            self._send()

    def flush(self) -> None:
        """Hand over what is queued and have the writer process flush the file (a killed run keeps its chunks)."""
        self._pending.append(("flush",))
        self._send()

    def finish(self) -> None:
        """Summary, footer and fsync by the writer process; returns once it has exited, having done so."""
        self._pending.append(("finish",))
        self._send()
        os.close(self._fd)
        self._fd = -1
        out = self._proc.stdout
        assert out is not None
        ready = select.select([out], [], [], FINISH_TIMEOUT_S)[0]
        said = out.readline().decode(errors="replace").strip() if ready else ""
        try:
            code = self._proc.wait(timeout=FINISH_TIMEOUT_S if ready else 0.1)
        except subprocess.TimeoutExpired:
            code = None
        if said == "ok" and code == 0:
            self._done = True
            return
        late = f"the MCAP writer process (pid {self.pid}) did not finish the file within {FINISH_TIMEOUT_S:.0f} s"
        raise self._failed(late if code is None else "", said=said)

    def written(self) -> int:
        return os.fstat(self._file.fileno()).st_size

    def in_flight(self) -> int:
        """Handed over but not yet in the writer's chunk: what the pipe holds, what the writer process may
        have read ahead, and the batch being gathered (uncompressed, so an upper bound)."""
        queued = 0
        if self._fd >= 0:
            with contextlib.suppress(OSError):
                queued = struct.unpack("i", fcntl.ioctl(self._fd, termios.FIONREAD, b"\0\0\0\0"))[0]
        return queued + READ_AHEAD_BYTES + self._unsent

    def abort(self) -> None:
        """End the writer process if it still runs (the file keeps what it wrote); safe to call again."""
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1
        if self._proc.poll() is None:
            self._proc.kill()
        with contextlib.suppress(subprocess.TimeoutExpired):
            self._proc.wait(timeout=5.0)
        if self._proc.stdout is not None:
            self._proc.stdout.close()

    # ------------------------------------------------------------ the pipe

    def _send(self) -> None:
        if self._error is not None:
            raise self._error
        if self._done or self._fd < 0:
            raise WriterError("the MCAP writer process has finished the file")
        body = pickle.dumps(self._pending, protocol=pickle.HIGHEST_PROTOCOL)
        self._pending = []
        self._unsent = 0
        view = memoryview(_FRAME.pack(len(body)) + body)
        deadline = time.monotonic() + self._timeout_s
        while view:
            try:
                n = os.write(self._fd, view)
            except BlockingIOError:
                left = deadline - time.monotonic()
                if left <= 0 or not select.select([], [self._fd], [], left)[1]:
                    raise self._failed(f"the MCAP writer process (pid {self.pid}) took no data for "
                                       f"{self._timeout_s:g} s") from None
                continue
            except BrokenPipeError:
                raise self._failed("") from None
            view = view[n:]
            deadline = time.monotonic() + self._timeout_s  # it takes data: it is alive

    def _failed(self, why: str, said: str = "") -> WriterError:
        """Stop the writer process and say why it failed: its own reason if it gave one, else `why` or its exit."""
        if self._proc.poll() is None and not why:
            with contextlib.suppress(subprocess.TimeoutExpired):
                self._proc.wait(timeout=1.0)  # a broken pipe: it is exiting; let it say why
        out = self._proc.stdout
        if not said and self._proc.poll() is not None and out is not None and not out.closed:
            with contextlib.suppress(OSError, ValueError):
                said = out.read().decode(errors="replace").strip()
        self.abort()
        code = self._proc.returncode
        if said:
            why = f"the MCAP writer process failed: {said}"
        elif not why:
            how = f"signal {-code}" if code is not None and code < 0 else f"code {code}"
            why = f"the MCAP writer process (pid {self.pid}) exited with {how}"
        self._error = WriterError(why)
        return self._error


# ---------------------------------------------------------------- the writer process


def _serve(fd: int, chunk_size: int, parent: int) -> int:
    """Carry out the recorder's calls from stdin on file descriptor `fd`; on a failure, say why on stdout."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the recorder decides when the file ends
    die_with(parent)
    inp, out = sys.stdin.buffer, sys.stdout.buffer
    try:
        with os.fdopen(fd, "wb") as f:
            w = InlineWriter(f, chunk_size)
            add = w.add_message
            schemas = channels = 0
            while True:
                head = inp.read(_FRAME.size)
                size = _FRAME.unpack(head)[0] if len(head) == _FRAME.size else 0
                body = inp.read(size) if size else b""
                if not size or len(body) < size:  # the recorder closed the pipe without a finish: keep what came
                    w.finish()
                    return 0
                for op in pickle.loads(body):
                    kind = op[0]
                    if kind.__class__ is int:
                        add(*op)
                    elif kind == "schema":
                        schemas = w.register_schema(*op[2:])
                        if schemas != op[1]:
                            raise RuntimeError(f"schema id {schemas}, the recorder expected {op[1]}")
                    elif kind == "channel":
                        channels = w.register_channel(*op[2:])
                        if channels != op[1]:
                            raise RuntimeError(f"channel id {channels}, the recorder expected {op[1]}")
                    elif kind == "metadata":
                        w.add_metadata(op[1], op[2])
                    elif kind == "flush":
                        w.flush()
                    elif kind == "finish":
                        w.finish()
                        out.write(b"ok\n")
                        out.flush()
                        return 0
                    else:
                        raise RuntimeError(f"unknown call {kind!r}")
    except Exception as exc:
        said = str(exc) if isinstance(exc, OSError) else f"{type(exc).__name__}: {exc}"
        print(f"rsw filewriter: error: {said}", file=sys.stderr, flush=True)
        with contextlib.suppress(OSError):
            out.write(said.encode() + b"\n")
            out.flush()
        return 1


if __name__ == "__main__":
    sys.exit(_serve(int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])))
