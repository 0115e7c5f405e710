"""What rosbag2 Jazzy writes beside the messages: offered QoS strings and the bag's metadata.

rosbag2's MCAP plugin (rosbag2_storage_mcap/src/mcap_storage.cpp) gives each channel
`offered_qos_profiles` (rosbag2_storage::serialize_rclcpp_qos_vector, format version 9: policy
names, not integers) and `topic_type_hash` (RIHS01_...), and writes a Metadata record `rosbag2`
whose key `serialized_metadata` is the YAML of the bag's metadata (what metadata.yaml holds under
`rosbag2_bagfile_information`) at open and again at close. The QoS and metadata shapes come from
rosbags (`dump_qos_v9`, the `Metadata` TypedDict); ruamel dumps them in yaml-cpp's key order.
"""

from __future__ import annotations

from io import StringIO
from typing import TYPE_CHECKING, Any

from rclpy.duration import Duration
from rclpy.qos import QoSProfile
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from ruamel.yaml import YAML

if TYPE_CHECKING:
    from rosbags.rosbag2.metadata import Metadata, TopicWithMessageCount

VERSION = 9  # rosbag2_storage::BagMetadata::version in Jazzy
ROS_DISTRO = "jazzy"
NO_TIME = 2**63 - 1  # rosbag2's starting_time before the first message (time_point::max)


def _time(d: Duration) -> QosTime:
    ns = d.nanoseconds
    return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def qos(profile: QoSProfile) -> Qos:
    """An rclpy QoS profile (as get_publishers_info_by_topic reports it) as rosbags' Qos."""
    return Qos(QosHistory[profile.history.name], int(profile.depth), QosReliability[profile.reliability.name],
               QosDurability[profile.durability.name], _time(profile.deadline), _time(profile.lifespan),
               QosLiveliness[profile.liveliness.name], _time(profile.liveliness_lease_duration),
               bool(profile.avoid_ros_namespace_conventions))


def _yaml(nested_sequence_indent: bool) -> YAML:
    y = YAML(typ="safe", pure=True)
    y.default_flow_style = False
    y.sort_base_mapping_type_on_output = False  # type: ignore[assignment]  # keep rosbag2's key order
    y.width = 2**16
    if nested_sequence_indent:  # yaml-cpp indents a sequence under a key by two spaces
        y.indent(mapping=2, sequence=4, offset=2)
    return y


def dump(data: Any, nested_sequence_indent: bool = True) -> str:
    """YAML text without the trailing newline, as yaml-cpp's YAML::Dump leaves it."""
    stream = StringIO()
    _yaml(nested_sequence_indent).dump(data, stream)
    return stream.getvalue().rstrip("\n")


def _dump_qos_v9(profiles: list[Qos]) -> list[Any]:
    # Imported here: rosbags.rosbag2 pulls in its readers and writers (0.65 s measured on a loaded
    # machine), which would delay the recorder's start; the first channel pays it once.
    from rosbags.rosbag2.metadata import dump_qos_v9

    return list(dump_qos_v9(profiles))


def qos_string(profiles: list[Qos]) -> str:
    """A channel's `offered_qos_profiles`: the Jazzy (version 9) YAML sequence, one per publisher."""
    return dump(_dump_qos_v9(profiles), nested_sequence_indent=False) if profiles else ""


def topic_entry(name: str, type_name: str, profiles: list[Qos], type_hash: str, count: int) -> TopicWithMessageCount:
    """One element of topics_with_message_count (version 9: the QoS as a YAML list, not a string)."""
    return {"topic_metadata": {"name": name, "type": type_name, "serialization_format": "cdr",
                               "offered_qos_profiles": _dump_qos_v9(profiles),
                               "type_description_hash": type_hash},
            "message_count": count}


def bag_metadata(file_name: str, topics: list[TopicWithMessageCount], start_ns: int, end_ns: int,
                 custom_data: dict[str, str]) -> Metadata:
    """The mapping rosbag2 keeps under rosbag2_bagfile_information, in yaml.hpp's key order."""
    count = sum(t["message_count"] for t in topics)
    start = start_ns if count else NO_TIME
    duration = max(0, end_ns - start_ns) if count else 0
    return {  # the order of rosbag2_storage/yaml.hpp, not the TypedDict's
        "version": VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": topics,
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [{"path": file_name, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": duration}, "message_count": count}],
        "custom_data": custom_data,
        "ros_distro": ROS_DISTRO,
    }
