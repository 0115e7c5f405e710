"""Per-node progress, written by each node process for the launcher's watchdog.

The launcher is no DDS participant, so it cannot watch the topics itself; instead every host
process writes a small JSON file (path in RSW_HEARTBEAT) a few times a second from a thread
of its own: for each node in the process whether it exists, whether it has announced itself
at the start gate, and how far it got (`progress`). A node that is alive but stuck (deadlock,
DDS stall) keeps beating with a frozen `progress`; a stopped process stops beating. One
record type, written here and read by the launcher.
"""

from __future__ import annotations

import json
import os
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypedDict, cast

from rsw_graph import topics

ENV = "RSW_HEARTBEAT"
PERIOD_S = 0.2


class NodeBeat(TypedDict):
    """One node's state: created, announced at the start gate, steps handled so far."""

    created: bool
    announced: bool
    progress: int


class Beat(TypedDict):
    pid: int
    seq: int
    nodes: dict[str, NodeBeat]


def progress(name: str, node: Any) -> int:
    """How many steps a node has handled, in the loop's own units.

    plant: states x(k) published (k + 1 once started); attacker: states forwarded; controller:
    packets answered with u(k); recorder: distinct states x(k) recorded. Read from the nodes'
    own counters (plain ints, safe to read from another thread under the GIL); nothing in the
    nodes exists for the watchdog's sake.
    """
    if name == "plant":
        return int(getattr(node, "k", 0)) + (1 if getattr(node, "_started", False) else 0)
    if name == "recorder":
        return len(getattr(node, "_seen_k", {}).get(topics.STATE, ()))
    return int(getattr(node, "next_k", 0))


def snapshot(names: Sequence[str], nodes: Sequence[Any]) -> dict[str, NodeBeat]:
    out: dict[str, NodeBeat] = {}
    for i, name in enumerate(names):
        node = nodes[i] if i < len(nodes) else None
        out[name] = NodeBeat(created=node is not None,
                             announced=bool(getattr(node, "_announced", False)),
                             progress=progress(name, node) if node is not None else 0)
    return out


def start(names: Sequence[str], nodes: Sequence[Any], path: str | None = None) -> Callable[[], None]:
    """Beat into `path` (default: $RSW_HEARTBEAT; nothing when unset) until the returned stop()."""
    target = path if path is not None else os.environ.get(ENV, "")
    if not target:
        return lambda: None
    dest = Path(target)
    tmp = dest.with_name(dest.name + ".tmp")
    stop = threading.Event()

    def beat() -> None:
        seq = 0
        while not stop.is_set():
            seq += 1
            rec = Beat(pid=os.getpid(), seq=seq, nodes=snapshot(names, nodes))
            try:
                tmp.write_text(json.dumps(rec))
                os.replace(tmp, dest)  # atomic: the launcher never reads half a record
            except OSError:
                pass  # the run's folder is gone: the launcher has stopped watching
            stop.wait(PERIOD_S)

    threading.Thread(target=beat, name="rsw-heartbeat", daemon=True).start()
    return stop.set


def read(path: Path) -> Beat | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return cast(Beat, data) if isinstance(data, dict) and "nodes" in data else None
