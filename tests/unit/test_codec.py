"""The loop's own messages (rsw_graph.codec) give the bytes ROS gives for the same contents (issue 15).

Two independent encoders must agree: rosbags' generated code (what the nodes send) and
mcap-ros2-support's dynamic encoder built from the schema text the recorder writes; rclpy must
decode the bytes to the same message, and the codec must decode what rclpy serializes.
"""

from __future__ import annotations

import math
import random
from typing import Any

import numpy as np
import pytest
from mcap_ros2._dynamic import serialize_dynamic
from rclpy.serialization import deserialize_message, serialize_message

import rsw_msgs.msg
from rsw_bringup import schemas
from rsw_graph import codec

TYPES = sorted(n for n in dir(rsw_msgs.msg) if n[0].isupper())
DOUBLES = [0.0, -0.0, 1.5, -2.25e-310, 1e300, math.inf, -math.inf, math.nan]


def _value(rng: random.Random, kind: str) -> Any:
    if kind.startswith("sequence<"):
        return [_value(rng, kind[9:-1]) for _ in range(rng.randrange(5))]
    if kind == "double":
        return rng.choice([rng.uniform(-1e6, 1e6), *DOUBLES])
    if kind == "boolean":
        return rng.random() < 0.5
    if kind.startswith("uint"):
        return rng.randrange(2 ** int(kind[4:]))
    if kind.startswith("int"):
        bits = int(kind[3:])
        return rng.randrange(-(2 ** (bits - 1)), 2 ** (bits - 1))
    raise AssertionError(f"a field kind this test does not make: {kind}")


def _messages(name: str, n: int, seed: int) -> list[tuple[Any, Any, dict[str, Any]]]:
    """n random (rclpy message, codec message, plain dict) triples of one rsw type, same contents."""
    rng = random.Random(seed)
    cls = getattr(rsw_msgs.msg, name)
    fields = {f: t for f, t in cls.get_fields_and_field_types().items() if f != "header"}
    out = []
    for _ in range(n):
        sec, nsec, frame = rng.randrange(2**31), rng.randrange(10**9), rng.choice(["rsw", "", "r", "rsw-frame-9"])
        values = {f: _value(rng, t) for f, t in fields.items()}
        ros = cls(**values)
        ros.header.stamp.sec, ros.header.stamp.nanosec, ros.header.frame_id = sec, nsec, frame
        ours = getattr(codec, name)(header=codec.Header(stamp=codec.Time(sec=sec, nanosec=nsec), frame_id=frame),
                                    **{f: codec.f64(v) if isinstance(v, list) else v for f, v in values.items()})
        plain = {"header": {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": frame}, **values}
        out.append((ros, ours, plain))
    return out


def _same(a: Any, b: Any) -> bool:
    """Equal field by field, NaN equal to NaN and -0.0 told from 0.0 (the bit pattern is what counts)."""
    if isinstance(a, float) or isinstance(b, float):
        return bool(np.float64(a).tobytes() == np.float64(b).tobytes())
    if hasattr(a, "__len__") and not isinstance(a, str):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return bool(a == b)


@pytest.mark.parametrize("name", TYPES)
def test_the_codec_writes_what_an_independent_encoder_writes(name: str) -> None:
    type_name = f"rsw_msgs/msg/{name}"
    encode = serialize_dynamic(type_name, schemas.schema_text(type_name))[type_name]
    for _, ours, plain in _messages(name, 300, 11):
        data = codec.encode(ours)
        other = encode(plain)
        assert data == other + bytes(-len(other) % 4)
        assert len(data) % 4 == 0


@pytest.mark.parametrize("name", TYPES)
def test_rclpy_reads_the_codec_and_the_codec_reads_rclpy(name: str) -> None:
    cls = getattr(rsw_msgs.msg, name)
    decode = codec.decoder(cls)
    fields = [f for f in cls.get_fields_and_field_types() if f != "header"]
    for ros, ours, _ in _messages(name, 300, 12):
        data = codec.encode(ours)
        back = deserialize_message(data, cls)
        # rclpy's padding is not zeroed, and serialize_message reports a few bytes past the content
        # (DDS sends the content, padded to 4): the codec reads what DDS would deliver.
        theirs = decode(bytes(serialize_message(ros))[:len(data)])
        for f in fields:
            assert _same(getattr(back, f), getattr(ros, f)), f
            assert _same(getattr(theirs, f), getattr(ros, f)), f
        assert theirs.header.frame_id == ros.header.frame_id and back.header.stamp == ros.header.stamp


def test_decoded_arrays_are_read_only_views() -> None:
    """A node cannot change what it received in place (and so not what the recorder holds)."""
    data = codec.encode(codec.PlantState(header=codec.header(3, 10), k=3, x=codec.f64([1.0, 2.0]), mode=1,
                                         strategy=1))
    msg = codec.decoder(rsw_msgs.msg.PlantState)(data)
    assert msg.k == 3 and list(msg.x) == [1.0, 2.0]
    with pytest.raises(ValueError):
        msg.x[0] = 5.0


def test_header_is_the_simulated_time_in_frame_rsw() -> None:
    h = codec.header(12_345, 100_000_000)
    assert (h.stamp.sec, h.stamp.nanosec, h.frame_id) == (1234, 500_000_000, "rsw")


def test_f64_is_a_read_only_float64_copy() -> None:
    """What a reader in the same process gets (rsw_graph.local): the sender cannot change it afterwards."""
    col = np.arange(6, dtype=np.int32).reshape(3, 2)[:, 0]  # strided ints
    out = codec.f64(col)
    assert out.dtype == np.float64 and out.flags.c_contiguous and list(out) == [0.0, 2.0, 4.0]
    x = np.array([1.0, 2.0])
    kept = codec.f64(x)
    x[0] = 9.0
    assert list(kept) == [1.0, 2.0] and not kept.flags.writeable
    assert codec.f64(()).size == 0 and codec.f64([]).dtype == np.float64
