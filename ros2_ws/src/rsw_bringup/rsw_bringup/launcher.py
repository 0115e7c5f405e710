"""Launcher: starts the loop's nodes as processes on a domain of their own, waits, stops them.

There is no ros2 launch in the PyPI wheels, so this is ours. Each run gets a free
ROS_DOMAIN_ID (held by a lock file for the run's lifetime), localhost-only discovery and the
Fast DDS profile that avoids the discovery stall. The recorder decides when the run is
complete; any node that dies first fails the run.
"""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from ament_index_python.packages import get_package_share_directory

from rsw_core.scenario import Scenario

LOCK_DIR = Path(tempfile.gettempdir()) / "rsw-domains"
DOMAINS = range(101, 233)  # Fast DDS's default port mapping allows domain ids up to 232
LAYOUTS = {
    "processes": [["plant"], ["attacker"], ["controller"], ["recorder"]],
    "in-process": [["plant", "attacker", "controller", "recorder"]],
    # several hosts: the recorder sits with the attacker (it must reach every topic)
    "hosts": [["plant"], ["attacker", "recorder"], ["controller"]],
}


class RunError(RuntimeError):
    """The run failed; the message says which node and why."""


class Interrupted(RunError):
    """SIGINT or SIGTERM reached the launcher; the nodes were stopped and the file finalized."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"interrupted by {signal.Signals(signum).name}")
        self.signum = signum


@contextmanager
def interruptible() -> Iterator[None]:
    """Turn SIGINT/SIGTERM into Interrupted so the run's cleanup always happens."""

    def handler(signum: int, _frame: object) -> None:
        raise Interrupted(signum)

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


@dataclass(frozen=True)
class RunResult:
    output: Path
    run_id: str
    domain_id: int
    seconds: float


@contextmanager
def domain_lease(requested: int | None = None) -> Iterator[int]:
    """Hold an exclusive lock on a domain id so concurrent runs never share one."""
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    candidates = [requested] if requested is not None else list(DOMAINS)
    for dom in candidates:
        fh: IO[str] = open(LOCK_DIR / f"{dom}.lock", "w")  # noqa: SIM115 - held for the run
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.close()
            continue
        try:
            yield dom
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
            fh.close()
        return
    raise RunError(f"no free ROS domain id among {candidates[0]}..{candidates[-1]} (all in use by other rsw runs)")


DISCOVERY = ("localhost", "subnet")


def ros_env(domain_id: int, discovery: str = "localhost") -> dict[str, str]:
    if discovery not in DISCOVERY:
        raise RunError(f"unknown discovery range {discovery!r}; allowed: {', '.join(DISCOVERY)}")
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = discovery.upper()
    env["RMW_IMPLEMENTATION"] = "rmw_fastrtps_cpp"
    share = Path(get_package_share_directory("rsw_bringup"))
    env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(share / "config" / "fastdds.xml")
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    return env


@dataclass(frozen=True)
class Timing:
    """lockstep (default) or realtime with the plant on a wall-clock timer."""

    mode: str = "lockstep"
    period_ms: float = 10.0
    on_miss: str = "hold"


def _params_file(workdir: Path, scenario_file: Path, output: Path, run_id: str, run_index: int,
                 record: bool, timing: Timing) -> Path:
    p = workdir / "params.yaml"
    p.write_text(
        "/**:\n  ros__parameters:\n"
        f"    scenario_file: '{scenario_file}'\n"
        f"    output: '{output}'\n"
        f"    run_id: '{run_id}'\n"
        f"    run_index: {run_index}\n"
        f"    record: {'true' if record else 'false'}\n"
        f"    mode: '{timing.mode}'\n"
        f"    period_ms: {float(timing.period_ms)}\n"
        f"    on_miss: '{timing.on_miss}'\n"
    )
    return p


def _stop(procs: dict[str, subprocess.Popen[bytes]], grace_s: float = 15.0) -> None:
    # Ignore further signals while the children shut down: a second Ctrl-C must not leave
    # orphans or an unfinalized file behind.
    old = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        _stop_children(procs, grace_s)
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _stop_children(procs: dict[str, subprocess.Popen[bytes]], grace_s: float) -> None:
    for proc in procs.values():
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    deadline = time.monotonic() + grace_s
    for proc in procs.values():
        left = max(0.0, deadline - time.monotonic())
        try:
            proc.wait(timeout=left)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


