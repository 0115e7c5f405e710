"""A run's processes as the fault tests see them from outside: children, command lines, liveness."""

from __future__ import annotations

import contextlib
import json
import os
import random
import subprocess
from pathlib import Path

from rsw_bringup import launcher


def children(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout.split()
    return [int(p) for p in out]


def cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def alive(pid: int) -> bool:
    """Running or stopped, not a zombie: a SIGSTOPped node counts as left behind."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    return "zombie" not in status.lower()


def holders(path: Path) -> list[int]:
    """The processes that have `path` open (a run's writer process is not a child of the launcher)."""
    target = str(path.resolve())
    out = []
    for fd_dir in Path("/proc").glob("[0-9]*/fd"):
        with contextlib.suppress(OSError):
            if any(os.readlink(fd) == target for fd in fd_dir.iterdir()):
                out.append(int(fd_dir.parent.name))
    return out


def steps_recorded(kids: list[int]) -> int:
    """The recorder's progress from its heartbeat file (next to the run's params file)."""
    for p in kids:
        cmd = cmdline(p).split()
        if "recorder" in cmd and "--params-file" in cmd:
            beat = Path(cmd[cmd.index("--params-file") + 1]).with_name("recorder.beat")
            try:
                return int(json.loads(beat.read_text())["nodes"]["recorder"]["progress"])
            except (OSError, ValueError, KeyError):
                return 0
    return 0


def free_domain() -> int:
    """A domain id (1..100, at random) that no rsw run holds now, for a test that must know its run's
    domain: a fixed one fails whenever the same test runs from another checkout at the same time.
    The lease is released before the run takes it; the random pick keeps that window's odds low."""
    for dom in random.sample(range(1, 101), 100):
        with contextlib.suppress(launcher.RunError), launcher.domain_lease(dom):
            return dom
    raise AssertionError("every domain id in 1..100 is leased")

