"""The loop's own messages: rosbags dataclasses, encoded and decoded by rosbags' generated CDR code.

Why not rclpy's typed messages on the loop's path: rclpy's serialize_message leaves CDR alignment
padding uninitialized, so an own message needed a Python walk to zero it (files must be
reproducible byte for byte, and the origin tag covers the bytes), and its deserialize builds the
message through per-field Python setters. A hop's encode (message, CDR, padding) took 13.0 µs and
its decode 14.1 µs here; rosbags' code (the typestore generates one function per type) writes
zeroed padding by construction: 6.2 and 6.0 µs (issue 15, docs/SPEED.md). The bytes are the ones
rclpy and Fast DDS give for the same contents (tests/unit/test_codec.py compares them with
mcap-ros2-support's independent encoder and decodes them with rclpy).

The endpoints stay rclpy's (the rosidl types name the topics' types on the graph); what a node
hands `LoopNode.send` is a message of this module, published as its serialized bytes. Decoded
primitive arrays (`x`, `u`, ...) are read-only numpy views of the received bytes.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from ament_index_python.packages import get_package_share_directory
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from rsw_graph import topics

PACKAGE = "rsw_msgs"
BASE_TYPES = ("builtin_interfaces/msg/Time", "std_msgs/msg/Header",  # what the rsw types use
              "rosgraph_msgs/msg/Clock")  # the plant's /clock, one per step


def _msg_file(type_name: str) -> Path:
    pkg, _, name = type_name.partition("/msg/")
    return Path(get_package_share_directory(pkg)) / "msg" / f"{name}.msg"


def _store() -> Any:
    """The rsw_msgs types and the two they use, read from the .msg files rosidl installed (one source).

    An empty store, not rosbags' whole Jazzy one (0.11 s more at every node's start); each type's
    code is generated here, not at its first message (7.6 ms, a missed real-time period).
    """
    store = get_typestore(Stores.EMPTY)
    own = sorted(_msg_file(f"{PACKAGE}/msg/X").parent.glob("*.msg"))
    names = [*BASE_TYPES, *(f"{PACKAGE}/msg/{p.stem}" for p in own)]
    found: dict[str, Any] = {}
    for name in names:
        found.update(get_types_from_msg(_msg_file(name).read_text(), name))
    store.register(found)
    for name in names:
        store.get_msgdef(name)
    return store


STORE = _store()
Time: Any = STORE.types["builtin_interfaces/msg/Time"]
Header: Any = STORE.types["std_msgs/msg/Header"]
Clock: Any = STORE.types["rosgraph_msgs/msg/Clock"]
PlantState: Any = STORE.types["rsw_msgs/msg/PlantState"]
ControlInput: Any = STORE.types["rsw_msgs/msg/ControlInput"]
AttackEvent: Any = STORE.types["rsw_msgs/msg/AttackEvent"]
PlantStep: Any = STORE.types["rsw_msgs/msg/PlantStep"]
MonitorStatus: Any = STORE.types["rsw_msgs/msg/MonitorStatus"]
MonitorAlarm: Any = STORE.types["rsw_msgs/msg/MonitorAlarm"]
DetectorStatus: Any = STORE.types["rsw_msgs/msg/DetectorStatus"]

_last_header: list[Any] = [None, None, None]  # (k, dt_ns, Header) of the latest call


def header(k: int, dt_ns: int) -> Any:
    """Header with stamp = simulated time k * sample_time and frame_id "rsw" (as rsw_graph.base.stamp).

    A step's messages share one Header object (messages are never changed once built: readers in the
    process get them as sent, rsw_graph.local): the latest one is handed out again for the same k.
    """
    last = _last_header
    if last[0] == k and last[1] == dt_ns:
        return last[2]
    t = k * dt_ns
    head = Header(stamp=Time(sec=t // 1_000_000_000, nanosec=t % 1_000_000_000), frame_id=topics.FRAME_ID)
    last[0], last[1], last[2] = k, dt_ns, head
    return head


def f64(values: Any) -> np.ndarray:
    """A float64[] field's value: a read-only copy, float64 and contiguous.

    rosbags writes the array's own bytes, so dtype and layout are fixed here; the copy is what a
    reader in the same process gets (rsw_graph.local), so the sender cannot change it afterwards
    and the reader cannot change it at all, as with bytes received over DDS.
    """
    out = np.array(values, dtype=np.float64)
    out.setflags(write=False)
    return out


def all_finite(values: Any) -> bool:
    """Every entry of a float64[] field is finite: on a Python list, since iterating a small numpy
    array makes a numpy scalar per entry (1.3 µs against 0.4 µs for two entries here, issue 15)."""
    return all(map(math.isfinite, values.tolist() if hasattr(values, "tolist") else values))


def is_message(msg: object) -> bool:
    """True for a message of this module (rclpy's messages have no __msgtype__)."""
    return hasattr(msg, "__msgtype__")


def has_header(msg: object) -> bool:
    """A message with a std_msgs/Header, where the origin tag lives (rsw_graph.origin); /clock has none."""
    return hasattr(msg, "header")


_WRITERS: dict[str, tuple[Callable[..., int], Callable[..., int]]] = {}


def encode(msg: Any) -> bytes:
    """The message's CDR (little endian), padding zeroed, padded to 4 bytes as DDS sends it.

    What STORE.serialize_cdr does, with its per-call type lookup and two copies left out (a fifth
    of an in-process step was encoding, issue 15): the type's generated size and write functions,
    into one zeroed buffer that already has the trailing padding.
    """
    name = msg.__msgtype__
    fns = _WRITERS.get(name)
    if fns is None:
        msgdef = STORE.get_msgdef(name)
        fns = _WRITERS[name] = (msgdef.getsize_cdr, msgdef.serialize_cdr_le)
    size = 4 + fns[0](0, msg, STORE)
    raw = bytearray(size + (-size % 4))
    raw[1] = 1  # the encapsulation header: CDR, little endian
    fns[1](memoryview(raw)[4:], 0, msg, STORE)
    return bytes(raw)


def type_name(cls: type) -> str:
    """'rsw_msgs/msg/PlantState' for rclpy's rsw_msgs.msg.PlantState (module rsw_msgs.msg._plant_state)."""
    return f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"


@cache
def decoder(cls: type) -> Callable[[bytes], Any]:
    """CDR bytes of rclpy type `cls` -> this module's message; raises on bytes that are no such message."""
    name = type_name(cls)
    STORE.get_msgdef(name)  # KeyError now, not at the first message, for a type the store lacks
    deserialize = STORE.deserialize_cdr

    def decode(data: bytes) -> Any:
        return deserialize(data, name)

    return decode
