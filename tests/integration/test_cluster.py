"""Studies on a Dask cluster: a real scheduler and two real workers (`dask scheduler`, `dask worker`
processes over TCP on localhost), and the embedded LocalCluster. Each worker runs whole graph runs
on its own domains; the client gets each run's file and states back.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import pytest
from conftest import ROOT, RSW, rsw

from rsw_analysis.montecarlo import simulate_aggregate
from rsw_core import scenario

STEPS = 60


def start(args: list[str], log: Path) -> subprocess.Popen[bytes]:
    with open(log, "wb") as f:
        return subprocess.Popen([sys.executable, "-m", *args], stdout=f, stderr=subprocess.STDOUT,
                                start_new_session=True, cwd=ROOT)


def kill(proc: subprocess.Popen[bytes]) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)


@pytest.fixture
def cluster(tmp_path: Path) -> Iterator[tuple[str, dict[str, subprocess.Popen[bytes]]]]:
    """A scheduler and workers w1, w2 (one thread each), as a user starts them on their machines."""
    sched_file = tmp_path / "scheduler.json"
    procs = {"scheduler": start(["distributed.cli.dask_scheduler", "--scheduler-file", str(sched_file),
                                 "--port", "0", "--no-dashboard", "--host", "127.0.0.1"], tmp_path / "sched.log")}
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        assert sched_file.exists(), (tmp_path / "sched.log").read_text()
        time.sleep(0.5)  # the file is written whole, but give it a moment
        address = json.loads(sched_file.read_text())["address"]
        for w in ("w1", "w2"):
            procs[w] = start(["distributed.cli.dask_worker", address, "--nthreads", "1", "--nworkers", "1",
                              "--no-dashboard", "--name", w, "--host", "127.0.0.1", "--no-nanny"],
                             tmp_path / f"{w}.log")
        yield address, procs
    finally:
        for p in procs.values():
            kill(p)


def rows(out: Path) -> list[dict[str, str]]:
    with open(out / "runs.csv") as f:
        return list(csv.DictReader(f))


def check_study(out: Path, runs: int) -> dict:
    agg = json.loads((out / "aggregate.json").read_text())
    ref = simulate_aggregate(scenario.load("example1").with_overrides(steps=STEPS), runs)
    assert agg["runs_complete"] == runs and agg["all_equal_simulator"], agg["per_run"]
    assert agg["ms_x"] == ref["ms_x"] and agg["chi"] == ref["chi"]  # bit for bit, as a local study
    got = rows(out)
    assert sorted(int(r["run_index"]) for r in got) == list(range(runs))  # each run exactly once
    assert sorted(p.name for p in out.glob("run-*.mcap")) == [f"run-{r:04d}.mcap" for r in range(runs)]
    return {int(r["run_index"]): r["worker"] for r in got}


def test_a_study_on_two_workers_equals_the_local_one_even_when_a_worker_dies(cluster, tmp_path: Path) -> None:
    """Six runs on a scheduler and two workers; one worker is SIGKILLed (with its run) after the first
    result: the study completes, each run exactly once, the aggregate bit for bit a local study's."""
    address, procs = cluster
    out = tmp_path / "study"
    study = subprocess.Popen([str(RSW), "run", "example1", "--runs", "6", "--steps", str(STEPS), "--cluster", address,
                              "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        deadline = time.monotonic() + 300
        while not list(out.glob("run-*.mcap")) and time.monotonic() < deadline and study.poll() is None:
            time.sleep(0.1)
        assert list(out.glob("run-*.mcap")), "no run came back from the cluster"
        kill(procs["w1"])  # with whatever run it was doing
        _, err = study.communicate(timeout=600)
    finally:
        if study.poll() is None:
            study.kill()
    assert study.returncode == 0, err
    workers = check_study(out, 6)
    assert all("tcp://127.0.0.1:" in w for w in workers.values()), workers
    survivor_runs = Counter(workers.values()).most_common(1)[0][1]
    assert survivor_runs >= 4, workers  # the survivor took over the killed worker's share


def test_an_interrupted_study_resumes_with_only_the_missing_runs(tmp_path: Path) -> None:
    out = tmp_path / "study"
    study = subprocess.Popen([str(RSW), "run", "example1", "--runs", "4", "--steps", str(STEPS), "--parallel", "1",
                              "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    deadline = time.monotonic() + 300
    while not (out / "run-0001.mcap").exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    study.send_signal(signal.SIGINT)
    _, err = study.communicate(timeout=120)
    assert study.returncode == 130, err
    assert "study interrupted" in err and "--resume" in err, err
    kept = {p.name: p.stat().st_mtime_ns for p in out.glob("run-*.mcap")}
    assert "run-0000.mcap" in kept
    refused = rsw("run", "example1", "--runs", "4", "--steps", str(STEPS), "--out", str(out))
    assert refused.returncode == 2 and "--resume" in refused.stderr  # not silently overwritten
    res = rsw("run", "example1", "--runs", "4", "--steps", str(STEPS), "--out", str(out), "--resume",
              "--cluster", "local:2", timeout=600)
    assert res.returncode == 0, res.stderr
    workers = check_study(out, 4)
    assert workers[0] == "earlier study (--resume)"
    assert (out / "run-0000.mcap").stat().st_mtime_ns == kept["run-0000.mcap"]  # kept, not run again


def test_cluster_flags_that_cannot_apply_are_refused() -> None:
    res = rsw("run", "example1", "--steps", "20", "--cluster", "local")
    assert res.returncode == 2 and "--cluster: applies only with --runs" in res.stderr
    res = rsw("run", "example1", "--runs", "2", "--cluster", "local:zero", "--out", "/tmp/rsw-never-written")
    assert res.returncode == 2 and "local:N" in res.stderr
    assert not Path("/tmp/rsw-never-written").exists()
    res = rsw("run", "example1", "--runs", "2", "--cluster", "local", "--parallel", "3", "--out", "/tmp/rsw-nw")
    assert res.returncode == 2 and "--parallel" in res.stderr


def test_a_simulator_study_on_the_cluster_is_bit_identical_to_the_local_one() -> None:
    """50 runs in uneven batches on an embedded 2-worker cluster: the same JSON curves as one local call."""
    args = ["simulate", "example3", "--runs", "50", "--steps", "120", "--json"]
    local = rsw(*args)
    remote = rsw(*args, "--cluster", "local:2", timeout=300)
    assert local.returncode == 0 and remote.returncode == 0, remote.stderr
    a, b = json.loads(local.stdout), json.loads(remote.stdout)
    for key in ("ms_x", "chi", "ms_xtilde"):
        assert a[key] == b[key], key
