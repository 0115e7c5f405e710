"""The machine is shared: a crashed run must not poison the next, runs from two checkouts must not
touch each other's files, and a loaded machine must not change any result.
"""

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

from integration.procs import alive, children, cmdline, steps_recorded
from integration.readers import read_mcap_ros2
from integration.test_faults import shm_of, start_long_run
from integration.test_graph import arrays
from rsw_bringup import shm
from rsw_core import scenario
from rsw_core.simulate import simulate


def equals_simulator(path: Path, steps: int, seed: int) -> bool:
    got = arrays(read_mcap_ros2(path)[0])
    ref = simulate(scenario.load("example1").with_overrides(steps=steps, seed=seed), runs=1)
    return bool(np.array_equal(got["x"], ref.x[0]) and np.array_equal(got["u"], ref.u[0]))


def crash(out: Path, rsw_cmd: Path = RSW) -> set[str]:
    """The issue's crash, as bad as it gets: the controller stopped while the others wait on it,
    then the launcher SIGKILLed first and every node after it. Returns the run's shm files."""
    proc = start_long_run(out, 200_000, rsw_cmd=rsw_cmd, min_bytes=1)
    deadline = time.monotonic() + 120
    while steps_recorded(children(proc.pid)) < 100 and time.monotonic() < deadline:
        time.sleep(0.1)
    kids = children(proc.pid)
    os.kill(next(p for p in kids if " controller " in cmdline(p)), signal.SIGSTOP)
    time.sleep(1.0)
    ours = shm_of(kids)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    deadline = time.monotonic() + 10
    while any(alive(p) for p in kids) and time.monotonic() < deadline:
        time.sleep(0.05)
    survivors = [p for p in kids if alive(p)]
    for p in survivors:
        with contextlib.suppress(ProcessLookupError):
            os.kill(p, signal.SIGKILL)
    assert not survivors, "node processes outlived their SIGKILLed launcher (a stopped one included)"
    return ours


def test_a_crashed_run_does_not_poison_the_next(tmp_path: Path) -> None:
    ours = crash(tmp_path / "crash.mcap")
    left = ours & shm.files()
    assert left, "the crash left no shared-memory files behind: it did not reproduce the issue"
    res = rsw("run", "example1", "--steps", "300", "--json", "--out", str(tmp_path / "good.mcap"), timeout=120)
    assert res.returncode == 0, res.stderr
    assert equals_simulator(tmp_path / "good.mcap", 300, 1)
    # the crash's files are gone now (a file of the same name may have been made anew by a live run)
    still = (left & shm.files()) - shm.in_use()
    assert not still, f"stale files of the crashed run survived the next run: {sorted(still)}"


@pytest.fixture
def second_checkout(tmp_path: Path) -> Path:
    """A second clone of this repository, reusing this checkout's built environment."""
    other = tmp_path / "second"
    subprocess.run(["git", "clone", "-q", "--no-hardlinks", str(ROOT), str(other)], check=True, timeout=120)
    (other / ".venv").symlink_to(ROOT / ".venv")
    (other / "ros2_ws" / "install").symlink_to(ROOT / "ros2_ws" / "install")
    return other


def test_runs_from_two_checkouts_at_once(tmp_path: Path, second_checkout: Path) -> None:
    """Checkout A runs while checkout B crashes a run and then runs twice more: nothing B does
    (its crash, its clean-up of stale files before and after each run) touches A."""
    b_rsw = second_checkout / "scripts" / "rsw"
    a = subprocess.Popen([str(RSW), "run", "example1", "--steps", "4000", "--seed", "3", "--json", "--out",
                          str(tmp_path / "a.mcap")], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         cwd=ROOT)
    crash(tmp_path / "b-crash.mcap", rsw_cmd=b_rsw)
    for i in range(2):
        res = subprocess.run([str(b_rsw), "run", "example1", "--steps", "300", "--seed", str(10 + i), "--json",
                              "--out", str(tmp_path / f"b{i}.mcap")], capture_output=True, text=True, timeout=180,
                             cwd=second_checkout)
        assert res.returncode == 0, res.stderr
        assert equals_simulator(tmp_path / f"b{i}.mcap", 300, 10 + i)
    out, err = a.communicate(timeout=300)
    assert a.returncode == 0, err
    assert json.loads(out.strip().splitlines()[-1])["complete"]
    assert equals_simulator(tmp_path / "a.mcap", 4000, 3)


def test_both_cores_busy(tmp_path: Path) -> None:
    """Two spinning processes (they end by themselves) keep both cores busy; a run and a small
    Monte Carlo through the graph still equal the simulator."""
    spin = "import time\nt = time.monotonic() + 240\nwhile time.monotonic() < t:\n    pass\n"
    spinners = [subprocess.Popen([sys.executable, "-c", spin]) for _ in range(2)]
    try:
        res = rsw("run", "example1", "--steps", "500", "--seed", "4", "--json", "--out", str(tmp_path / "r.mcap"),
                  timeout=200)
        assert res.returncode == 0, res.stderr
        assert equals_simulator(tmp_path / "r.mcap", 500, 4)
        res = rsw("run", "example1", "--runs", "3", "--steps", "200", "--json", "--out", str(tmp_path / "mc"),
                  timeout=300)
        assert res.returncode == 0, res.stderr
        agg = json.loads((tmp_path / "mc" / "aggregate.json").read_text())
        assert agg["runs_complete"] == 3 and agg["all_equal_simulator"], agg["failed"]
    finally:
        for p in spinners:
            p.kill()
            p.wait()
