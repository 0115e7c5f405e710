"""Launcher: starts the loop's nodes as processes on a domain of their own, waits, stops them.

There is no ros2 launch in the PyPI wheels, so this is ours. Each run gets a free
ROS_DOMAIN_ID (held by a lock file for the run's lifetime), localhost-only discovery and the
Fast DDS profile that avoids the discovery stall. The recorder decides when the run is
complete; any node that dies first fails the run.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import re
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

from rsw_bringup import heartbeat, shm
from rsw_bringup.watchdog import Watchdog
from rsw_core.scenario import Scenario
from rsw_graph import origin
from rsw_graph.exits import EXIT_INTERRUPTED
from rsw_graph.params import RunParams, params_yaml

LOCK_DIR = Path(tempfile.gettempdir()) / "rsw-domains"
# ROS 2 documents 0..101 as the domain ids whose ports stay clear of Linux's ephemeral range;
# 0 is every other ROS user's default, so leases start at 1.
DOMAINS = range(1, 102)
NAMESPACE_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
LAYOUTS = {
    "processes": [["plant"], ["attacker"], ["controller"], ["recorder"]],
    "in-process": [["plant", "attacker", "controller", "recorder"]],
    # several hosts: the recorder sits with the attacker (it must reach every topic)
    "hosts": [["plant"], ["attacker", "recorder"], ["controller"]],
}


# The longest name a loop node makes under its namespace: a parameter service of the controller.
LONGEST_NAME = "/rsw_controller/set_parameters_atomically"


def _name_fits(ns: str) -> bool:
    from rclpy.exceptions import InvalidTopicNameException
    from rclpy.validate_full_topic_name import validate_full_topic_name

    try:
        validate_full_topic_name(ns.rstrip("/") + LONGEST_NAME)
    except InvalidTopicNameException:
        return False
    return True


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
    logs: Path


def check_namespace(ns: str) -> str:
    """A valid absolute ROS namespace ('/rsw', '/lab/cell_1'), else RunError naming the rule."""
    tokens = ns.split("/")[1:]
    if ns == "/" or (ns.startswith("/") and all(NAMESPACE_TOKEN.fullmatch(t) for t in tokens)):
        if not _name_fits(ns):  # rmw's name length limit, on the longest name a loop node makes under ns
            room = max(n for n in range(1, len(ns)) if _name_fits("/" + "a" * (n - 1)))
            raise RunError(f"--namespace is {len(ns)} characters long; the names the nodes make under it (the "
                           f"longest ends in {LONGEST_NAME!r}) allow at most {room}")
        return ns
    raise RunError(f"--namespace {ns!r} is not an absolute ROS namespace: '/' and then names of letters, "
                   "digits and '_' (not starting with a digit) separated by '/', e.g. /rsw or /lab/cell_1")


def logs_dir(output: Path) -> Path:
    """Where a run's node logs are kept: beside its MCAP, `<name>.logs/`."""
    return output.resolve().with_name(output.stem + ".logs")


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


STALL_TIMEOUT_S = 10.0  # lockstep: no step for this long stops the run
STALL_PERIODS = 500  # real time: a node without progress for this many periods stops the run
START_TIMEOUT_S = 20.0  # start-up: no new node up, created or announced for this long
PARENT_ENV = "RSW_PARENT_PID"  # the host dies with the launcher (rsw_bringup.host)
POLL_S = 0.02  # a dead node is noticed within this period
BEAT_POLL_S = 0.1


@dataclass(frozen=True)
class Timing:
    """lockstep (default) or realtime with the plant on a wall-clock timer."""

    mode: str = "lockstep"
    period_ms: float = 10.0
    on_miss: str = "hold"

    def stall_s(self, stall_timeout_s: float | None, stall_periods: int | None) -> float:
        """The watchdog's limit: seconds in lockstep, missed periods in real time."""
        if self.mode == "realtime":
            return (stall_periods or STALL_PERIODS) * self.period_ms / 1000.0
        return STALL_TIMEOUT_S if stall_timeout_s is None else stall_timeout_s


def _params_file(workdir: Path, scenario_file: Path, output: Path, run_id: str, run_index: int,
                 record: bool, timing: Timing, foxglove: tuple[str, int] | None = None,
                 file_writer: str = "inline") -> Path:
    p = workdir / "params.yaml"
    host, port = foxglove or ("127.0.0.1", 0)
    p.write_text(params_yaml(RunParams(scenario_file=str(scenario_file), output=str(output), run_id=run_id,
                                       run_index=run_index, record=record, mode=timing.mode,
                                       period_ms=float(timing.period_ms), on_miss=timing.on_miss,
                                       foxglove_port=port, foxglove_host=host, file_writer=file_writer)))
    return p


def _stop(procs: dict[str, subprocess.Popen[bytes]], grace_s: float = 10.0) -> None:
    # Ignore further signals while the children shut down: a second Ctrl-C must not leave
    # orphans or an unfinalized file behind.
    old = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        _stop_children(procs, grace_s)
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _stop_children(procs: dict[str, subprocess.Popen[bytes]], grace_s: float) -> None:
    """SIGINT, then SIGCONT (a stopped process gets its SIGINT only once it runs), then SIGKILL.

    Continuing a stopped recorder lets it finalize the file; SIGKILL after the grace period
    also ends a process that is stopped again or stuck.
    """
    for proc in procs.values():
        if proc.poll() is None:
            for sig in (signal.SIGINT, signal.SIGCONT):
                with contextlib.suppress(ProcessLookupError):
                    proc.send_signal(sig)
    deadline = time.monotonic() + grace_s
    for proc in procs.values():
        left = max(0.0, deadline - time.monotonic())
        try:
            proc.wait(timeout=left)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def proc_state(pid: int) -> str:
    """The state letter of /proc/<pid>/stat (R, S, D, T stopped, Z, ...), '' when gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return ""
    return stat.rsplit(")", 1)[-1].split()[0]


def _tail(path: Path, lines: int = 15) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return ""


def _exit_message(name: str, rc: int, log: Path) -> str:
    """Which node process ended, how, why (its own 'rsw host: error' line), and its log's tail."""
    how = f"{rc} ({signal.Signals(-rc).name})" if rc < 0 and -rc in signal.valid_signals() else str(rc)
    if rc == EXIT_INTERRUPTED:
        how += " (stopped by SIGINT or SIGTERM)"
    tail = _tail(log)
    reasons = [line.split("rsw host: ", 1)[1] for line in tail.splitlines() if "rsw host: error" in line]
    first = f"node process '{name}' exited with code {how} before the run completed"
    return f"{first}: {reasons[-1]}\n{tail}" if reasons else f"{first}:\n{tail}"


