"""Studies on a Dask cluster: graph runs, batches of simulator runs, blocks of sweep points.

A graph task is one graph run r. On the worker it runs in a child process (`python -m
rsw_analysis.cluster RUN ...`: the launcher handles SIGINT/SIGTERM, which Python allows only in a
main thread, and a Dask task runs in a worker thread), on a domain id leased on that host, with
localhost-only discovery, so no DDS traffic crosses hosts. The MCAP file comes back to the client
as bytes in the task's result (no shared file system needed) and is written into the client's
--out folder under its run index; the states come back beside it, so the aggregate is the same
as a local study's. A worker that dies takes its running tasks with it; the scheduler runs them
again elsewhere, and since run r's draws depend only on (seed, r), the rerun is the same run.
Simulator studies (`rsw simulate`, `rsw stress`) go as batches of runs joined in run order, LMI
sweeps as contiguous blocks of points; both come back equal to the local computation.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from rsw_core.scenario import Scenario
from rsw_core.simulate import Trajectories, simulate

PR_SET_PDEATHSIG = 1


class ClusterError(ValueError):
    """A --cluster value that names no cluster, or a scheduler that cannot be reached (exit 2)."""


def parse(spec: str) -> tuple[str, int | str]:
    """`local` / `local:N` (an embedded LocalCluster of N single-threaded workers) or a scheduler address."""
    if spec == "local" or spec.startswith("local:"):
        n = spec.partition(":")[2] if ":" in spec else "2"
        if not (n.isascii() and n.isdigit()) or int(n) < 1:  # '²' is a digit to isdigit(), not to int()
            raise ClusterError(f"--cluster: 'local:N' needs a whole number N >= 1, got {spec!r}")
        return "local", int(n)
    if "://" not in spec and ":" not in spec:
        raise ClusterError(f"--cluster: expected local, local:N or a scheduler address such as "
                           f"tcp://HOST:8786, got {spec!r}")
    port = spec.rpartition(":")[2]
    if not (port.isascii() and port.isdigit()):
        raise ClusterError(f"--cluster: the scheduler address {spec!r} needs a port, such as tcp://HOST:8786")
    return "address", spec if "://" in spec else f"tcp://{spec}"


@contextmanager
def connect(spec: str, timeout_s: float = 20.0) -> Iterator[Any]:
    """A distributed.Client for `spec`; an embedded LocalCluster is closed with it."""
    from distributed import Client, LocalCluster

    kind, what = parse(spec)
    if kind == "local":
        assert isinstance(what, int)
        with LocalCluster(n_workers=what, threads_per_worker=1, processes=True, dashboard_address=None,
                          silence_logs=40) as lc, Client(lc) as client:
            yield client
        return
    try:
        client = Client(str(what), timeout=timeout_s)
    except (OSError, TimeoutError) as exc:
        raise ClusterError(f"--cluster: cannot reach the scheduler at {what}: {exc}") from None
    with client:
        yield client


def _die_with_parent() -> None:
    """The child launcher ends when the worker that started it dies (SIGKILL included)."""
    import ctypes
    import signal

    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)


def graph_task(scenario_yaml: str, r: int, layout: str) -> dict[str, Any]:
    """Run graph run r on this worker; returns its per-run row, x(k), the MCAP bytes and where it ran."""
    from rsw_analysis.montecarlo import read_run

    where = _where()
    with tempfile.TemporaryDirectory(prefix="rsw-task-") as tmp:
        path = Path(tmp) / f"run-{r:04d}.mcap"
        sc_file = Path(tmp) / "scenario.yaml"
        sc_file.write_text(scenario_yaml)
        proc = subprocess.run([sys.executable, "-m", "rsw_analysis.cluster", str(sc_file), str(path), str(r), layout],
                              capture_output=True, text=True, preexec_fn=_die_with_parent)
        lines = proc.stdout.strip().splitlines()
        row: dict[str, Any] = json.loads(lines[-1]) if lines else {
            "run_index": r, "complete": False, "error": f"the run's process exited with code {proc.returncode}: "
                                                       f"{proc.stderr.strip().splitlines()[-1:]}"}
        x = None
        if "error" not in row:
            row, x = read_run(row, str(path))
        data = path.read_bytes() if path.exists() else None
    return {"row": row, "x": x, "mcap": data, "worker": where}


def sim_task(scenario_yaml: str, runs: int, first_run: int, steps: int, seed: int) -> Trajectories:
    """Simulator runs first_run .. first_run + runs - 1 (their draws depend on (seed, r) only)."""
    from rsw_core.scenario import from_text

    return simulate(from_text(scenario_yaml), runs=runs, steps=steps, seed=seed, first_run=first_run)


def _sim_batches(client: Any, sc: Scenario, runs: int, steps: int, seed: int,
                 batch: int | None = None) -> Trajectories:
    n_workers = max(1, len(client.scheduler_info().get("workers", {})))
    size = batch or max(1, -(-runs // (4 * n_workers)))
    text = sc.to_yaml()
    futs = [client.submit(sim_task, text, min(size, runs - f), f, steps, seed, pure=False)
            for f in range(0, runs, size)]
    return Trajectories.concat(list(client.gather(futs)))


def simulate_batches(spec: str, sc: Scenario, runs: int, steps: int, seed: int,
                     batch: int | None = None) -> Trajectories:
    """R simulator runs as batches on the cluster, joined in run order (bit-identical to one local call)."""
    with connect(spec) as client:
        return _sim_batches(client, sc, runs, steps, seed, batch)


@contextmanager
def simulator(spec: str) -> Iterator[Callable[[Scenario, int], Trajectories]]:
    """`simulate(sc, runs=R)` on the cluster, one connection for every call (rsw stress makes two)."""
    with connect(spec) as client:
        yield lambda sc, runs: _sim_batches(client, sc, runs, sc.steps, sc.seed)


def _where() -> str:
    from distributed import get_worker

    try:
        return f"{socket.gethostname()}/{get_worker().address}"
    except ValueError:  # not inside a worker (called directly)
        return socket.gethostname()


def sweep_task(scenario_yaml: str, param: str, values: list[float], theorem: int, form: str,
               solver: str | None) -> list[dict[str, Any]]:
    """One block of sweep points, solved as a local sweep solves them (one compiled problem per block)."""
    from rsw_core import lmi
    from rsw_core.scenario import from_text

    rows = lmi.sweep(from_text(scenario_yaml), param, values, theorem=theorem, form=form, solver=solver)
    where = _where()
    return [{**row, "worker": where} for row in rows]


def sweep_blocks(spec: str, sc: Scenario, param: str, values: list[float], theorem: int = 1,
                 form: str = "derived", solver: str | None = None,
                 progress: Callable[[int, int], None] | None = None) -> list[dict[str, Any]]:
    """`lmi.sweep` split into contiguous blocks of points (two per worker), rows back in value order.

    Each point's LMIs are the same problem wherever it is solved (Theorem 1 enters the rates as DPP
    parameters, Theorem 2 is one compiled problem per block), so eps, psi, ell and the gains equal a
    local sweep's on the same solver build; each row gains a `worker` naming where it was solved.
    """
    from distributed import as_completed as dask_completed

    text = sc.to_yaml()
    with connect(spec) as client:
        n_workers = max(1, len(client.scheduler_info().get("workers", {})))
        size = max(1, -(-len(values) // (2 * n_workers)))
        starts = list(range(0, len(values), size))
        futs = {client.submit(sweep_task, text, param, values[f:f + size], theorem, form, solver,
                              pure=False): f for f in starts}
        blocks: dict[int, list[dict[str, Any]]] = {}
        try:
            for fut in dask_completed(list(futs)):
                blocks[futs[fut]] = fut.result()
                if progress is not None:
                    progress(sum(len(b) for b in blocks.values()), len(values))
        except BaseException:
            client.cancel(list(futs))
            raise
    return [row for f in starts for row in blocks[f]]


def _child(argv: list[str]) -> int:
    """`python -m rsw_analysis.cluster SCENARIO.yaml OUT.mcap R LAYOUT`: one run; its row as JSON on stdout."""
    from rsw_analysis.montecarlo import launch_run
    from rsw_core.scenario import from_text

    sc_file, out, r, layout = argv
    row = launch_run(from_text(Path(sc_file).read_text()), out, int(r), layout)
    print(json.dumps(row))
    return 0


if __name__ == "__main__":
    sys.exit(_child(sys.argv[1:]))