SHM = Path("/dev/shm")
SHM_PREFIXES = ("fastrtps_", "sem.fastrtps_")


def shm_files() -> set[str]:
    try:
        return {p.name for p in SHM.iterdir() if p.name.startswith(SHM_PREFIXES)}
    except OSError:
        return set()


def _shm_in_use() -> set[str]:
    """Fast DDS shared-memory files some live process still maps or holds open."""
    used: set[str] = set()
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            for line in (proc / "maps").read_text().splitlines():
                if "/dev/shm/" in line:
                    used.add(line.rsplit("/", 1)[-1].replace(" (deleted)", ""))
            for fd in (proc / "fd").iterdir():
                target = os.readlink(fd)
                if target.startswith("/dev/shm/"):
                    used.add(target.rsplit("/", 1)[-1])
        except OSError:
            continue
    return used


def clean_shm(before: set[str]) -> list[str]:
    """Remove the Fast DDS shm files that appeared during our run and no live process uses.

    A participant killed with SIGKILL cannot remove its segments; files another live run
    (or any process) still maps are left alone.
    """
    new = shm_files() - before
    if not new:
        return []
    removed = []
    for name in sorted(new - _shm_in_use()):
        try:
            (SHM / name).unlink()
            removed.append(name)
        except OSError:
            pass
    return removed


def _tail(path: Path, lines: int = 15) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return ""


def run(sc: Scenario, output: Path, *, run_index: int = 0, layout: str = "processes", record: bool = True,
        domain_id: int | None = None, timeout_s: float | None = None, discovery: str = "localhost",
        timing: Timing | None = None, wrap: dict[str, list[str]] | None = None,
        extra_env: dict[str, str] | None = None) -> RunResult:
    """Run one scenario through the node graph; returns when the recorder has finalized the file.

    With record=False no MCAP is written; the run ends when the plant has taken every step.
    wrap maps a process group ("plant", "attacker+recorder", ...) to a command prefix, e.g.
    ["ip", "netns", "exec", "h1"] to start it in another network namespace (several-host tests).
    """
    if layout not in LAYOUTS:
        raise RunError(f"unknown layout {layout!r}; allowed: {', '.join(LAYOUTS)}")
    groups = LAYOUTS[layout]
    if not record:
        groups = [[n for n in g if n != "recorder"] for g in groups]
        groups = [g for g in groups if g]
    timing = timing or Timing()
    per_step_s = 0.02 + (timing.period_ms / 1000.0 if timing.mode == "realtime" else 0.0)
    limit = timeout_s if timeout_s is not None else 60.0 + sc.steps * per_step_s
    run_id = uuid.uuid4().hex[:12]
    output = output.resolve()
    with tempfile.TemporaryDirectory(prefix="rsw-run-") as tmp, domain_lease(domain_id) as dom:
        work = Path(tmp)
        scenario_file = work / "scenario.yaml"
        scenario_file.write_text(sc.to_yaml())
        params = _params_file(work, scenario_file, output, run_id, run_index, record, timing)
        env = ros_env(dom, discovery)
        env["ROS_LOG_DIR"] = str(work / "ros-log")
        env.update(extra_env or {})
        procs: dict[str, subprocess.Popen[bytes]] = {}
        logs: dict[str, Path] = {}
        shm_before = shm_files()
        start = time.monotonic()
        try:
            for group in groups:
                name = "+".join(group)
                logs[name] = work / f"{name}.log"
                with open(logs[name], "wb") as log:
                    procs[name] = subprocess.Popen(
                        [*(wrap or {}).get(name, []), sys.executable, "-m", "rsw_bringup.host", ",".join(group),
                         "--ros-args", "--params-file", str(params)],
                        env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
            # The recorder finishes a recorded run; without one, the plant's process does.
            finisher = next(n for n in procs if ("recorder" if record else "plant") in n.split("+"))
            while True:
                time.sleep(0.02)  # a dead node is noticed within this period
                for name, proc in procs.items():
                    rc = proc.poll()
                    if rc is None:
                        continue
                    if name == finisher and rc == 0:
                        return RunResult(output, run_id, dom, time.monotonic() - start)
                    raise RunError(f"node process '{name}' exited with code {rc} before the run completed:\n"
                                   f"{_tail(logs[name])}")
                if time.monotonic() - start > limit:
                    raise RunError(f"run did not complete within {limit:.0f} s (is a node stuck?)")
        finally:
            _stop(procs)
            clean_shm(shm_before)
