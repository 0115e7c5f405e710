"""Faults and hostile input on the real graph: rogue publishers, killed nodes, signals, parallel runs."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, RSW, rsw
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from integration.procs import alive, children, cmdline, free_domain, steps_recorded
from integration.readers import read_mcap_ros2
from integration.test_graph import arrays
from rsw_analysis import inspect_run
from rsw_bringup import launcher, shm
from rsw_core import scenario
from rsw_core.simulate import simulate
from rsw_graph import topics


def shm_of(pids: list[int]) -> set[str]:
    """The Fast DDS files these processes map or hold open: their run's own files."""
    names: set[str] = set()
    for pid in pids:
        with contextlib.suppress(OSError):
            for line in Path(f"/proc/{pid}/maps").read_text().splitlines():
                if "/dev/shm/" in line and "fastrtps" in line:
                    names.add(line.rsplit("/", 1)[-1])
        with contextlib.suppress(OSError):
            for fd in Path(f"/proc/{pid}/fd").iterdir():
                with contextlib.suppress(OSError):
                    target = os.readlink(fd)
                    if target.startswith("/dev/shm/") and "fastrtps" in target:
                        names.add(target.rsplit("/", 1)[-1])
    return names


def start_long_run(out: Path, steps: int = 200_000, *extra: str, rsw_cmd: Path = RSW,
                   min_bytes: int = 600_000) -> subprocess.Popen[str]:
    """Start a long run and return once its nodes are up and min_bytes (two chunks) are on disk."""
    proc = subprocess.Popen([str(rsw_cmd), "run", "example3", "--steps", str(steps), "--out", str(out), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=rsw_cmd.parents[1])
    deadline = time.monotonic() + 120
    while len(children(proc.pid)) < 4 and time.monotonic() < deadline:
        time.sleep(0.05)
    # The recorder writes 256 KiB chunks and flushes every 0.5 s: wait for real progress, not a
    # fixed time, so a loaded machine cannot make the run look empty.
    while (not out.exists() or out.stat().st_size < min_bytes) and time.monotonic() < deadline:
        time.sleep(0.1)
    if not (out.exists() and out.stat().st_size >= min_bytes):
        proc.send_signal(signal.SIGINT)  # never leave a 200,000-step run behind
        proc.communicate(timeout=60)
        raise AssertionError("the long run made no progress in 120 s")
    return proc


def test_rogue_publisher_is_rejected_counted_and_recorded(tmp_path: Path) -> None:
    out = tmp_path / "rogue.mcap"
    dom = free_domain()
    run = subprocess.Popen([str(RSW), "run", "example3", "--steps", "4000", "--out", str(out), "--json",
                            "--domain-id", str(dom)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True, cwd=ROOT)
    # The rogue's burst must meet running nodes: a fresh clone's first run can take seconds to start.
    deadline = time.monotonic() + 120
    while steps_recorded(children(run.pid)) < 50 and time.monotonic() < deadline and run.poll() is None:
        time.sleep(0.1)
    env = launcher.ros_env(dom)
    rogue = subprocess.run([sys.executable, str(Path(__file__).with_name("rogue.py")), "--seconds", "2"],
                           env=env, capture_output=True, text=True, timeout=60)
    _, stderr = run.communicate(timeout=300)
    assert run.returncode == 0, stderr
    assert "rogue sent" in rogue.stdout, rogue.stderr
    msgs, meta, _ = read_mcap_ros2(out)
    got = arrays(msgs)
    ref = simulate(scenario.load("example3").with_overrides(steps=4000), runs=1)
    assert np.array_equal(got["x"], ref.x[0]) and np.array_equal(got["u"], ref.u[0]), "rogue data reached the loop"
    with open(out, "rb") as f:
        diags = [d for _s, ch, _m, d in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()
                 if ch.topic == "/rsw/diagnostics"]
    reasons = {(st.name, st.values[0].value) for d in diags for st in d.status}
    assert ("rsw_controller", "/rsw/controller/measurement") in reasons
    assert ("rsw_plant", "/rsw/plant/control") in reasons
    # Issue 21: without the run's origin tag they are foreign before any content check (those
    # are unit-tested: validate_control / validate_measurement), counted and recorded apart.
    text = " ".join(st.message for d in diags for st in d.status)
    assert "foreign messages ignored" in text
    assert json.loads(meta["rsw_result"]["complete"]) is True
    # What of the rogue's 2 s burst reached the recorder before the rogue exited varies (test_hostile
    # checks the recording of foreign traffic); whatever it holds, inspect counts it the same.
    foreign = json.loads(meta["rsw_result"].get("foreign", "{}"))
    assert inspect_run.inspect(out)["foreign_messages"] == foreign


def test_sigkill_of_a_node_stops_the_run(tmp_path: Path) -> None:
    out = tmp_path / "killed.mcap"
    proc = start_long_run(out)
    kids = children(proc.pid)
    ours = shm_of(kids)
    victim = next(p for p in kids if " controller " in cmdline(p))
    os.kill(victim, signal.SIGKILL)
    t0 = time.monotonic()
    _, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 1
    assert time.monotonic() - t0 < 8.0  # noticed within 20 ms; the rest is the others' shutdown
    assert "'controller'" in stderr and "-9" in stderr and "Traceback" not in stderr
    assert not any(alive(p) for p in kids), "a node process outlived the launcher"
    run = inspect_run.inspect(out)
    assert not run["complete"] and not run["truncated"] and 0 < run["steps"] < run["planned_steps"]
    # Only this run's files count: other runs on the machine (other checkouts too) may leave theirs.
    leftover = (ours & shm.files()) - shm.in_use()
    assert not leftover, f"shared-memory files left behind: {sorted(leftover)}"


def test_sigkill_of_the_recorder_leaves_a_truncated_readable_file(tmp_path: Path) -> None:
    out = tmp_path / "rec-killed.mcap"
    proc = start_long_run(out)
    kids = children(proc.pid)
    victim = next(p for p in kids if " recorder " in cmdline(p))
    os.kill(victim, signal.SIGKILL)
    _, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 1 and "'recorder'" in stderr and "truncated" in stderr
    assert not any(alive(p) for p in kids)
    run = inspect_run.inspect(out)
    assert run["truncated"] and not run["complete"] and run["steps"] > 0


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_to_launcher_finalizes_the_file(tmp_path: Path, sig: signal.Signals, code: int) -> None:
    out = tmp_path / f"sig{int(sig)}.mcap"
    proc = start_long_run(out)
    kids = children(proc.pid)
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=30)
    assert proc.returncode == code, stderr
    assert not any(alive(p) for p in kids)
    run = inspect_run.inspect(out)
    assert not run["truncated"] and not run["complete"]
    recorded = run["recorder_result"]["steps_recorded"]
    assert 0 < recorded < run["planned_steps"] and f"{recorded} of" in stderr


def test_four_runs_at_once_stay_isolated(tmp_path: Path) -> None:
    procs = [subprocess.Popen([str(RSW), "run", "example1", "--steps", "1500", "--seed", str(s), "--json",
                               "--out", str(tmp_path / f"p{s}.mcap")], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, cwd=ROOT) for s in range(4)]
    results = []
    for p in procs:
        stdout, stderr = p.communicate(timeout=300)
        assert p.returncode == 0, stderr
        results.append(json.loads(stdout.strip().splitlines()[-1]))
    assert len({r["domain_id"] for r in results}) == 4
    for s, r in enumerate(results):
        _, meta, summary = read_mcap_ros2(tmp_path / f"p{s}.mcap")
        assert json.loads(meta["rsw_run"]["run_id"]) == r["run_id"]
        loop = {cid for cid, ch in summary.channels.items() if ch.topic in topics.PER_STEP}
        assert sum(n for cid, n in summary.statistics.channel_message_counts.items() if cid in loop) == \
            len(topics.PER_STEP) * 1500 + 1
        got = arrays(read_mcap_ros2(tmp_path / f"p{s}.mcap")[0])
        ref = simulate(scenario.load("example1").with_overrides(steps=1500, seed=s), runs=1)
        assert np.array_equal(got["x"], ref.x[0])


def test_repeated_launches_lose_nothing(tmp_path: Path) -> None:
    """Back-to-back launches (a soak of many more is `rsw bench --only soak`): each complete, and none
    leaves shared-memory files behind for the next."""
    from rsw_bringup import shm

    for i in range(8):
        res = rsw("run", "example1", "--steps", "50", "--seed", str(i), "--json", "--out",
                  str(tmp_path / f"r{i}.mcap"), timeout=60)
        assert res.returncode == 0, res.stderr
        s = json.loads(res.stdout.strip().splitlines()[-1])
        assert s["complete"] and s["topics"]["/rsw/plant/state"] == 51
        # Other programs' live groups are locked or mapped; a group of ours left behind would be neither.
        left = shm.stale_groups(min_age_s=0)
        assert not left, f"launch {i} left Fast DDS files behind: {sorted(left)}"
