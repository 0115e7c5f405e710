"""rsw_bringup.bagmeta: the offered-QoS strings and the `rosbag2` metadata YAML, as rosbag2 Jazzy writes them."""

from __future__ import annotations

from typing import Any

import pytest
import yaml
from rclpy.duration import Duration, Infinite
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2.metadata import parse_qos

from rsw_bringup import bagmeta
from rsw_graph import topics

ODD = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                 durability=DurabilityPolicy.TRANSIENT_LOCAL, deadline=Duration(seconds=1, nanoseconds=5),
                 lifespan=Infinite, liveliness=LivelinessPolicy.MANUAL_BY_TOPIC,
                 liveliness_lease_duration=Duration(nanoseconds=2_500_000_000))


def test_qos_keeps_every_policy_and_splits_durations_into_sec_and_nsec() -> None:
    """rmw reports an unset duration as infinite (2**63 - 1 ns); rosbag2 writes it as sec 9223372036, nsec 854775807."""
    assert bagmeta.qos(ODD) == Qos(QosHistory.KEEP_LAST, 1, QosReliability.BEST_EFFORT, QosDurability.TRANSIENT_LOCAL,
                                   QosTime(1, 5), QosTime(9_223_372_036, 854_775_807), QosLiveliness.MANUAL_BY_TOPIC,
                                   QosTime(2, 500_000_000), False)


@pytest.mark.parametrize(("ours", "theirs"), [(ReliabilityPolicy, QosReliability), (DurabilityPolicy, QosDurability),
                                              (HistoryPolicy, QosHistory), (LivelinessPolicy, QosLiveliness)])
def test_every_rclpy_policy_has_a_rosbags_twin_of_the_same_value(ours: type, theirs: type) -> None:
    """qos() maps by name: a policy rclpy can report (BEST_AVAILABLE, UNKNOWN) must exist in rosbags too."""
    for member in ours:
        assert theirs[member.name].value == member.value


def test_qos_string_is_the_version_9_yaml_list_rosbags_parses_back() -> None:
    profiles = [bagmeta.qos(topics.DATA_QOS), bagmeta.qos(ODD)]
    text = bagmeta.qos_string(profiles)
    assert parse_qos(text) == profiles
    first = yaml.safe_load(text)[0]
    assert list(first) == ["history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
                           "liveliness_lease_duration", "avoid_ros_namespace_conventions"]
    assert first["reliability"] == "reliable" and first["deadline"] == {"sec": 0, "nsec": 0}  # names, not integers
    assert text.startswith("- history: ")  # a channel's string: no indent under a key
    assert not text.endswith("\n")  # yaml-cpp's YAML::Dump leaves no trailing newline


def test_no_offer_is_an_empty_string() -> None:
    """A topic nobody offered yet: rosbag2 writes an empty offered_qos_profiles, not '[]'."""
    assert bagmeta.qos_string([]) == ""


def test_topic_entry_holds_the_qos_as_a_list() -> None:
    q = bagmeta.qos(topics.DATA_QOS)
    entry = bagmeta.topic_entry("/rsw/plant/state", "rsw_msgs/msg/PlantState", [q], "RIHS01_ab", 5)
    assert entry == {"topic_metadata": {"name": "/rsw/plant/state", "type": "rsw_msgs/msg/PlantState",
                                        "serialization_format": "cdr",
                                        "offered_qos_profiles": yaml.safe_load(bagmeta.qos_string([q])),
                                        "type_description_hash": "RIHS01_ab"},
                     "message_count": 5}


def _entry(name: str, count: int) -> Any:
    return bagmeta.topic_entry(name, "rsw_msgs/msg/PlantState", [bagmeta.qos(topics.DATA_QOS)], "RIHS01_ab", count)


def test_bag_metadata_dump_parses_back_with_rosbag2_jazzys_fields_in_order() -> None:
    meta = bagmeta.bag_metadata("run.mcap", [_entry("/a", 5), _entry("/b", 2)], 100, 350,
                                {"rsw_run.seed": "7"})
    doc = yaml.safe_load(bagmeta.dump(meta))
    assert list(doc) == ["version", "storage_identifier", "duration", "starting_time", "message_count",
                         "topics_with_message_count", "compression_format", "compression_mode",
                         "relative_file_paths", "files", "custom_data", "ros_distro"]
    assert doc["version"] == 9 and doc["storage_identifier"] == "mcap" and doc["ros_distro"] == "jazzy"
    assert doc["duration"] == {"nanoseconds": 250}
    assert doc["starting_time"] == {"nanoseconds_since_epoch": 100}
    assert doc["message_count"] == 7
    assert [t["message_count"] for t in doc["topics_with_message_count"]] == [5, 2]
    assert doc["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"][0]["history"] == "keep_all"
    assert (doc["compression_format"], doc["compression_mode"]) == ("", "")
    assert doc["relative_file_paths"] == ["run.mcap"]
    assert doc["files"] == [{"path": "run.mcap", "starting_time": {"nanoseconds_since_epoch": 100},
                             "duration": {"nanoseconds": 250}, "message_count": 7}]
    assert doc["custom_data"] == {"rsw_run.seed": "7"}


def test_a_bag_without_messages_starts_at_time_point_max() -> None:
    """Before the first message rosbag2 keeps starting_time at time_point::max and the duration at 0,
    whatever start and end were passed."""
    doc = yaml.safe_load(bagmeta.dump(bagmeta.bag_metadata("x.mcap", [_entry("/a", 0)], 100, 350, {})))
    assert doc["starting_time"] == {"nanoseconds_since_epoch": 2**63 - 1}
    assert doc["duration"] == {"nanoseconds": 0}
    assert doc["message_count"] == 0
    assert doc["files"][0]["starting_time"] == {"nanoseconds_since_epoch": 2**63 - 1}


def test_dump_indents_nested_sequences_as_yaml_cpp_does() -> None:
    text = bagmeta.dump({"relative_file_paths": ["a.mcap"], "custom_data": {}})
    assert text == "relative_file_paths:\n  - a.mcap\ncustom_data: {}"
    assert bagmeta.dump(["a"], nested_sequence_indent=False) == "- a"