def run(sc: Scenario, output: Path, *, run_index: int = 0, layout: str = "processes", record: bool = True,
        domain_id: int | None = None, timeout_s: float | None = None, discovery: str = "localhost",
        timing: Timing | None = None, wrap: dict[str, list[str]] | None = None,
        extra_env: dict[str, str] | None = None, stall_timeout_s: float | None = None,
        stall_periods: int | None = None, start_timeout_s: float | None = None, namespace: str = "/rsw",
        ros_args: list[str] | None = None, foxglove: tuple[str, int] | None = None) -> RunResult:
    """Run one scenario through the node graph; returns when the recorder has finalized the file.

    With record=False no MCAP is written; the run ends when the plant has taken every step.
    wrap maps a process group ("plant", "attacker+recorder", ...) to a command prefix, e.g.
    ["ip", "netns", "exec", "h1"] to start it in another network namespace (several-host tests).
    A run that makes no progress within the stall limit (stall_timeout_s in lockstep,
    stall_periods periods in real time, start_timeout_s before step 0) is stopped with a
    RunError naming the node(s) that stalled. Stale Fast DDS shared-memory files (see
    rsw_bringup.shm) are removed before and after the run.

    namespace puts every node (and so every loop topic) there; ros_args go to every node after
    the run's params file (so `-p` overrides it) and before the namespace remap (so a user's
    `-r __ns:=...` wins, as rcl applies the first matching rule). Node logs (each process's output
    and ROS_LOG_DIR) are kept in logs_dir(output). foxglove=(host, port): the recorder also serves
    every recorded topic live on that address (rsw_bringup.live); the file is the same without it.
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
    shm.settle()
    namespace = check_namespace(namespace)
    logs_root = logs_dir(output)
    try:
        logs_root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunError(f"cannot create the node log folder '{logs_root}': {exc.strerror}") from None
    with tempfile.TemporaryDirectory(prefix="rsw-run-") as tmp, domain_lease(domain_id) as dom:
        work = Path(tmp)
        scenario_file = work / "scenario.yaml"
        scenario_file.write_text(sc.to_yaml())
        # In-process, the loop holds one core and mcap's writer would take 29 % of it: a writer process
        # on the idle core builds the records (rsw_bringup.filewriter). Processes keep both cores busy.
        params = _params_file(work, scenario_file, output, run_id, run_index, record, timing, foxglove,
                              file_writer="process" if layout == "in-process" else "inline")
        env = ros_env(dom, discovery)
        env["ROS_LOG_DIR"] = str(logs_root / "ros-log")
        env[PARENT_ENV] = str(os.getpid())
        # The run's key for origin tags (rsw_graph.origin): only the run's own processes have it.
        env[origin.ENV] = origin.new_key()
        env.update(extra_env or {})
        names = {"+".join(g): list(g) for g in groups}
        beats = {name: work / f"{name}.beat" for name in names}
        procs: dict[str, subprocess.Popen[bytes]] = {}
        logs: dict[str, Path] = {}
        start = time.monotonic()
        dog = Watchdog(names, timing.stall_s(stall_timeout_s, stall_periods), realtime=timing.mode == "realtime",
                       started_at=start, start_timeout_s=start_timeout_s or START_TIMEOUT_S)
        try:
            for name, group in names.items():
                logs[name] = logs_root / f"{name}.log"
                with open(logs[name], "wb") as log:
                    procs[name] = subprocess.Popen(
                        [*(wrap or {}).get(name, []), sys.executable, "-m", "rsw_bringup.host", ",".join(group),
                         "--ros-args", "--params-file", str(params), *(ros_args or []),
                         "-r", f"__ns:={namespace}"],
                        env={**env, heartbeat.ENV: str(beats[name])}, stdout=log, stderr=subprocess.STDOUT,
                        start_new_session=True)
            # The recorder finishes a recorded run; without one, the plant's process does.
            finisher = next(n for n in procs if ("recorder" if record else "plant") in n.split("+"))
            next_beat = 0.0
            while True:
                time.sleep(POLL_S)
                for name, proc in procs.items():
                    rc = proc.poll()
                    if rc is None:
                        continue
                    if name == finisher and rc == 0:
                        return RunResult(output, run_id, dom, time.monotonic() - start, logs_root)
                    raise RunError(_exit_message(name, rc, logs[name]))
                now = time.monotonic()
                if now >= next_beat:
                    next_beat = now + BEAT_POLL_S
                    stall = dog.check(now, {n: heartbeat.read(p) for n, p in beats.items()},
                                      {n: proc_state(p.pid) for n, p in procs.items()})
                    if stall is not None:
                        raise RunError(stall.message)
                if now - start > limit:
                    raise RunError(f"run did not complete within {limit:.0f} s (is a node stuck?)")
        finally:
            _stop(procs)
            shm.settle()
