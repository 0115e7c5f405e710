"""Faults and hostile input on the real graph: rogue publishers, killed nodes, signals, parallel runs."""

from __future__ import annotations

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

from integration.readers import read_mcap_ros2
from integration.test_graph import arrays
from rsw_bringup import inspect_run, launcher
from rsw_core import scenario
from rsw_core.simulate import simulate
from rsw_graph import topics


def children(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout.split()
    return [int(p) for p in out]


def cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}").exists() and "zombie" not in Path(f"/proc/{pid}/status").read_text().lower()


def start_long_run(out: Path, steps: int = 200_000, *extra: str) -> subprocess.Popen[str]:
    """Start a long run and return once its nodes are up and at least two chunks are on disk."""
    proc = subprocess.Popen([str(RSW), "run", "example3", "--steps", str(steps), "--out", str(out), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    deadline = time.monotonic() + 60
    while len(children(proc.pid)) < 4 and time.monotonic() < deadline:
        time.sleep(0.05)
    # The recorder writes 256 KiB chunks and flushes every 0.5 s: wait for real progress, not a
    # fixed time, so a loaded machine cannot make the run look empty.
    while (not out.exists() or out.stat().st_size < 600_000) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert out.exists() and out.stat().st_size >= 600_000, "the long run made no progress in 60 s"
    return proc


def test_rogue_publisher_is_rejected_counted_and_recorded(tmp_path: Path) -> None:
    out = tmp_path / "rogue.mcap"
    dom = 61
    run = subprocess.Popen([str(RSW), "run", "example3", "--steps", "4000", "--out", str(out), "--json",
                            "--domain-id", str(dom)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True, cwd=ROOT)
    env = launcher.ros_env(dom)
    rogue = subprocess.run([sys.executable, str(Path(__file__).with_name("rogue.py")), "--seconds", "2"],
                           env=env, capture_output=True, text=True, timeout=60)
    _, stderr = run.communicate(timeout=120)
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
    text = " ".join(st.message for d in diags for st in d.status)
    for why in ("out of order", "not finite", "length"):
        assert why in text, why
    assert json.loads(meta["rsw_result"]["complete"]) is True


def test_sigkill_of_a_node_stops_the_run(tmp_path: Path) -> None:
    out = tmp_path / "killed.mcap"
    shm_before = launcher.shm_files()
    proc = start_long_run(out)
    kids = children(proc.pid)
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
    leftover = launcher.shm_files() - shm_before - launcher._shm_in_use()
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
        assert sum(summary.statistics.channel_message_counts.values()) == len(topics.PER_STEP) * 1500 + 1
        got = arrays(read_mcap_ros2(tmp_path / f"p{s}.mcap")[0])
        ref = simulate(scenario.load("example1").with_overrides(steps=1500, seed=s), runs=1)
        assert np.array_equal(got["x"], ref.x[0])


def test_repeated_launches_lose_nothing(tmp_path: Path) -> None:
    for i in range(20):
        res = rsw("run", "example1", "--steps", "50", "--seed", str(i), "--json", "--out",
                  str(tmp_path / f"r{i}.mcap"), timeout=60)
        assert res.returncode == 0, res.stderr
        s = json.loads(res.stdout.strip().splitlines()[-1])
        assert s["complete"] and s["topics"]["/rsw/plant/state"] == 51
