"""`rsw bench`: the lockstep loop's speed against three-process ring floors, in one run.

What is measured (N = --steps):

Loop (scenario example1 with steps overridden), three configurations: the default process
layout recorded, the process layout unrecorded, and the in-process layout recorded. Each is
run through `launcher.run` once with N steps and once with N/5 steps. The headline figure is the
N-step run's loop timed by the plant itself:

    steps/s = N / (stamp of "ran N steps" - stamp of "all endpoints matched; starting")

the plant's two log lines around its loop (rclpy stamps them with the wall clock; they are in the
run's node logs), so process start-up, discovery, the start gate and the recorder's finalization
lie outside. A ring cycle is timed the same way, inside its run. The difference of the two runs'
wall times (launcher.run's RunResult.seconds) is reported beside it as a cross-check,

    steps/s by difference = (N - N/5) / (seconds(N) - seconds(N/5)),

which cancels start-up too but carries both runs' start-up jitter: one bench run's two in-process
repeats gave 9,269 and 3,812 steps/s by difference (issue 15).

Floors: three processes in a ring A -> B -> C -> A handing one token round
(rsw_bench.ring), not pinned to cores, on a free ROS domain with the launcher's
environment: rclpy with the SingleThreadedExecutor, rclpy with the EventsExecutor (message
rsw_msgs/msg/PlantState with a 2-element x, QoS rsw_graph.topics.DATA_QOS) and plain UDP
datagrams of the PlantState's serialized size on localhost. Each worker reports once its
endpoints have matched; then A injects the token, lets it go round a warm-up of
max(200, N/10) cycles and times the next N cycles: cycles/s. One loop step is one trip
round plant -> attacker -> controller -> plant, so a ring cycle is the loop's floor.

With the loop or the sim suite, the monitor step (rsw_bench.bench_sim.monitor_step_bench) is
reported as top-level `monitor_step_us`; with the sim suite, the simulator's run-steps/s at
10,000 x 1,000 as `sim_run_steps_per_s` (and per CPU second, `sim_run_steps_per_cpu_s`).

The in-process loop runs IN_PROCESS_STEPS (4) times as many steps as the others: its nodes hand
each other messages directly (rsw_graph.local), so at the default 3,000 steps its loop lasted well
under a second, where the machine's own jitter is a large share.

Every measurement is taken REPEATS (2) times, loop runs and rings interleaved so that load
from elsewhere on the machine hits both; each reported figure is the best of its repeats
(the least disturbed), every repeat is in the JSON's details. On a shared 2-core machine
differences under about 15% are still noise. Nothing here asserts on time.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import re
import select
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from rsw_bringup import launcher
from rsw_core import scenario
from rsw_graph import topics

RING_ROLES = ("A", "B", "C")
RING_MATCH_TIMEOUT_S = 40.0
# SIGINT/SIGTERM inside launcher.interruptible() (a RunError subclass, so caught first).
INTERRUPTED = launcher.Interrupted
REPEATS = 2  # every measurement is taken this many times, interleaved; the best counts


class BenchError(RuntimeError):
    """A measurement failed; the message says which and why."""


# ---------------------------------------------------------------- loop


# The plant's own log lines around its loop (rsw_plant.plant_node): rclpy stamps them with the wall clock.
_PLANT_LINE = re.compile(rb"\[(\d+)\.(\d{9})\] \[[^\]]*rsw_plant\]: (all endpoints matched; starting|ran \d+ steps)")


def _plant_loop_seconds(logs: Path) -> float | None:
    """Wall seconds between the plant's "starting" and "ran N steps" log lines (its first x(0) to x(N)).

    Start-up, discovery, the start gate and the recorder's finalization lie outside, so this is the
    loop alone in one run. The difference of two runs' wall times (the figure before) also cancels
    them, but carries both runs' start-up jitter: in one bench run its two in-process repeats gave
    9,269 and 3,812 steps/s, while the plant's own span of a 40,000-step run gave 3,787 (issue 15).
    """
    stamps: dict[bytes, float] = {}
    for f in sorted(logs.glob("*.log")):
        for m in _PLANT_LINE.finditer(f.read_bytes()):
            stamps[m.group(3)[:3]] = int(m.group(1)) + int(m.group(2)) / 1e9
    if b"all" not in stamps or b"ran" not in stamps:
        return None
    return stamps[b"ran"] - stamps[b"all"]


def _process_cpu_seconds(logs: Path) -> dict[str, float]:
    """CPU seconds of each node process of a run (rsw_bringup.host.report_cpu), by its nodes ("plant", ...)."""
    from rsw_bringup import host

    out: dict[str, float] = {}
    for f in sorted(logs.glob("*.log")):
        out.update(host.cpu_seconds(f.read_text(errors="replace")))
    return out


def _loop_once(steps: int, layout: str, record: bool, work: Path, tag: str) -> dict[str, Any]:
    from rsw_analysis import inspect_run
    from rsw_core import scenario as scn

    sc = scn.load("example1").with_overrides(steps=steps)
    out = work / f"{tag}-{steps}.mcap"
    try:
        res = launcher.run(sc, out, layout=layout, record=record)
    except INTERRUPTED:
        raise
    except launcher.RunError as exc:
        raise BenchError(f"loop {tag} ({steps} steps): {exc}") from exc
    loop_s = _plant_loop_seconds(res.logs)
    row: dict[str, Any] = {"steps": steps, "seconds": res.seconds, "loop_seconds": loop_s,
                           "in_run_steps_per_s": steps / loop_s if loop_s else None,
                           "cpu_seconds": _process_cpu_seconds(res.logs)}
    if record:
        summary = inspect_run.inspect(out)
        if not summary["complete"]:
            raise BenchError(f"loop {tag} ({steps} steps): recorded run incomplete "
                             f"({summary['steps']} of {steps} steps)")
        out.unlink(missing_ok=True)
    return row


IN_PROCESS_STEPS = 4  # the in-process loop's steps per measurement, in multiples of --steps (see the docstring)


def measure_loop(steps: int, layout: str, record: bool, work: Path, tag: str) -> dict[str, Any]:
    small = max(1, steps // 5)
    big_run = _loop_once(steps, layout, record, work, tag)
    small_run = _loop_once(small, layout, record, work, tag)
    dt = big_run["seconds"] - small_run["seconds"]
    # CPU a step costs each process: start-up, discovery and finalization cancel in the difference.
    big_cpu, small_cpu = big_run["cpu_seconds"], small_run["cpu_seconds"]
    cpu = {name: 1e3 * (big_cpu[name] - small_cpu[name]) / (steps - small)
           for name in big_cpu if name in small_cpu} if steps > small else {}
    return {
        "layout": layout, "record": record,
        "steps_per_s": big_run["in_run_steps_per_s"],  # the N-step run's loop, timed by the plant
        "steps_per_s_difference": (steps - small) / dt if dt > 0 else None,
        "cpu_ms_per_step": cpu,
        "runs": [big_run, small_run],
    }


# ---------------------------------------------------------------- rings


class _LineReader:
    """Lines from a child's stdout with a deadline (raw fd + select, no buffered surprises)."""

    def __init__(self, proc: subprocess.Popen[bytes]) -> None:
        assert proc.stdout is not None
        self.proc, self.fd, self.buf = proc, proc.stdout.fileno(), b""

    def readline(self, deadline: float) -> str | None:
        while b"\n" not in self.buf:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            ready, _, _ = select.select([self.fd], [], [], min(left, 0.5))
            if ready:
                chunk = os.read(self.fd, 4096)
                if not chunk:
                    return None  # EOF: the child exited
                self.buf += chunk
        line, self.buf = self.buf.split(b"\n", 1)
        return line.decode(errors="replace")


