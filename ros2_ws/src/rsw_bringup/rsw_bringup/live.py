"""The live view of a run: the recorder's messages served over the Foxglove WebSocket protocol.

`rsw run --foxglove` has the recorder (which sees every message of the run) start a server of the
`foxglove-sdk` package (its maintained Rust server; no protocol code here) and advertise each
recorded topic with the schema the file records (ros2msg text, rsw_bringup.schemas) and CDR, so the
Foxglove app decodes the very bytes the MCAP file holds. Messages carry the file's log_time:
simulated time in lockstep, the wall clock in real time.

Never in the loop's way: `log` hands the bytes to the server's own threads and returns; each
client has a bounded queue whose oldest messages are dropped when it falls behind, so a slow,
late or vanishing client costs the run nothing and cannot stop it. Any error of the live view is
logged once and turns it off; the recording goes on unchanged.
"""

from __future__ import annotations

import errno
import socket
from collections.abc import Callable
from typing import Any

from rsw_bringup.schemas import schema_text

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
BACKLOG = 4096
"""Messages queued per client before its oldest are dropped (the SDK's default is 1024)."""


def port_problem(host: str, port: int) -> str:
    """Why (host, port) cannot be served, or '' when it can (checked before a run starts)."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        return f"cannot resolve host '{host}': {exc.strerror}"
    fam, _, _, _, addr = infos[0]
    with socket.socket(fam, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as servers bind: TIME_WAIT is no conflict
        try:
            s.bind(addr)
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                return f"{host}:{port} is already in use (another server, or another run's --foxglove)"
            return f"cannot listen on {host}:{port}: {exc.strerror}"
    return ""


class LiveView:
    """A Foxglove WebSocket server with one advertised channel per recorded topic."""

    def __init__(self, host: str, port: int, topics: dict[str, str], name: str = "rsw",
                 warn: Callable[[str], None] | None = None) -> None:
        import foxglove

        self._warn = warn or (lambda _m: None)
        self._ctx = foxglove.Context()  # our own: nothing else of the process logs into it
        self._channels: dict[str, Any] = {}
        for topic, type_name in topics.items():
            schema = foxglove.Schema(name=type_name, encoding="ros2msg", data=schema_text(type_name).encode())
            self._channels[topic] = foxglove.Channel(topic, schema=schema, message_encoding="cdr", context=self._ctx)
        self._server: Any = foxglove.start_server(name=name, host=host, port=port, context=self._ctx,
                                                  message_backlog_size=BACKLOG)
        self.port = int(self._server.port)
        self.on = True

    def log(self, topic: str, data: bytes, log_time: int) -> None:
        """Forward one recorded message (never raises: the run matters more than its viewers)."""
        if not self.on:
            return
        ch = self._channels.get(topic)
        if ch is None:
            return
        try:
            ch.log(data, log_time=log_time)
        except Exception as exc:  # the SDK failed: stop the live view, keep recording
            self.on = False
            self._warn(f"live view stopped: {exc}")

    def close(self) -> None:
        if self._server is not None:
            try:
                self._server.stop()
            except Exception as exc:
                self._warn(f"live view did not stop cleanly: {exc}")
            self._server = None
        self.on = False
