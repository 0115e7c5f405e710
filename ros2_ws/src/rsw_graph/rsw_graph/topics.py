"""Topic names and QoS of the loop: the recorded-run contract, in one place."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

STATE = "/rsw/plant/state"
MEASUREMENT = "/rsw/controller/measurement"
CONTROL = "/rsw/plant/control"
EVENTS = "/rsw/attacker/events"
READY = "/rsw/ready"
DIAGNOSTICS = "/rsw/diagnostics"
APPLIED = "/rsw/plant/applied"  # real-time mode only: what the plant applied, deadline misses
MONITOR = "/rsw/monitor/status"  # the online attack monitor's estimates, one per step
ALARM = "/rsw/monitor/alarm"  # the monitor's alarms, raised or cleared (few)
# header.frame_id of every message the loop's own nodes publish; analysis keeps only these,
# so a rogue publisher's traffic (recorded, for forensics) never counts as a step of the run.
FRAME_ID = "rsw"

# Lockstep keeps at most one sample in flight per topic, but the recorder may lag; KEEP_ALL
# with RELIABLE makes a lagging reader slow the loop down instead of losing samples.
DATA_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
# The start gate: late joiners must still see who is ready.
READY_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=16, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)

# Topics with exactly one message per step (the recorder's completeness check).
PER_STEP = {
    STATE: "rsw_msgs/msg/PlantState",
    MEASUREMENT: "rsw_msgs/msg/PlantState",
    CONTROL: "rsw_msgs/msg/ControlInput",
    EVENTS: "rsw_msgs/msg/AttackEvent",
    MONITOR: "rsw_msgs/msg/MonitorStatus",
}
RECORDED = {**PER_STEP, APPLIED: "rsw_msgs/msg/PlantStep", ALARM: "rsw_msgs/msg/MonitorAlarm",
            DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray"}
# In real-time mode DoS really drops packets: measurement and control have no message for a
# dropped step, and the plant's record of each step is on APPLIED instead.
PER_STEP_REALTIME = {STATE: PER_STEP[STATE], EVENTS: PER_STEP[EVENTS], APPLIED: "rsw_msgs/msg/PlantStep"}


def qos_yaml(qos: QoSProfile) -> str:
    """offered_qos_profiles as rosbag2 writes it into MCAP channel metadata."""
    inf = "{sec: 2147483647, nsec: 4294967295}"
    return (
        f"- history: {int(qos.history)}\n"
        f"  depth: {int(qos.depth)}\n"
        f"  reliability: {int(qos.reliability)}\n"
        f"  durability: {int(qos.durability)}\n"
        f"  deadline: {inf}\n"
        f"  lifespan: {inf}\n"
        f"  liveliness: {int(qos.liveliness)}\n"
        f"  liveliness_lease_duration: {inf}\n"
        f"  avoid_ros_namespace_conventions: false"
    )
