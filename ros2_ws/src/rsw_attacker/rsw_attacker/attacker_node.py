"""Attacker node on the sensor-to-controller channel: the scenario's DoS and deception processes.

A dropped packet is replaced by a lost-slot notice on the measurement topic (empty x,
mode 0): it tells the controller that slot k has passed without carrying any of its data,
and keeps one message per step on one topic, so there is no cross-topic ordering to race.
"""

from __future__ import annotations

import math

from rclpy.task import Future

from rsw_core import attacks
from rsw_graph import codec, spin, topics
from rsw_graph.base import LoopNode
from rsw_msgs.msg import AttackEvent, PlantState


class AttackerNode(LoopNode):
    def __init__(self) -> None:
        super().__init__("rsw_attacker")
        sc = self.scenario
        self.attacker = attacks.Attacker(sc, attacks.draw(sc.seed, self.run_index, sc.steps, sc.n_x))
        self.next_k = 0
        self._meas = self.create_publisher(PlantState, topics.relative(topics.MEASUREMENT), topics.PUB_QOS)
        self._events = self.create_publisher(AttackEvent, topics.relative(topics.EVENTS), topics.PUB_QOS)
        # The channel carries what the sensor sends: y(k) = x(k) + v(k) with measurement noise, else x(k).
        self._in = topics.SENSOR if sc.noise.measurement is not None else topics.STATE
        self._sub = self.subscribe(PlantState, topics.relative(self._in), self._on_state, topics.DATA_QOS)
        self.expect_subscribers(self._meas, 1, by_recorder=True)
        self.expect_subscribers(self._events, 0, by_recorder=True)
        self.expect_publishers(self._sub, 1)

    def _on_state(self, msg: PlantState) -> None:
        k = msg.k
        sc = self.scenario
        if k == sc.steps and self.next_k == sc.steps:  # the final state x(N) needs no packet
            return
        x = msg.x.tolist()  # one run as Python floats
        if k != self.next_k or len(x) != sc.n_x or not all(map(math.isfinite, x)) or not 1 <= msg.mode <= sc.n_modes:
            self.reject(self._in, int(k), f"state for k={k} with {len(msg.x)} entries and mode {msg.mode} is "
                        f"not step {self.next_k}'s finite n_x = {sc.n_x} state in a mode 1..{sc.n_modes}")
            return
        self.next_k += 1
        ch = self.attacker.step_one(int(k), x, int(msg.mode))
        # The measurement first: it is the loop's critical path; the event record can follow.
        if ch.delivered or self.mode != "realtime":  # real time: a DoS drop is a real drop
            if ch.delivered:
                out = codec.PlantState(header=msg.header, k=k, x=codec.f64(ch.measured), mode=msg.mode,
                                       strategy=msg.strategy)
            else:  # lost slot: nothing of the dropped packet (x, mode, strategy) goes through
                out = codec.PlantState(header=msg.header, k=k, x=codec.f64(()), mode=0, strategy=0)
            self.send(self._meas, out)
        self.send(self._events, codec.AttackEvent(header=codec.header(k, self.dt_ns), k=k, deception=bool(ch.alpha),
                                                  dos=bool(ch.beta), x_a=codec.f64(ch.x_a if ch.alpha else ())))


def make(done: Future) -> AttackerNode:
    return AttackerNode()


main = spin.console_main(make)
