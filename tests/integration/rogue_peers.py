"""Hostile peers for tests/integration/test_hostile.py: a process on the run's domain (localhost).

`stall`: subscribes RELIABLE/KEEP_ALL to every loop topic (as a recorder would), prints "matched"
once the loop's publishers are there, then the test stops it with SIGSTOP: a reader that never
acknowledges again.
`decoy`: decoy endpoints on every loop topic, up before the run starts.
`gate`: forged start-gate announcements and decoy endpoints next to a plant that is alone.
`forge`: well-formed messages with frame_id "rsw" on measurement and control, counting down from
k = N with x = 0 (the attack that ended a run early and had it called complete), for `--seconds`.
"""

from __future__ import annotations

import argparse
import time

import rclpy

from rsw_graph import topics
from rsw_msgs.msg import AttackEvent, ControlInput, MonitorStatus, PlantState


def stall(node: rclpy.node.Node, seconds: float) -> None:
    subs = [node.create_subscription(cls, topics.relative(t), lambda _m: None, topics.DATA_QOS)
            for t, cls in ((topics.STATE, PlantState), (topics.MEASUREMENT, PlantState),
                           (topics.CONTROL, ControlInput), (topics.EVENTS, AttackEvent),
                           (topics.MONITOR, MonitorStatus))]
    end = time.monotonic() + seconds
    while time.monotonic() < end and not all(s.get_publisher_count() for s in subs):
        rclpy.spin_once(node, timeout_sec=0.05)
    print("matched", flush=True)  # the test SIGSTOPs us now; we never take a sample again
    time.sleep(seconds)


def forge(node: rclpy.node.Node, seconds: float, steps: int) -> None:
    meas = node.create_publisher(PlantState, topics.relative(topics.MEASUREMENT), topics.DATA_QOS)
    ctl = node.create_publisher(ControlInput, topics.relative(topics.CONTROL), topics.DATA_QOS)
    st = node.create_publisher(PlantState, topics.relative(topics.STATE), topics.DATA_QOS)
    latest = [-1]
    node.create_subscription(PlantState, topics.relative(topics.STATE),
                             lambda m: latest.__setitem__(0, max(latest[0], m.k)), topics.DATA_QOS)
    print("up", flush=True)  # the test starts the run now: our start-up no longer races the run
    deadline = time.monotonic() + 60
    # Forge once the loop runs and measurement and control reach their loop reader and the recorder (the
    # state writer also matches our own reader, so its count tells less). Beside a loop of runs, discovery
    # once matched the plant's and attacker's readers but not the controller's or the recorder's within
    # the 5 s of forging, and the test saw no foreign message.
    while ((latest[0] < 20 or min(p.get_subscription_count() for p in (meas, ctl)) < 2)
           and time.monotonic() < deadline):
        rclpy.spin_once(node, timeout_sec=0.05)
    end = time.monotonic() + seconds
    sent = 0
    k = steps
    while time.monotonic() < end and k >= 0:
        for pub, msg in ((st, PlantState(k=k, x=[0.0, 0.0], mode=1)), (meas, PlantState(k=k, x=[0.0, 0.0], mode=1)),
                         (ctl, ControlInput(k=k, u=[0.0], controller_mode=1))):
            msg.header.frame_id = topics.FRAME_ID
            pub.publish(msg)
            sent += 1
        # the step the real loop is at now, too: the forgery race
        for pub, msg in ((meas, PlantState(k=latest[0], x=[0.0, 0.0], mode=1)),
                         (ctl, ControlInput(k=latest[0], u=[0.0], controller_mode=1))):
            msg.header.frame_id = topics.FRAME_ID
            pub.publish(msg)
            sent += 1
        k -= 1
        rclpy.spin_once(node, timeout_sec=0.0)
    print(f"rogue sent {sent}", flush=True)


def race(node: rclpy.node.Node, seconds: float, steps: int) -> None:
    """The forgery race: u = 0 for the step the plant is at, as fast as the plant's states come."""
    ctl = node.create_publisher(ControlInput, topics.relative(topics.CONTROL), topics.DATA_QOS)
    sent = [0]

    def on_state(m: PlantState) -> None:
        if m.k < steps:
            out = ControlInput(k=m.k, u=[0.0], controller_mode=1)
            out.header.frame_id = topics.FRAME_ID
            ctl.publish(out)
            sent[0] += 1

    node.create_subscription(PlantState, topics.relative(topics.STATE), on_state, topics.DATA_QOS)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(f"rogue sent {sent[0]}", flush=True)


