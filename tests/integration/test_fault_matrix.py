"""docs/FAULTS.md, cell by cell: every node x every fault through `rsw run`, on real processes.

Each fault is one test that starts four long runs at once (each on its own leased domain),
one per victim node, applies the fault to that node once the run has recorded a chunk, and
checks what the matrix says: exit code, message, what the file holds, and that no process of
the run is left (a stopped one included). Disk full is a run-level fault of the output folder:
a small tmpfs the test mounts.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from conftest import ROOT, RSW

from integration.procs import alive, children, cmdline, holders, steps_recorded
from rsw_analysis import inspect_run
from rsw_graph import topics

NODES = ("plant", "attacker", "controller", "recorder")
# The stopped-node cell's watchdog limit. 2 s once took a recorder starved by the other 15 processes
# (four runs at once on two cores: plant 354 steps, recorder 115) for a stopped one, before any signal.
STALL_S = 5
FAULT_AT = 300  # "exit with an error": the node raises once it has handled this many steps
INJECT = Path(__file__).with_name("faultinject")


@dataclass
class Run:
    victim: str
    out: Path
    proc: subprocess.Popen[str]
    kids: list[int]
    rc: int | None = None
    stderr: str = ""

    def pid_of(self, node: str) -> int:
        return next(p for p in self.kids if f" {node} " in cmdline(p))


def start(victim: str, out: Path, env: dict[str, str] | None = None, stall_s: float | None = None,
          layout: tuple[str, ...] = ()) -> Run:
    """A long run; the watchdog's limit is the default unless stall_s is given."""
    extra = [*layout, *(["--stall-timeout", str(stall_s)] if stall_s else [])]
    proc = subprocess.Popen([str(RSW), "run", "example3", "--steps", "200000", "--out", str(out), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env)
    return Run(victim, out, proc, [])


def wait_running(runs: list[Run], steps: int = 300, chunk_for: tuple[str, ...] = ()) -> None:
    """Until each run has its four node processes and `steps` recorded steps; for the victims in
    chunk_for also a first 256 KiB chunk on disk (a SIGKILLed recorder leaves only whole chunks)."""
    deadline = time.monotonic() + 120
    for r in runs:
        min_bytes = 270_000 if r.victim in chunk_for else 0
        while time.monotonic() < deadline:
            assert r.proc.poll() is None, r.proc.communicate()[1]
            r.kids = children(r.proc.pid)
            if (len(r.kids) == 4 and steps_recorded(r.kids) >= steps and r.out.exists()
                    and r.out.stat().st_size >= min_bytes):
                break
            time.sleep(0.1)
        assert time.monotonic() < deadline, f"{r.victim}: the run made no progress in 120 s"


def finish(runs: list[Run]) -> None:
    for r in runs:
        _, r.stderr = r.proc.communicate(timeout=90)
        r.rc = r.proc.returncode
        assert "Traceback" not in r.stderr.split("\n")[0]
        assert not any(alive(p) for p in r.kids), f"{r.victim}: a node process outlived the run"


@pytest.fixture
def four(tmp_path: Path) -> Iterator[list[Run]]:
    runs: list[Run] = []
    yield runs
    for r in runs:  # a failed assertion must not leave a long run behind
        if r.proc.poll() is None:
            r.proc.send_signal(signal.SIGINT)
            r.proc.wait(timeout=60)


def finalized(out: Path) -> dict:
    run = inspect_run.inspect(out)
    assert not run["complete"] and not run["truncated"], run
    assert 0 < run["steps"] < run["planned_steps"]
    assert run["recorder_result"]["steps_recorded"] == run["steps"]
    return run


FAULTS = {
    "sigkill": [signal.SIGKILL],
    "sigstop": [signal.SIGSTOP],
    "sigstop_sigkill": [signal.SIGSTOP, signal.SIGKILL],
    "sigint": [signal.SIGINT],
}


@pytest.mark.parametrize("fault", list(FAULTS))
def test_signal_to_each_node(tmp_path: Path, four: list[Run], fault: str) -> None:
    four.extend(start(n, tmp_path / f"{n}.mcap", stall_s=STALL_S if fault == "sigstop" else None) for n in NODES)
    wait_running(four, chunk_for=("recorder",) if signal.SIGKILL in FAULTS[fault] else ())
    t0 = time.monotonic()
    for r in four:
        for i, sig in enumerate(FAULTS[fault]):
            if i:
                time.sleep(0.5)  # stopped first, killed before the watchdog's limit
            os.kill(r.pid_of(r.victim), sig)
    finish(four)
    assert time.monotonic() - t0 < 60
    for r in four:
        first = r.stderr.strip().splitlines()[0]
        assert r.rc == 1, r.stderr
        if fault == "sigstop":
            assert f"no progress for {STALL_S} s: '{r.victim}' stopped" in first, first
        elif fault == "sigint":
            assert f"node process '{r.victim}' exited with code 130 (stopped by SIGINT or SIGTERM)" in first, first
        else:
            assert f"node process '{r.victim}' exited with code -9 (SIGKILL)" in first, first
        if r.victim == "recorder" and fault in ("sigkill", "sigstop_sigkill"):
            run = inspect_run.inspect(r.out)
            assert run["truncated"] and not run["complete"] and run["steps"] > 0
            assert "truncated" in r.stderr
        else:
            finalized(r.out)
            assert "finalized, marked incomplete" in r.stderr


def test_each_node_exiting_with_an_error(tmp_path: Path, four: list[Run]) -> None:
    env = {**os.environ, "PYTHONPATH": f"{INJECT}:{os.environ.get('PYTHONPATH', '')}"}
    four.extend(start(n, tmp_path / f"{n}.mcap", {**env, "RSW_TEST_FAULT": f"{n}:{FAULT_AT}"}) for n in NODES)
    finish(four)
    for r in four:
        first = r.stderr.strip().splitlines()[0]
        assert r.rc == 1, r.stderr
        assert (f"node process '{r.victim}' exited with code 1 before the run completed: "
                f"error in {r.victim}: InjectedFault: fault injected by the test") in first, first
        run = finalized(r.out)
        # the recorder's callbacks see every topic: FAULT_AT messages are FAULT_AT / 5 steps. Another
        # victim's file may lag its fault: the recorder may be up to RECORDER_WINDOW steps behind the
        # plant, and the samples a dead writer had not yet delivered die with it (282 of 300 was seen).
        want = FAULT_AT // len(topics.PER_STEP) if r.victim == "recorder" else FAULT_AT - topics.RECORDER_WINDOW
        assert run["steps"] >= want - 1, (r.victim, run["steps"])


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    mnt = tmp_path / "disk"
    mnt.mkdir()
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mnt)], capture_output=True, text=True)
    if res.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here: {res.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def test_disk_full_on_the_output_folder(small_disk: Path, four: list[Run]) -> None:
    out = small_disk / "full.mcap"
    four.append(start("recorder", out))
    finish(four)
    r = four[0]
    first = r.stderr.strip().splitlines()[0]
    assert r.rc == 1, r.stderr
    assert "node process 'recorder' exited with code 1" in first and "disk full" in first, first
    run = finalized(out)
    assert "disk full" in run["recorder_result"]["error"]
    assert out.stat().st_size < 1024 * 1024


def test_disk_full_in_process(small_disk: Path, four: list[Run]) -> None:
    """The same cell for --in-process, whose records a writer process builds (rsw_bringup.filewriter):
    the recorder still stops with what fits, counting what the pipe holds, and no process holds the file."""
    out = small_disk / "full.mcap"
    four.append(start("recorder", out, layout=("--in-process",)))
    finish(four)
    r = four[0]
    first = r.stderr.strip().splitlines()[0]
    assert r.rc == 1, r.stderr
    assert ("node process 'plant+attacker+controller+recorder' exited with code 1" in first
            and "disk full" in first), first
    run = finalized(out)
    assert "disk full" in run["recorder_result"]["error"]
    assert not holders(out), "a process still holds the file"
