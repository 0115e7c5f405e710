"""The --in-process recorder's writer process (rsw_bringup.filewriter) under faults, through `rsw run`.

docs/FAULTS.md, "The writer process": each fault is applied to a long in-process run once its
file has a chunk on disk; the run must end with the reason, leave no process, and leave a file
rsw inspect reads.
"""

from __future__ import annotations

import signal
import subprocess
import time
from pathlib import Path

import pytest
from conftest import ROOT, RSW

from integration.procs import alive, children, cmdline
from rsw_analysis import inspect_run

WRITER = "rsw_bringup.filewriter"


def start(out: Path) -> subprocess.Popen[str]:
    return subprocess.Popen([str(RSW), "run", "example3", "--steps", "200000", "--in-process", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)


def running(proc: subprocess.Popen[str], out: Path) -> tuple[int, int]:
    """(host pid, writer pid) once the run's file has its first 256 KiB chunk on disk."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()[1]
        hosts = children(proc.pid)
        writers = [w for h in hosts for w in children(h) if WRITER in cmdline(w)]
        if len(hosts) == 1 and len(writers) == 1 and out.exists() and out.stat().st_size >= 270_000:
            return hosts[0], writers[0]
        time.sleep(0.1)
    raise AssertionError("the in-process run wrote no chunk in 120 s")


def end(proc: subprocess.Popen[str], pids: tuple[int, int]) -> tuple[int, str]:
    try:
        _, err = proc.communicate(timeout=90)
    finally:
        if proc.poll() is None:
            proc.kill()
    time.sleep(0.5)  # the kernel's PR_SET_PDEATHSIG: the writer's end follows its host's
    assert not any(alive(p) for p in pids), "a process of the run outlived it"
    assert "Traceback" not in err.split("\n")[0]
    return proc.returncode, err


@pytest.mark.parametrize("fault", ["sigkill", "sigstop"])
def test_a_failed_writer_process_ends_the_run_with_its_reason(tmp_path: Path, fault: str) -> None:
    out = tmp_path / "run.mcap"
    proc = start(out)
    host, writer = running(proc, out)
    t0 = time.monotonic()
    with_signal = signal.SIGKILL if fault == "sigkill" else signal.SIGSTOP
    subprocess.run(["kill", f"-{with_signal.name[3:]}", str(writer)], check=True)
    rc, err = end(proc, (host, writer))
    first = err.strip().splitlines()[0]
    assert rc == 1, err
    assert "node process 'plant+attacker+controller+recorder' exited with code 1" in first, first
    why = "exited with signal 9" if fault == "sigkill" else "took no data for 5 s"
    assert f"the MCAP writer process (pid {writer}) {why}" in first, first
    assert time.monotonic() - t0 < (10 if fault == "sigkill" else 20)  # before the 10 s stall limit would
    run = inspect_run.inspect(out)
    assert run["truncated"] and 0 < run["steps"] < 200_000, run  # cut at its last whole chunk, as written


def test_a_stopped_in_process_run_finalizes_its_file_through_the_writer_process(tmp_path: Path) -> None:
    out = tmp_path / "run.mcap"
    proc = start(out)
    pids = running(proc, out)
    proc.send_signal(signal.SIGINT)
    rc, err = end(proc, pids)
    assert rc == 130, err
    run = inspect_run.inspect(out)
    assert not run["truncated"] and not run["complete"], run
    assert 0 < run["steps"] == run["recorder_result"]["steps_recorded"] < 200_000


def test_a_killed_host_takes_its_writer_process_with_it(tmp_path: Path) -> None:
    out = tmp_path / "run.mcap"
    proc = start(out)
    host, writer = running(proc, out)
    subprocess.run(["kill", "-STOP", str(writer)], check=True)  # even a stopped one
    subprocess.run(["kill", "-KILL", str(host)], check=True)
    rc, err = end(proc, (host, writer))
    assert rc == 1 and "exited with code -9 (SIGKILL)" in err.strip().splitlines()[0], err
    assert inspect_run.inspect(out)["steps"] > 0
