"""Studies on a Dask cluster: a real scheduler and two real workers (`dask scheduler`, `dask worker`
processes in three network namespaces, real TCP between them), and the embedded LocalCluster. Each
worker runs whole graph runs on its own domains; the client gets each run's file and states back.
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
import warnings
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from conftest import ROOT, RSW, rsw

from integration import netns
from rsw_analysis.montecarlo import simulate_aggregate
from rsw_core import scenario

STEPS = 60


def start(args: list[str], log: Path, prefix: list[str]) -> subprocess.Popen[bytes]:
    with open(log, "wb") as f:
        return subprocess.Popen([*prefix, sys.executable, "-m", *args], stdout=f, stderr=subprocess.STDOUT,
                                start_new_session=True, cwd=ROOT)


def kill(proc: subprocess.Popen[bytes]) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)


@dataclass
class Cluster:
    """A scheduler and workers w1, w2 as a user starts them; `client` prefixes the study's command."""

    address: str
    procs: dict[str, subprocess.Popen[bytes]]
    client: list[str]
    hosts: dict[str, str]  # role -> the address its processes listen on


@contextlib.contextmanager
def _hosts() -> Iterator[tuple[dict[str, list[str]], dict[str, str]]]:
    """Three namespaces (scheduler + client, w1, w2) over a bridge, or localhost where netns is forbidden."""
    roles = ["scheduler", "w1", "w2"]
    try:
        with netns.hosts(roles, subnet=9) as made:
            yield ({r: ["ip", "netns", "exec", ns] for r, (ns, _a) in made.items()},
                   {r: addr for r, (_ns, addr) in made.items()})
    except netns.Forbidden as exc:
        warnings.warn(f"network namespaces forbidden here ({exc}): the cluster runs on localhost", stacklevel=1)
        yield {r: [] for r in roles}, dict.fromkeys(roles, "127.0.0.1")


@pytest.fixture
def cluster(tmp_path: Path) -> Iterator[Cluster]:
    """A real `dask scheduler` and two `dask worker` processes (one thread each), each in its own network
    namespace with real TCP between them over a bridge (on localhost where namespaces are forbidden).
    Each worker runs its graph runs on its own loopback, so no DDS traffic can cross."""
    with _hosts() as (prefix, addr):
        sched_file = tmp_path / "scheduler.json"
        procs = {"scheduler": start(["distributed.cli.dask_scheduler", "--scheduler-file", str(sched_file),
                                     "--port", "0", "--no-dashboard", "--host", addr["scheduler"]],
                                    tmp_path / "sched.log", prefix["scheduler"])}
        try:
            deadline = time.monotonic() + 60
            while not sched_file.exists() and time.monotonic() < deadline:
                time.sleep(0.2)
            assert sched_file.exists(), (tmp_path / "sched.log").read_text()
            time.sleep(0.5)  # the file is written whole, but give it a moment
            address = json.loads(sched_file.read_text())["address"]
            for w in ("w1", "w2"):
                procs[w] = start(["distributed.cli.dask_worker", address, "--nthreads", "1", "--nworkers", "1",
                                  "--no-dashboard", "--name", w, "--host", addr[w], "--no-nanny"],
                                 tmp_path / f"{w}.log", prefix[w])
            yield Cluster(address, procs, prefix["scheduler"], addr)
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


def test_a_study_on_two_workers_equals_the_local_one_even_when_a_worker_dies(cluster: Cluster,
                                                                            tmp_path: Path) -> None:
    """Eight runs on a scheduler and two workers on three hosts; w1 is SIGKILLed (with its run) after
    the first result: the study completes, each run exactly once, the aggregate bit for bit a local
    study's, and the survivor took over w1's share."""
    out = tmp_path / "study"
    study = subprocess.Popen([*cluster.client, str(RSW), "run", "example1", "--runs", "8", "--steps", str(STEPS),
                              "--cluster", cluster.address, "--out", str(out)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        deadline = time.monotonic() + 300
        while not list(out.glob("run-*.mcap")) and time.monotonic() < deadline and study.poll() is None:
            time.sleep(0.1)
        assert list(out.glob("run-*.mcap")), "no run came back from the cluster"
        kill(cluster.procs["w1"])  # with whatever run it was doing
        _, err = study.communicate(timeout=600)
    finally:
        if study.poll() is None:
            study.kill()
    assert study.returncode == 0, err
    workers = check_study(out, 8)
    hosts = {w.split("tcp://")[1].rsplit(":", 1)[0] for w in workers.values()}
    assert hosts <= {cluster.hosts["w1"], cluster.hosts["w2"]}, workers
    survivor_runs = Counter(workers.values()).most_common(1)[0][1]
    assert survivor_runs >= 6, workers  # w1 returned at most its first run or two before it died


def _strip(rows: list[dict]) -> list[dict]:
    """A sweep's rows without what differs run to run (timings) or names the host (worker)."""
    return [{k: v for k, v in r.items() if k not in ("seconds", "compile_seconds", "solve_seconds", "worker")}
            for r in rows]


def test_a_sweep_and_a_stress_study_on_the_cluster_equal_local(cluster: Cluster) -> None:
    """Theorem 2 re-synthesised at 11 values of beta in blocks on both workers, and a stress study's
    runs in batches: the rows (eps, psi, ell, gains) and the stress JSON as the local computations'."""
    sweep = ["sweep", "example3", "--param", "beta", "--values", "0:0.2:0.02", "--theorem", "2", "--json"]
    local = rsw(*sweep)
    remote = subprocess.run([*cluster.client, str(RSW), *sweep, "--cluster", cluster.address],
                            capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert local.returncode == 0 and remote.returncode == 0, remote.stderr
    a, b = json.loads(local.stdout)["rows"], json.loads(remote.stdout)["rows"]
    assert _strip(a) == _strip(b) and len(a) == 11
    assert {r["worker"].split("tcp://")[1].rsplit(":", 1)[0] for r in b} == {cluster.hosts["w1"],
                                                                             cluster.hosts["w2"]}
    stress = ["stress", "example3", "--attack", "gilbert_elliott", "--param", "burst=4", "--runs", "200",
              "--steps", "200", "--json"]
    local = rsw(*stress)
    remote = subprocess.run([*cluster.client, str(RSW), *stress, "--cluster", cluster.address],
                            capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert local.returncode == 0 and remote.returncode == 0, remote.stderr
    assert json.loads(local.stdout) == json.loads(remote.stdout)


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
    res = rsw("sweep", "example3", "--param", "beta", "--values", "0.1", "--cluster", "local:0")
    assert res.returncode == 2 and "local:N" in res.stderr and not res.stdout
    res = rsw("stress", "example3", "--attack", "gilbert_elliott", "--param", "burst=4", "--cluster", "nohost")
    assert res.returncode == 2 and "tcp://HOST:8786" in res.stderr and not res.stdout


def test_a_simulator_study_on_the_cluster_is_bit_identical_to_the_local_one() -> None:
    """50 runs in uneven batches on an embedded 2-worker cluster: the same JSON curves as one local call."""
    args = ["simulate", "example3", "--runs", "50", "--steps", "120", "--json"]
    local = rsw(*args)
    remote = rsw(*args, "--cluster", "local:2", timeout=300)
    assert local.returncode == 0 and remote.returncode == 0, remote.stderr
    a, b = json.loads(local.stdout), json.loads(remote.stdout)
    for key in ("ms_x", "chi", "ms_xtilde"):
        assert a[key] == b[key], key