def _payload_size() -> int:
    from rclpy.serialization import serialize_message

    from rsw_msgs.msg import PlantState

    msg = PlantState()
    msg.x = [0.5, -0.25]
    return len(serialize_message(msg))


def _stop_ring(procs: dict[str, subprocess.Popen[bytes]], natural_s: float) -> dict[str, int]:
    """Give the workers natural_s to leave on the stop token, then SIGINT, then SIGKILL."""
    # A second Ctrl-C must not leave workers behind: ignore signals while they are stopped.
    old = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        return _stop_workers(procs, natural_s)
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _stop_workers(procs: dict[str, subprocess.Popen[bytes]], natural_s: float) -> dict[str, int]:
    deadline = time.monotonic() + natural_s
    for proc in procs.values():
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=max(0.0, deadline - time.monotonic()))
    for proc in procs.values():
        if proc.stdin is not None:
            with contextlib.suppress(OSError):
                proc.stdin.close()
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    deadline = time.monotonic() + 5.0
    for proc in procs.values():
        try:
            proc.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        if proc.stdout is not None:
            proc.stdout.close()
    return {role: proc.returncode for role, proc in procs.items()}


def _tail(path: Path, lines: int = 10) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return ""


def measure_ring(transport: str, cycles: int, warmup: int, executor: str = "events") -> dict[str, Any]:
    """One three-process ring; returns A's JSON result plus how long matching took."""
    name = f"{transport}-{executor}" if transport == "rclpy" else transport
    with tempfile.TemporaryDirectory(prefix="rsw-ring-") as tmp, launcher.domain_lease() as dom:
        work = Path(tmp)
        env = launcher.ros_env(dom)
        env["ROS_LOG_DIR"] = str(work / "ros-log")
        env["PYTHONUNBUFFERED"] = "1"
        base = [sys.executable, "-m", "rsw_bench.ring", transport]
        common = ["--cycles", str(cycles), "--warmup", str(warmup)]
        socks: dict[str, socket.socket] = {}
        if transport == "udp":
            for role in RING_ROLES:
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                s.bind(("127.0.0.1", 0))
                socks[role] = s
        procs: dict[str, subprocess.Popen[bytes]] = {}
        got_result = False
        start = time.monotonic()
        try:
            for i, role in enumerate(RING_ROLES):
                args = [*base, role, *common]
                fds: tuple[int, ...] = ()
                if transport == "rclpy":
                    args += ["--executor", executor]
                else:
                    nxt = socks[RING_ROLES[(i + 1) % 3]].getsockname()[1]
                    args += ["--fd", str(socks[role].fileno()), "--next-port", str(nxt), "--size",
                             str(_payload_size())]
                    fds = (socks[role].fileno(),)
                with open(work / f"{role}.err", "wb") as err:
                    procs[role] = subprocess.Popen(args, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                                   stderr=err, pass_fds=fds, start_new_session=True, bufsize=0)
            for s in socks.values():
                s.close()
            readers = {role: _LineReader(p) for role, p in procs.items()}
            deadline = time.monotonic() + RING_MATCH_TIMEOUT_S
            for role in RING_ROLES:
                line = readers[role].readline(deadline)
                if line != "matched":
                    raise BenchError(f"ring {name}: worker {role} did not report its endpoints matched "
                                     f"(got {line!r}):\n{_tail(work / f'{role}.err')}")
            matched_s = time.monotonic() - start
            a = procs["A"]
            assert a.stdin is not None
            a.stdin.write(b"go\n")
            a.stdin.flush()
            line = readers["A"].readline(time.monotonic() + 60.0 + cycles * 0.02)
            if line is None:
                raise BenchError(f"ring {name}: no result from A (exit code {a.poll()}):\n{_tail(work / 'A.err')}")
            try:
                result: dict[str, Any] = json.loads(line)
            except json.JSONDecodeError as exc:
                raise BenchError(f"ring {name}: A printed {line!r}, not a result") from exc
            got_result = True
        finally:
            for s in socks.values():
                s.close()
            codes = _stop_ring(procs, natural_s=5.0 if got_result else 0.0)
        result.update(worker_exit_codes=codes, transport=transport, executor=executor if transport == "rclpy" else None,
                      warmup=warmup, startup_to_matched_s=matched_s)
        if transport == "udp":
            result["payload_bytes"] = _payload_size()
        return result


