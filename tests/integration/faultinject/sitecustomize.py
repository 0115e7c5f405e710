"""Test-only fault injection for the "exit with an error" column of docs/FAULTS.md.

On PYTHONPATH with RSW_TEST_FAULT=NODE:K, the host process running NODE makes that node's data
callbacks raise InjectedFault after K messages, as a bug in a node's callback would (the
exception propagates out of the executor like any other). Every other process is left alone.
"""

from __future__ import annotations

import os
import sys
from typing import Any

_SPEC = os.environ.get("RSW_TEST_FAULT", "")


class InjectedFault(RuntimeError):
    def __init__(self, *args: object) -> None:
        super().__init__(*(args or ("fault injected by the test",)))


def _arm(node: str, k: int) -> None:
    import rclpy.node

    original = rclpy.node.Node.create_subscription
    calls = [0]

    def create_subscription(self: Any, msg_type: Any, topic: str, callback: Any, *args: Any, **kw: Any) -> Any:
        # the loop's data topics (names are relative to the run's namespace): not the start gate,
        # /rosout, /clock or the recorder's flow-control progress
        if self.get_name() == f"rsw_{node}" and topic.rsplit("/", 1)[-1] not in ("ready", "rosout", "clock",
                                                                                 "progress"):
            inner = callback

            def callback(msg: Any) -> Any:
                calls[0] += 1
                if calls[0] > k:
                    raise InjectedFault()
                return inner(msg)

        return original(self, msg_type, topic, callback, *args, **kw)

    rclpy.node.Node.create_subscription = create_subscription  # type: ignore[method-assign]


if _SPEC and len(sys.argv) > 1 and sys.argv[0] == "-m":
    _node, _, _k = _SPEC.partition(":")
    if _node in sys.argv[1].split(","):
        _arm(_node, int(_k))
