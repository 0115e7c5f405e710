"""Decode recorded runs with the two independent readers (rosbags, mcap-ros2-support)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

FIELDS = {
    "/rsw/plant/state": ("k", "x", "mode", "strategy"),
    "/rsw/plant/sensor": ("k", "x", "mode", "strategy"),
    "/rsw/controller/measurement": ("k", "x", "mode", "strategy"),
    "/rsw/plant/control": ("k", "u", "controller_mode", "held"),
    "/rsw/attacker/events": ("k", "deception", "dos", "x_a"),
    "/rsw/monitor/status": ("k", "verdict", "residual", "slots", "lost", "dos_rate", "dos_low", "dos_high",
                            "dos_window_rate", "dos_window_low", "dos_window_high", "tested", "flagged",
                            "deception_rate", "deception_low", "deception_high", "deception_window_rate",
                            "deception_window_low", "deception_window_high", "beyond_bound", "alarm",
                            "window_slots", "window_tested"),
    "/rsw/monitor/alarm": ("k", "kind", "raised", "estimate", "low", "high", "design"),
    "/rsw/detector/status": ("k", "tested", "z", "statistic", "defined", "alarm", "threshold"),
}


def _plain(msg: Any, topic: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in FIELDS[topic]:
        v = getattr(msg, f)
        out[f] = [float(e) for e in v] if isinstance(v, (list, tuple, np.ndarray)) else v
        if isinstance(out[f], (bool, np.bool_)):
            out[f] = bool(out[f])
        elif isinstance(out[f], (int, np.integer)):
            out[f] = int(out[f])
    out["stamp"] = (int(msg.header.stamp.sec), int(msg.header.stamp.nanosec))
    out["frame_id"] = str(msg.header.frame_id)
    return out


def read_rosbags(path: Path) -> dict[str, list[dict[str, Any]]]:
    out: dict[str, list[dict[str, Any]]] = {t: [] for t in FIELDS}
    with AnyReader([path]) as reader:
        for conn, _t, raw in reader.messages():
            if conn.topic in FIELDS:
                out[conn.topic].append(_plain(reader.deserialize(raw, conn.msgtype), conn.topic))
    return out


def read_mcap_ros2(path: Path) -> tuple[dict[str, list[dict[str, Any]]], dict[str, dict[str, str]], Any]:
    out: dict[str, list[dict[str, Any]]] = {t: [] for t in FIELDS}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _s, channel, _m, decoded in reader.iter_decoded_messages(log_time_order=False):
            if channel.topic in FIELDS:
                row = _plain(decoded, channel.topic)
                row["origin"] = channel.metadata.get("rsw_origin", "own")  # the recorder's mark (rsw_graph.origin)
                out[channel.topic].append(row)
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        summary = reader.get_summary()
    return out, meta, summary


def raw_by_topic(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    """(log time, CDR bytes) of every message by topic, in file order: what two recordings must share."""
    out: dict[str, list[tuple[int, bytes]]] = {}
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append((message.log_time, message.data))
    return out
