"""Origin tags (rsw_graph.origin) and the content checks that stay behind them (issue 21)."""

from __future__ import annotations

import math

from rclpy.serialization import deserialize_message

from rsw_controller.controller_node import lost_slots, validate_measurement
from rsw_graph import codec, origin
from rsw_msgs.msg import ControlInput, PlantState
from rsw_plant.plant_node import validate_control


def plain(msg: PlantState) -> bytes:
    """An own message's untagged bytes, as a node sends them (rsw_graph.codec)."""
    return codec.encode(codec.PlantState(header=codec.header(0, 1), k=msg.k, x=codec.f64(msg.x), mode=msg.mode,
                                         strategy=msg.strategy))


def test_a_tag_verifies_only_with_its_key_topic_and_contents() -> None:
    key, other = bytes.fromhex(origin.new_key()), bytes.fromhex(origin.new_key())
    p = plain(PlantState(k=7, x=[1.5, -2.5], mode=2, strategy=1))
    s = origin.sign(key, "plant/state", p)
    back = deserialize_message(s, PlantState)  # still a valid message: the tag lives in frame_id
    assert back.k == 7 and list(back.x) == [1.5, -2.5] and back.header.frame_id.startswith("rsw")
    assert origin.verify(key, "plant/state", s) == p
    assert origin.verify(other, "plant/state", s) is None
    assert origin.verify(key, "controller/measurement", s) is None
    assert origin.verify(key, "plant/state", p) is None  # untagged "rsw" is no mark of origin
    changed = bytearray(s)
    changed[-4] ^= 1  # a bit of x
    assert origin.verify(key, "plant/state", bytes(changed)) is None


def test_padding_is_zeroed_and_the_length_is_what_dds_sends() -> None:
    p = plain(PlantState(k=33, x=[], mode=0, strategy=0))  # a lost-slot notice
    assert len(p) == 36 and p[34:] == b"\0\0"
    assert deserialize_message(p, PlantState).k == 33


def test_content_checks_name_what_is_wrong() -> None:
    assert "out of order" in validate_control(ControlInput(k=3, u=[0.0]), 2, 1, 2)
    assert "length" in validate_control(ControlInput(k=2, u=[0.0, 1.0], controller_mode=1), 2, 1, 2)
    assert "not finite" in validate_control(ControlInput(k=2, u=[math.nan], controller_mode=1), 2, 1, 2)
    assert validate_control(ControlInput(k=2, u=[0.5], controller_mode=1), 2, 1, 2) == ""
    assert "out of order" in validate_measurement(PlantState(k=10**9, x=[0.0, 0.0], mode=1), 5, 2, 2)
    assert "not finite" in validate_measurement(PlantState(k=5, x=[math.inf, 0.0], mode=1), 5, 2, 2)
    assert validate_measurement(PlantState(k=5, x=[], mode=0), 5, 2, 2) == ""
    assert "beyond the run's 300 steps" in validate_measurement(PlantState(k=10**9, x=[0.0, 0.0], mode=1), 5, 2, 2,
                                                                300)


def test_a_real_time_catch_up_never_runs_past_the_run() -> None:
    """Issue 21 item 5: an own-looking k + 1e9 ran the controller's catch-up on; it is bounded by N."""
    assert lost_slots(5, 9, 300) == range(5, 9)
    assert lost_slots(5, 300, 300) == range(5, 300)
    assert len(lost_slots(5, 10**9, 300)) == 0 and len(lost_slots(5, 301, 300)) == 0


def test_the_start_gate_opens_only_for_this_runs_own_nodes() -> None:
    """A name alone (issue 21's forged gate), another run's id or key, or a changed field is not a peer."""
    key, other = bytes(range(32)), bytes(32)
    token = origin.gate_token(key, "hello", "rsw_attacker", "run-7", "010f78fd281e0cfc00000000")
    assert origin.gate_fields(key, token, "run-7") == ("hello", "rsw_attacker", "010f78fd281e0cfc00000000")
    ready = origin.gate_token(key, "ready", "rsw_attacker", "run-7", "")
    assert origin.gate_fields(key, ready, "run-7") == ("ready", "rsw_attacker", "")
    assert origin.gate_fields(key, "rsw_attacker", "run-7") is None  # the name alone
    assert origin.gate_fields(key, "ready rsw_attacker run-7 -", "run-7") is None  # without the MAC
    assert origin.gate_fields(other, token, "run-7") is None  # another key
    assert origin.gate_fields(key, token, "run-8") is None  # another run
    assert origin.gate_fields(key, token.replace("attacker", "recorder"), "run-7") is None  # a changed name
    assert origin.gate_fields(key, token.replace("0cfc", "0cfd"), "run-7") is None  # a changed participant
    assert origin.gate_fields(key, "", "run-7") is None
    # Nodes started by hand without a key: the run id (possibly empty) must still match.
    assert origin.gate_fields(None, origin.gate_token(None, "ready", "rsw_recorder", "", ""), "") == \
        ("ready", "rsw_recorder", "")
    assert origin.gate_fields(None, "rsw_recorder", "r1") is None
    assert origin.gate_fields(None, origin.gate_token(None, "ready", "rsw_recorder", "r2", ""), "r1") is None
    assert origin.gate_fields(None, "start rsw_recorder r1 -", "r1") is None  # no such kind
