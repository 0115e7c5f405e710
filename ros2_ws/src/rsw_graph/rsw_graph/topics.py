"""Topic names and QoS of the loop: the recorded-run contract, in one place.

The names below are what a run in the default namespace records. Nodes create their endpoints
with the relative names (`relative(STATE)` is "plant/state"), so `rsw run --namespace NS` or a
`--ros-args -r __ns:=NS` moves the whole loop to NS/plant/state, ... as in any ROS graph.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

NAMESPACE = "/rsw"  # the default namespace of every node of the loop
STATE = "/rsw/plant/state"
SENSOR = "/rsw/plant/sensor"  # with measurement noise only: the sensor's y(k) = x(k) + v(k), k = 0..N-1
MEASUREMENT = "/rsw/controller/measurement"
CONTROL = "/rsw/plant/control"
EVENTS = "/rsw/attacker/events"
READY = "/rsw/ready"
DIAGNOSTICS = "/rsw/diagnostics"
APPLIED = "/rsw/plant/applied"  # real-time mode only: what the plant applied, deadline misses
MONITOR = "/rsw/monitor/status"  # the online attack monitor's estimates, one per step
ALARM = "/rsw/monitor/alarm"  # the monitor's alarms, raised or cleared (few)
DETECTOR = "/rsw/detector/status"  # with a scenario `detector` block only: the residual detector, one per step
PROGRESS = "/rsw/recorder/progress"  # lockstep: how many steps the recorder holds (flow control)
CLOCK = "/clock"  # rosgraph_msgs/Clock: the plant's simulated time, one per step (lockstep)
ROSOUT = "/rosout"  # rcl_interfaces/Log: every node's log lines, recorded like rosbag2 does
# header.frame_id of every message the loop's own nodes publish; analysis keeps only these,
# so a rogue publisher's traffic (recorded, for forensics) never counts as a step of the run.
FRAME_ID = "rsw"

# What the loop's readers ask for: every sample, reliably (a reader's own history never drops).
DATA_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
# What the loop's writers offer: a bounded history. Any reader on the domain matches a writer,
# and a KEEP_ALL writer keeps every sample a reader has not acknowledged: a foreign reader that
# stops acknowledging (SIGSTOP) filled it and made publish block, then fail (issue 21: the
# plant died at k = 5,000-6,000). KEEP_LAST overwrites the oldest sample instead, so a publish
# never waits for anyone. The loop's own readers never fall that far behind: lockstep keeps one
# sample in flight per topic, and the plant stays within RECORDER_WINDOW steps of what the
# recorder holds (PROGRESS), so the recorder loses nothing either.
HISTORY_DEPTH = 1000
PUB_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=HISTORY_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
RECORDER_WINDOW = 256  # < HISTORY_DEPTH: lockstep's plant runs at most this many steps ahead of the recorder
PROGRESS_EVERY = 32  # the recorder reports its progress every this many steps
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
RECORDED = {**PER_STEP, SENSOR: "rsw_msgs/msg/PlantState", APPLIED: "rsw_msgs/msg/PlantStep",
            ALARM: "rsw_msgs/msg/MonitorAlarm", DETECTOR: "rsw_msgs/msg/DetectorStatus",
            DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray"}
# In real-time mode DoS really drops packets: measurement and control have no message for a
# dropped step, and the plant's record of each step is on APPLIED instead.
PER_STEP_REALTIME = {STATE: PER_STEP[STATE], EVENTS: PER_STEP[EVENTS], APPLIED: "rsw_msgs/msg/PlantStep"}


# /clock is published with DATA_QOS (reliable, so the recorder holds every step's time; ROS's
# best-effort clock subscribers match it too). Recorded besides RECORDED; like every recorded
# type, their messages start with a builtin_interfaces/Time.
GLOBAL_RECORDED = {CLOCK: "rosgraph_msgs/msg/Clock", ROSOUT: "rcl_interfaces/msg/Log"}


def relative(name: str) -> str:
    """The node-relative form of a loop topic: '/rsw/plant/state' -> 'plant/state'."""
    prefix = NAMESPACE + "/"
    if not name.startswith(prefix):
        raise ValueError(f"{name!r} is not a loop topic under {NAMESPACE}")
    return name[len(prefix):]


def in_namespace(name: str, namespace: str) -> str:
    """A loop topic's full name in another namespace: ('/rsw/plant/state', '/a/b') -> '/a/b/plant/state'."""
    return f"{namespace.rstrip('/')}/{relative(name)}"