def params(node: rclpy.node.Node, seconds: float) -> None:
    """Try to switch the plant to sim time and rewrite its run index (both must be refused)."""
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    cli = node.create_client(SetParameters, "/rsw/rsw_plant/set_parameters")
    if not cli.wait_for_service(timeout_sec=seconds):
        print("no service", flush=True)
        return
    req = SetParameters.Request(parameters=[
        Parameter(name="use_sim_time", value=ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=True)),
        Parameter(name="run_index", value=ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=5))])
    fut = cli.call_async(req)
    rclpy.spin_until_future_complete(node, fut, timeout_sec=seconds)
    res = fut.result()
    print("results " + " ".join(f"{p.name}={r.successful}" for p, r in zip(req.parameters, res.results, strict=True))
          if res is not None else "no answer", flush=True)


def gate(node: rclpy.node.Node, seconds: float) -> None:
    """Open a lone plant's start gate: its peers' names (plain, with the run id read from the plant's
    parameters, with a made-up MAC) on /rsw/ready and decoy endpoints on every loop topic; then
    watch whether the plant starts (publishes x(0))."""
    from rcl_interfaces.srv import GetParameters
    from std_msgs.msg import String

    cli = node.create_client(GetParameters, "/rsw/rsw_plant/get_parameters")
    run_id = ""
    if cli.wait_for_service(timeout_sec=30):
        fut = cli.call_async(GetParameters.Request(names=["run_id"]))
        rclpy.spin_until_future_complete(node, fut, timeout_sec=10)
        res = fut.result()
        run_id = res.values[0].string_value if res is not None and res.values else ""
    print(f"run_id {run_id!r}", flush=True)
    ready = node.create_publisher(String, topics.relative(topics.READY), topics.READY_QOS)
    started = [False]
    node.create_subscription(PlantState, topics.relative(topics.STATE), lambda _m: started.__setitem__(0, True),
                             topics.DATA_QOS)
    decoys = []
    for t, cls in ((topics.STATE, PlantState), (topics.MEASUREMENT, PlantState), (topics.CONTROL, ControlInput)):
        for _ in range(3):
            decoys.append(node.create_subscription(cls, topics.relative(t), lambda _m: None, topics.DATA_QOS))
            decoys.append(node.create_publisher(cls, topics.relative(t), topics.DATA_QOS))
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock

    decoys += [node.create_subscription(DiagnosticArray, topics.relative(topics.DIAGNOSTICS), lambda _m: None,
                                        topics.DATA_QOS),
               node.create_subscription(Clock, topics.CLOCK, lambda _m: None, topics.DATA_QOS)]
    for name in ("rsw_attacker", "rsw_controller", "rsw_recorder"):
        for token in (name, f"{name} {run_id}", f"{name} {run_id} {'0' * 16}"):
            ready.publish(String(data=token))
    end = time.monotonic() + seconds
    while time.monotonic() < end and not started[0]:
        rclpy.spin_once(node, timeout_sec=0.05)
    print("plant started" if started[0] else "plant never started", flush=True)


def decoy(node: rclpy.node.Node, seconds: float) -> None:
    """Decoy endpoints on every topic a loop node waits for at its start gate (three subscribers and
    three publishers each), made before the run starts: matched counts alone would open every gate."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import UInt64

    keep = []
    for t, cls in ((topics.relative(topics.STATE), PlantState), (topics.relative(topics.MEASUREMENT), PlantState),
                   (topics.relative(topics.CONTROL), ControlInput), (topics.relative(topics.EVENTS), AttackEvent),
                   (topics.relative(topics.MONITOR), MonitorStatus),
                   (topics.relative(topics.DIAGNOSTICS), DiagnosticArray), (topics.CLOCK, Clock),
                   (topics.relative(topics.PROGRESS), UInt64)):
        for _ in range(3):
            keep.append(node.create_subscription(cls, t, lambda _m: None, topics.DATA_QOS))
            keep.append(node.create_publisher(cls, t, topics.DATA_QOS))
    print("decoys up", flush=True)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("kind", choices=("stall", "forge", "race", "params", "gate", "decoy"))
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--steps", type=int, default=8000)
    args = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node("rogue_peer", namespace=topics.NAMESPACE)
    if args.kind == "stall":
        stall(node, args.seconds)
    elif args.kind == "params":
        params(node, args.seconds)
    elif args.kind == "decoy":
        decoy(node, args.seconds)
    elif args.kind == "gate":
        gate(node, args.seconds)
    elif args.kind == "race":
        race(node, args.seconds, args.steps)
    else:
        forge(node, args.seconds, args.steps)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
