"""The launcher's progress watchdog: decides from heartbeats when a run has stalled, and whose fault it is.

Pure logic (no ROS, no processes): the launcher feeds it each process group's latest
heartbeat (`rsw_bringup.heartbeat`) and its process state letter from /proc (T = stopped);
`check` returns a Stall naming the node(s) that stopped making progress, or None.

- Start-up: from the moment the processes are started, every new fact (a heartbeat appears, a
  node is created, a node announces itself at the start gate) counts as progress; nothing new
  for `start_timeout_s` is a stalled start, reported with what each node got to.
- Running: a node whose progress has not changed for `timeout_s` has stalled. In lockstep the
  loop is a ring, so when one of plant, attacker, controller stops all three stop; the culprit
  is then a stopped or silent process if there is one, else the recorder if it is behind, else
  the node whose turn it is (the plant published p states, the attacker forwarded a, the
  controller answered c: a < p is the attacker's turn, c < a the controller's, else the
  plant's). A recorder that stops alone stops the lockstep loop only after
  topics.RECORDER_WINDOW steps (the plant waits for its progress), so it is named because its
  progress froze first. In real time the plant steps
  on its own clock and a stuck node stops only itself and what depends on it: the frozen
  nodes are named.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rsw_bringup.heartbeat import Beat

RING = ("plant", "attacker", "controller")  # lockstep order; the recorder watches all three
SILENT_S = 1.5  # a live process that has not beaten for this long is not running its threads
STOPPED_STATES = ("T", "t")  # /proc/<pid>/stat: stopped (SIGSTOP) or traced


@dataclass(frozen=True)
class Stall:
    """A stalled run: a one-line reason and the node names at fault."""

    message: str
    nodes: tuple[str, ...]


@dataclass
class _Group:
    seq: int = -1
    beat_at: float | None = None


@dataclass
class Watchdog:
    groups: Mapping[str, Sequence[str]]  # process group name -> node names in it
    timeout_s: float
    realtime: bool = False
    started_at: float = 0.0
    start_timeout_s: float | None = None  # start-up's limit (default timeout_s)
    _groups: dict[str, _Group] = field(default_factory=dict)
    _facts: tuple[object, ...] = ()
    _facts_at: float = 0.0
    _progress: dict[str, int] = field(default_factory=dict)
    _progress_at: dict[str, float] = field(default_factory=dict)
    _any_at: float = 0.0
    _nodes: dict[str, dict[str, object]] = field(default_factory=dict)
    _running: bool = False

    def __post_init__(self) -> None:
        self._groups = {g: _Group() for g in self.groups}
        self._facts_at = self._any_at = self.started_at

    def check(self, now: float, beats: Mapping[str, Beat | None], states: Mapping[str, str]) -> Stall | None:
        """Feed the latest beats and process states; a Stall once the run has made no progress."""
        for g, beat in beats.items():
            if beat is None:
                continue
            st = self._groups[g]
            if beat["seq"] != st.seq:
                st.seq, st.beat_at = beat["seq"], now
            for name, nb in beat["nodes"].items():
                self._nodes[name] = dict(nb)
                p = int(nb["progress"])
                if self._progress.get(name) != p:
                    self._progress[name] = p
                    self._progress_at[name] = now
                    self._any_at = now
        facts = tuple(sorted((n, bool(v["created"]), bool(v["announced"])) for n, v in self._nodes.items()))
        if facts != self._facts:
            self._facts, self._facts_at = facts, now
        if not self.started:
            if now - max(self._facts_at, self._any_at) > self.start_limit:
                return self._start_stall(now, states)
            return None
        if not self._running:  # step 0 is out: the nodes that wait for it start their clocks now
            self._running = True
            self._progress_at = dict.fromkeys(self._progress, now)
        frozen = [n for n in self._progress if now - self._progress_at[n] > self.timeout_s]
        if frozen:
            return self._stall(now, states, frozen)
        return None

    @property
    def start_limit(self) -> float:
        return self.timeout_s if self.start_timeout_s is None else self.start_timeout_s

    @property
    def started(self) -> bool:
        return self._progress.get("plant", 0) > 0

    def _trouble(self, now: float, states: Mapping[str, str]) -> tuple[list[str], list[str]]:
        stopped = [g for g, s in states.items() if s in STOPPED_STATES]
        silent = [g for g, st in self._groups.items() if g not in stopped and st.beat_at is not None
                  and now - st.beat_at > SILENT_S]
        return stopped, silent

    def _start_stall(self, now: float, states: Mapping[str, str]) -> Stall:
        stopped, silent = self._trouble(now, states)
        parts, waiting = [], []
        for g, names in self.groups.items():
            for name in names:
                nb = self._nodes.get(name)
                if g in stopped:
                    what = "process stopped (SIGSTOP?)"
                elif nb is None:
                    what = "process silent (not started, or stuck before its node existed)"
                elif not nb["created"]:
                    what = "node not created (stuck creating its DDS participant?)"
                elif not nb["announced"]:
                    what = "endpoints not matched with its peers"
                else:
                    what = "ready"
                if what != "ready":
                    waiting.append(name)
                parts.append(f"{name}: {what}")
        culprits = tuple(n for g in stopped + silent for n in self.groups[g]) or tuple(waiting)
        return Stall(f"start-up made no progress for {self.start_limit:g} s ({'; '.join(parts)})", culprits)

    def _stall(self, now: float, states: Mapping[str, str], frozen: list[str]) -> Stall:
        stopped, silent = self._trouble(now, states)
        prog = self._progress
        p, a, c = (prog.get(n, 0) for n in RING)
        seen = ", ".join(f"{n} {prog[n]}" for n in (*RING, "recorder") if n in prog)
        where = f"(steps handled: {seen})"
        if stopped:
            names = tuple(n for g in stopped for n in self.groups[g])
            why = f"{self._list(names)} stopped (process state T: SIGSTOP?)"
        elif silent:
            names = tuple(n for g in silent for n in self.groups[g])
            why = f"{self._list(names)} alive but not running (no heartbeat for {now - self._beat(silent):.1f} s)"
        elif self.realtime or not any(n in frozen for n in RING):
            names = tuple(n for n in (*RING, "recorder") if n in frozen)
            why = f"{self._list(names)} made no progress while the others did"
        elif "recorder" in prog and prog["recorder"] < p:
            names = ("recorder",)
            why = f"the recorder is stuck (it recorded {prog['recorder']} of the {p} states published)"
        elif a < p:
            names = ("attacker",)
            why = f"waiting for the attacker to forward x({a})"
        elif c < a:
            names = ("controller",)
            why = f"waiting for the controller's u({c})"
        else:
            names = ("plant",)
            why = f"waiting for the plant's x({p}) (u({p - 1}) was sent)"
        return Stall(f"no progress for {self.timeout_s:g} s: {why} {where}", names)

    def _beat(self, groups: list[str]) -> float:
        return min(self._groups[g].beat_at or 0.0 for g in groups)

    @staticmethod
    def _list(names: Sequence[str]) -> str:
        return ", ".join(f"'{n}'" for n in names)