# ---------------------------------------------------------------- report


def _machine() -> dict[str, Any]:
    from importlib import metadata

    def version(dist: str) -> str | None:
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            return None

    return {
        "nproc": os.cpu_count(),
        "cpus_usable": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "rclpy": version("ros-rclpy"),
        "rmw_fastrtps_cpp": version("ros-rmw-fastrtps-cpp"),
        "load_average_at_start": [round(v, 2) for v in os.getloadavg()],
    }


def _ms(us: Any) -> float | None:
    return us / 1e3 if isinstance(us, (int, float)) else None


def _ratio(a: float | None, b: float | None) -> float | None:
    return a / b if a and b else None


def _fmt(v: float | None) -> str:
    return "failed" if v is None else f"{v:,.0f}"


def _table(out: dict[str, Any]) -> str:
    rows = [] if "loop" not in out["suites"] else [
        ("loop, processes, recorded", out["loop_steps_per_s"], out["loop_steps_per_s_difference"]),
        ("loop, processes, unrecorded", out["loop_steps_per_s_unrecorded"],
         out["loop_steps_per_s_unrecorded_difference"]),
        ("loop, in-process, recorded", out["in_process_steps_per_s"], out["in_process_steps_per_s_difference"]),
        ("ring rclpy SingleThreadedExecutor", out["rclpy_ring_single_threaded_steps_per_s"], None),
        ("ring rclpy EventsExecutor", out["rclpy_ring_events_steps_per_s"], None),
        ("ring plain UDP", out["udp_ring_steps_per_s"], None),
    ]
    m = out["machine"]
    machine = f"{m['nproc']} cpus, Python {m['python']}, {m['platform']}"
    if "loop" in out["suites"]:
        lines = [f"rsw bench: {out['steps']} steps / ring cycles per measurement, best of {out['repeats']}; {machine}",
                 f"{'measurement':<36}{'steps/s':>10}{'by diff.':>10}"]
    else:
        lines = [f"rsw bench ({', '.join(out['suites'])}): {machine}"]
    for label, v, log_v in rows:
        lines.append(f"{label:<36}{_fmt(v):>10}{'' if log_v is None else _fmt(log_v):>10}")

    def r(v: float | None) -> str:
        return "n/a" if v is None else f"{v:.2f}"

    if "loop" in out["suites"]:
        lines.append(f"loop / fastest rclpy ring: recorded {r(out['ratio_loop_to_ring'])}, unrecorded "
                 f"{r(out['ratio_loop_unrecorded_to_ring'])}, in-process {r(out['ratio_in_process_to_ring'])}")
        def cpu(v: dict[str, float] | None) -> str:
            return "n/a" if not v else ", ".join(f"{k} {ms:.3f}" for k, ms in sorted(v.items()))

        hop = out["rclpy_ring_events_cpu_ms_per_hop"]
        lines.append(f"CPU ms per step: recorded {cpu(out['loop_cpu_ms_per_step'])}; unrecorded "
                     f"{cpu(out['loop_unrecorded_cpu_ms_per_step'])}; EventsExecutor ring per hop "
                     f"{'n/a' if hop is None else f'{hop:.3f}'}")
        lines.append("steps/s: N / the plant's own loop time in the N-step run; by diff.: (N - N/5) / "
                     "(wall(N) - wall(N/5)); rings: cycles/s after warm-up")
    rt = out.get("realtime")
    if rt:
        lines.append(f"real time {1000 / rt['period_ms']:.0f} Hz x {rt['steps']} steps: "
                     f"{rt['deadline_misses_without_dos']} misses without DoS "
                     f"({100 * (rt['miss_rate_without_dos'] or 0):.2f}%), {rt['dos_steps']} DoS drops; "
                     f"jitter p50 {rt['jitter_ms_p50']:.3f} ms, p99 {rt['jitter_ms_p99']:.3f} ms, "
                     f"max {rt['jitter_ms_max']:.3f} ms")
    lmi = out.get("lmi_seconds")
    if lmi:
        for key, v in lmi.items():
            if isinstance(v, dict) and "wall_s" in v:
                lines.append(f"LMI {key:<30} wall {v['wall_s']:.3f} s = compile {v['compile_s']:.3f} + solve "
                             f"{v['solve_s']:.3f} + other {v['other_s']:.3f}  feasible {v.get('feasible')}")
    st = out.get("stress")
    if st:
        for key, v in st.items():
            if isinstance(v, dict):
                lines.append(f"stress {key:<16} {st['runs']} x {st['steps']}: {v['with_monitor_s']:.2f} s "
                             f"({v['without_monitor_s']:.2f} s without the monitor; goal {st['goal_s']:.0f} s)")
    cl = out.get("cluster")
    if cl:
        lines.append(f"cluster: {cl['runs']} graph runs x {cl['steps']} steps, 1 worker {cl['one_worker_s']:.1f} s, "
                     f"2 workers {cl['two_workers_s']:.1f} s: speed-up {cl['speedup_two_over_one']:.2f} "
                     f"on {cl['cpus']} cpus")
    mo = out.get("moments")
    if mo:
        lines.append(f"moments {mo['scenario']} exact, {mo['unknowns']} unknowns: {mo['steps']} steps "
                     f"{1000 * mo['curve_s']:.1f} ms (goal {1000 * mo['curve_goal_s']:.0f} ms), periodic steady "
                     f"state {1000 * mo['steady_s']:.2f} ms (goal {1000 * mo['steady_goal_s']:.0f} ms); random dwell "
                     f"({mo['random_dwell']['unknowns']} unknowns) {mo['random_dwell']['curve_s']:.3f} s / "
                     f"{mo['random_dwell']['steady_s']:.3f} s, Gilbert-Elliott {mo['gilbert_elliott']['curve_s']:.3f} s"
                     f" / {mo['gilbert_elliott']['steady_s']:.4f} s")
    if out.get("monitor_step_us") is not None:
        lines.append(f"monitor step (controller node, scalar): {out['monitor_step_us']:.1f} us/slot wall, "
                     f"{out['monitor_step_cpu_us']:.1f} us/slot CPU")
    if out.get("sim_run_steps_per_s") is not None:
        lines.append(f"simulator 10,000 x 1,000: {out['sim_run_steps_per_s']:,.0f} run-steps/s wall, "
                     f"{out['sim_run_steps_per_cpu_s']:,.0f} per CPU second")
    for e in out["errors"]:
        lines.append(f"error: {e}")
    return "\n".join(lines)


def measure_realtime(period_ms: float, seconds: float, work: Path) -> dict[str, Any]:
    """100 Hz for 30 s by default: deadline misses the DoS does not explain, and period jitter."""
    from rsw_analysis import inspect_run

    steps = round(seconds * 1000.0 / period_ms)
    sc = scenario.load("example1").with_overrides(steps=steps)
    out = work / "realtime.mcap"
    launcher.run(sc, out, layout="processes", timing=launcher.Timing("realtime", period_ms, "hold"))
    s: dict[str, Any] = dict(inspect_run.inspect(out))
    keys = ("deadline_misses", "deadline_misses_without_dos", "miss_rate_without_dos", "jitter_ms_p50",
            "jitter_ms_p99", "jitter_ms_max")
    return {"period_ms": period_ms, "steps": steps, "dos_steps": s["dos_steps"], **{k: s[k] for k in keys}}


def _rss_kb(pid: int) -> int | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def _node_pids() -> dict[int, str]:
    out = subprocess.run(["pgrep", "-P", str(os.getpid())], capture_output=True, text=True).stdout.split()
    pids = {}
    for p in out:
        try:
            cmd = Path(f"/proc/{p}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"rsw_bringup.host" in cmd:
            pids[int(p)] = cmd[cmd.index(b"rsw_bringup.host") + 1].decode()
    return pids


def measure_soak(steps: int, work: Path) -> dict[str, Any]:
    """Long lockstep run: every message recorded, and each node's memory at start and end."""
    import threading

    from rsw_analysis import inspect_run

    samples: dict[str, list[tuple[float, int]]] = {}
    stop = threading.Event()

    def watch() -> None:
        t0 = time.monotonic()
        while not stop.wait(0.5):
            for pid, name in _node_pids().items():
                kb = _rss_kb(pid)
                if kb is not None:
                    samples.setdefault(name, []).append((time.monotonic() - t0, kb))

    th = threading.Thread(target=watch, daemon=True)
    th.start()
    out = work / "soak.mcap"
    try:
        res = launcher.run(scenario.load("example3").with_overrides(steps=steps), out, layout="processes")
    finally:
        stop.set()
        th.join()
    s = inspect_run.inspect(out)
    # "start" is the first sample after 5 s (imports, discovery and the first steps are done)
    mem = {}
    for name, series in samples.items():
        steady = [kb for t, kb in series if t >= 5.0] or [kb for _, kb in series]
        mem[name] = {"start_mb": steady[0] / 1024, "end_mb": steady[-1] / 1024,
                     "growth_mb": (steady[-1] - steady[0]) / 1024, "samples": len(series)}
    expected = {topics.STATE: steps + 1, topics.MEASUREMENT: steps, topics.CONTROL: steps, topics.EVENTS: steps}
    lost = {t: n - s["topics"].get(t, 0) for t, n in expected.items()}
    return {"steps": steps, "seconds": res.seconds, "complete": s["complete"], "lost": lost, "memory": mem,
            "max_growth_mb": max((m["growth_mb"] for m in mem.values()), default=None)}


def measure_parallel(steps: int, work: Path, n: int = 4) -> dict[str, Any]:
    """One `rsw run` alone, then n at once (separate domains): per-run steps/s and the aggregate."""
    rsw = Path(os.environ.get("RSW_ROOT", ".")) / "scripts" / "rsw"

    def start(i: int) -> subprocess.Popen[str]:
        return subprocess.Popen([str(rsw), "run", "example1", "--steps", str(steps), "--seed", str(i), "--json",
                                 "--out", str(work / f"par-{n}-{i}.mcap"), "--force"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def rates(procs: list[subprocess.Popen[str]]) -> list[float]:
        out = []
        for p in procs:
            stdout, stderr = p.communicate(timeout=600)
            if p.returncode != 0:
                raise BenchError(f"parallel run failed: {stderr.strip()[-300:]}")
            out.append(steps / json.loads(stdout.strip().splitlines()[-1])["seconds"])
        return out

    alone = rates([start(0)])[0]
    together = rates([start(i) for i in range(n)])
    return {"steps": steps, "runs": n, "alone_steps_per_s": alone, "each_steps_per_s": together,
            "aggregate_steps_per_s": sum(together), "slowdown_each": alone / min(together),
            "cpus": os.cpu_count(), "note": "seconds include start-up and discovery of each run"}


def measure_cluster(steps: int, work: Path, runs: int = 4) -> dict[str, Any]:
    """The same graph study on an embedded Dask cluster of one worker, then of two: the speed-up ratio.

    Both studies run back to back in this one call, so load from elsewhere hits both alike; each
    wall time includes the cluster's start (a few seconds) and every run's start-up and discovery.
    """
    from rsw_analysis.montecarlo import run_graph_mc
    from rsw_core import scenario

    sc = scenario.load("example1").with_overrides(steps=steps)
    walls = {}
    for n in (1, 2):
        t0 = time.monotonic()
        agg = run_graph_mc(sc, runs, work / f"cluster-{n}", progress=False, plot=False, cluster=f"local:{n}")
        walls[n] = time.monotonic() - t0
        if agg["runs_complete"] != runs or not agg["all_equal_simulator"]:
            raise BenchError(f"cluster study on {n} worker(s): {agg['runs_complete']} of {runs} runs complete")
    return {"runs": runs, "steps": steps, "one_worker_s": walls[1], "two_workers_s": walls[2],
            "speedup_two_over_one": walls[1] / walls[2], "cpus": os.cpu_count(),
            "note": "embedded LocalCluster, one thread per worker; wall includes cluster and run start-up"}


SUITES = ("loop", "realtime", "lmi", "sim", "stress", "moments", "soak", "parallel", "cluster")
DEFAULT_SUITES = ("loop", "realtime", "lmi", "sim", "stress", "moments", "parallel")


def main(args: argparse.Namespace) -> int:
    steps = int(args.steps)
    suites = [w.strip() for w in str(getattr(args, "only", None) or ",".join(DEFAULT_SUITES)).split(",")
              if w.strip()]
    if not suites or any(w not in SUITES for w in suites):
        print(f"rsw bench: error: --only must list some of {', '.join(SUITES)}", file=sys.stderr)
        return 2
    if steps < 50:
        print(f"rsw bench: error: --steps must be >= 50, got {steps}", file=sys.stderr)
        return 2
    warmup = max(200, steps // 10)
    machine = _machine()
    started = time.monotonic()
    details: dict[str, list[Any]] = {}
    errors: list[str] = []
    repeats = int(getattr(args, "repeats", REPEATS))

    repeated = {"ring_events", "loop", "loop_unrecorded", "ring_single", "in_process", "ring_udp"}

    def attempt(key: str, fn: Any, *a: Any, **kw: Any) -> None:
        if not args.json:  # only the loop suite repeats; the others run once
            count = f" ({len(details.get(key, [])) + 1}/{repeats})" if key in repeated else ""
            print(f"  measuring {key}{count} ...", file=sys.stderr, flush=True)
        try:
            details.setdefault(key, []).append(fn(*a, **kw))
        except INTERRUPTED:
            raise
        except (BenchError, launcher.RunError, OSError) as exc:
            details.setdefault(key, []).append(None)
            errors.append(f"{key}: {exc}")

    # Loop and rings alternate, so load from elsewhere on the machine hits both alike.
    # SIGINT/SIGTERM become an exception, so every run's and ring's cleanup happens.
    interruptible = launcher.interruptible
    try:
        with interruptible():
            for _ in range(repeats if "loop" in suites else 0):
                attempt("ring_events", measure_ring, "rclpy", steps, warmup, executor="events")
                with tempfile.TemporaryDirectory(prefix="rsw-bench-") as tmp:
                    work = Path(tmp)
                    attempt("loop", measure_loop, steps, "processes", True, work, "processes-recorded")
                    attempt("loop_unrecorded", measure_loop, steps, "processes", False, work, "processes-unrecorded")
                    attempt("ring_single", measure_ring, "rclpy", steps, warmup, executor="single")
                    attempt("in_process", measure_loop, steps * IN_PROCESS_STEPS, "in-process", True, work,
                            "in-process-recorded")
                attempt("ring_udp", measure_ring, "udp", steps, warmup)
            if "realtime" in suites:
                with tempfile.TemporaryDirectory(prefix="rsw-bench-rt-") as tmp:
                    attempt("realtime", measure_realtime, float(args.period_ms), float(args.rt_seconds), Path(tmp))
            if "lmi" in suites:
                from rsw_tools.reproduce import lmi_bench

                attempt("lmi", lmi_bench)
            if "parallel" in suites:
                with tempfile.TemporaryDirectory(prefix="rsw-bench-par-") as tmp:
                    attempt("parallel", measure_parallel, 5 * steps, Path(tmp))
            if "cluster" in suites:
                with tempfile.TemporaryDirectory(prefix="rsw-bench-cluster-") as tmp:
                    attempt("cluster", measure_cluster, steps, Path(tmp))
            if "soak" in suites:
                with tempfile.TemporaryDirectory(prefix="rsw-bench-soak-") as tmp:
                    attempt("soak", measure_soak, int(args.soak_steps), Path(tmp))
            if "loop" in suites or "sim" in suites:
                from rsw_bench.bench_sim import monitor_step_bench

                attempt("monitor_step", monitor_step_bench)
            if "sim" in suites:
                from rsw_bench.bench_sim import sim_bench

                attempt("sim", sim_bench)
            if "stress" in suites:
                from rsw_bench.bench_sim import stress_bench

                attempt("stress", stress_bench)
            if "moments" in suites:
                from rsw_bench.bench_sim import moments_bench

                attempt("moments", moments_bench)
    except (INTERRUPTED, KeyboardInterrupt):
        print("rsw bench: interrupted; all nodes and ring workers stopped", file=sys.stderr)
        return 130

    def rate(key: str, field: str) -> float | None:
        """Best of the repeats: the one least disturbed by the rest of the machine."""
        return max((r[field] for r in details.get(key, []) if r and r.get(field)), default=None)

    single = rate("ring_single", "cycles_per_s")
    events = rate("ring_events", "cycles_per_s")
    ring = max((v for v in (single, events) if v), default=None)
    loop = rate("loop", "steps_per_s")
    loop_unrec = rate("loop_unrecorded", "steps_per_s")
    in_proc = rate("in_process", "steps_per_s")
    def cpu_of(key: str, field: str, rate_field: str = "steps_per_s") -> Any:
        """`field` of the fastest repeat: the CPU behind the figure reported."""
        rows = [r for r in details.get(key, []) if r and r.get(rate_field)]
        return (max(rows, key=lambda r: r[rate_field]).get(field) or None) if rows else None

    sim = (details.get("sim") or [None])[0]
    sim_big = sim["simulator"].get(max(sim["simulator"], key=int)) if sim and sim.get("simulator") else None
    mon = (details.get("monitor_step") or [None])[0]
    out: dict[str, Any] = {
        "suites": suites,
        "steps": steps,
        "repeats": repeats,
        "loop_steps_per_s": loop,
        "loop_steps_per_s_unrecorded": loop_unrec,
        "in_process_steps_per_s": in_proc,
        # The same runs by the difference method (two runs' wall times), a cross-check with start-up jitter.
        "loop_steps_per_s_difference": rate("loop", "steps_per_s_difference"),
        "loop_steps_per_s_unrecorded_difference": rate("loop_unrecorded", "steps_per_s_difference"),
        "in_process_steps_per_s_difference": rate("in_process", "steps_per_s_difference"),
        "rclpy_ring_steps_per_s": ring,
        "rclpy_ring_executor": None if ring is None else ("events" if ring == events else "single"),
        "rclpy_ring_single_threaded_steps_per_s": single,
        "rclpy_ring_events_steps_per_s": events,
        "udp_ring_steps_per_s": rate("ring_udp", "cycles_per_s"),
        "ratio_loop_to_ring": _ratio(loop, ring),
        "ratio_loop_unrecorded_to_ring": _ratio(loop_unrec, ring),
        "ratio_in_process_to_ring": _ratio(in_proc, ring),
        # CPU per step of each node process (ms, all threads; the difference of the N- and N/5-step runs)
        # and per cycle of one ring process (ms, over its timed cycles): what bounds a serial chain.
        "loop_cpu_ms_per_step": cpu_of("loop", "cpu_ms_per_step"),
        "loop_unrecorded_cpu_ms_per_step": cpu_of("loop_unrecorded", "cpu_ms_per_step"),
        "in_process_cpu_ms_per_step": cpu_of("in_process", "cpu_ms_per_step"),
        "rclpy_ring_events_cpu_ms_per_hop": _ms(cpu_of("ring_events", "cpu_us_per_cycle", "cycles_per_s")),
        # The simulator at its largest size (10,000 x 1,000): wall and CPU run-steps/s.
        "sim_run_steps_per_s": sim_big["run_steps_per_s"] if sim_big else None,
        "sim_run_steps_per_cpu_s": sim_big["run_steps_per_cpu_s"] if sim_big else None,
        # The controller node's monitor step (rsw_core.monitor.step, scalar), us per slot, wall and CPU.
        "monitor_step_us": mon["us_per_slot"] if mon else None,
        "monitor_step_cpu_us": mon["cpu_us_per_slot"] if mon else None,
        "method": {
            "loop": "N / wall seconds between the plant's 'starting' and 'ran N steps' log lines of the N-step "
                    "run (its x(0) to x(N); start-up, discovery and finalization outside)",
            "loop_difference": "(N - N/5) / (wall seconds of N-step run - wall seconds of N/5-step run), "
                               "launcher.run wall time, start-up and discovery cancel (with both runs' jitter)",
            "best_of": f"each figure is the best of {repeats} interleaved repeats (all in details)",
            "ring": f"three unpinned processes A->B->C->A, one token, {warmup} warm-up cycles, then "
                    f"{steps} timed cycles at A",
        },
        "realtime": (details.get("realtime") or [None])[0],
        "lmi_seconds": (details.get("lmi") or [None])[0],
        "simulator": sim,
        "stress": (details.get("stress") or [None])[0],
        "moments": (details.get("moments") or [None])[0],
        "soak": (details.get("soak") or [None])[0],
        "cluster": (details.get("cluster") or [None])[0],
        "parallel": (details.get("parallel") or [None])[0],
        "machine": machine,
        "bench_seconds": time.monotonic() - started,
        "load_average_at_end": [round(v, 2) for v in os.getloadavg()],
        "errors": errors,
        "details": details,
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(_table(out))
    return 1 if errors else 0
