"""Monte Carlo through the node graph: R seeded runs, one MCAP each, aggregated like the paper.

Run r is launched with run_index r, so it consumes the seed streams of simulator run r:
`rsw_core.simulate.simulate(sc, runs=R)` run r equals graph run r exactly, and the aggregate
records, per run, whether it did (`equals_simulator`).
"""

from __future__ import annotations

import csv
import json
import multiprocessing
import os
import sys
import threading
import time
import uuid
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from rsw_core.linalg import sqnorm
from rsw_core.psi import applicable_bound
from rsw_core.scenario import Scenario
from rsw_core.simulate import Trajectories, simulate
from rsw_core.stress import bounded_sq

PER_RUN_FIELDS = ("run_index", "file", "complete", "steps", "deception_steps", "dos_steps", "async_steps",
                  "mode_switches", "final_norm", "tail_ms", "equals_simulator", "seconds", "worker", "error")


def _bound(sc: Scenario) -> dict[str, Any]:
    """psi and where it comes from: the bound rsw_core.psi says applies (time law; None otherwise)."""
    if sc.switching.law != "time":
        return {"psi": None, "psi_source": "the mixed and state laws promise convergence, not a bound psi"}
    b = applicable_bound(sc)
    return {"psi": b.psi, "psi_source": b.source}


def _ms_xtilde(sc: Scenario, tr: Trajectories, rows: list[int] | None = None) -> list[float] | None:
    """E||xtilde(k)||^2 over the runs (what psi bounds), time law only."""
    if sc.switching.law != "time":
        return None
    sq = bounded_sq(sc, tr)
    return (sq if rows is None else sq[rows]).mean(axis=0).tolist()


def simulate_aggregate(sc: Scenario, runs: int, steps: int | None = None, seed: int | None = None,
                       cluster: str | None = None) -> dict[str, Any]:
    """E||x(k)||^2 and ||chi(k)|| over R simulator runs (no ROS), as lists over k = 0..N.

    With `cluster` (rsw_analysis.cluster), batches of runs go to Dask workers and come back joined
    in run order: the aggregate is bit-identical to the local one.
    """
    n = sc.steps if steps is None else steps
    s = sc.seed if seed is None else seed
    if cluster is None:
        tr = simulate(sc, runs=runs, steps=n, seed=s)
    else:
        from rsw_analysis import cluster as dask_cluster

        tr = dask_cluster.simulate_batches(cluster, sc, runs, n, s)
    agg = {
        "source": "simulator", "scenario": sc.name, "seed": s, "runs": runs, "steps": n,
        "sample_time": sc.sample_time, **_bound(sc),
        "k": list(range(n + 1)), "ms_x": tr.ms_x.tolist(), "chi": tr.chi.tolist(), "ms_xtilde": _ms_xtilde(sc, tr),
    }
    add_exact(agg, sc.with_overrides(steps=n, seed=s), sqnorm(tr.x))
    return agg


def add_exact(agg: dict[str, Any], sc: Scenario, sq: np.ndarray) -> None:
    """ms_x_se (the Monte Carlo standard error per k) and the exact curve beside it (rsw_core.moments)."""
    from rsw_core import moments

    runs = sq.shape[0]
    se = sq.std(axis=0, ddof=1) / np.sqrt(runs) if runs > 1 else np.full(sq.shape[1], np.nan)
    agg["ms_x_se"] = [float(v) if np.isfinite(v) else None for v in se]
    agg["exact"] = moments.beside_mc(sc, sq.mean(axis=0), se)


class _Progress:
    """The study's progress: tqdm's bar on a terminal; one line per finished run otherwise (a CI log
    or `nohup` keeps them, where a redrawn bar would be control characters)."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.enabled, self.done, self.failed = total, enabled, 0, 0
        self.start = time.monotonic()
        self.lock = threading.Lock()
        self.bar = tqdm(total=total, desc="graph runs", unit="run", file=sys.stderr, dynamic_ncols=True,
                        disable=not (enabled and sys.stderr.isatty()))

    def step(self, ok: bool) -> None:
        with self.lock:
            self.done += 1
            self.failed += 0 if ok else 1
            if not self.bar.disable:
                if self.failed:
                    self.bar.set_postfix_str(f"{self.failed} failed", refresh=False)
                self.bar.update(1)
            elif self.enabled:
                sys.stderr.write(f"{self.done}/{self.total} runs{f', {self.failed} failed' if self.failed else ''}"
                                 f"  {time.monotonic() - self.start:.1f} s\n")
                sys.stderr.flush()

    def close(self) -> None:
        self.bar.close()


def launch_run(sc: Scenario, path: str, r: int, layout: str) -> dict[str, Any]:
    """Graph run r into `path` (in this process's main thread); its row, with `error` if it failed."""
    from rsw_bringup import launcher

    row: dict[str, Any] = {"run_index": r, "file": path}
    try:
        res = launcher.run(sc, Path(path), run_index=r, layout=layout)
        row["seconds"] = round(res.seconds, 3)
    except launcher.Interrupted:
        raise
    except launcher.RunError as exc:
        row.update(complete=False, error=str(exc).splitlines()[0])
    return row


def read_run(row: dict[str, Any], path: str) -> tuple[dict[str, Any], np.ndarray | None]:
    """The row completed from the recorded file's summary, and x(k) when it could be read."""
    from rsw_analysis.inspect_run import InspectError, inspect_columns

    try:
        summary, data = inspect_columns(path)
    except InspectError as exc:
        row.update(complete=False, error=str(exc))
        return row, None
    fields: dict[str, Any] = dict(summary)
    row.update({k: fields[k] for k in PER_RUN_FIELDS if k in fields})
    return row, data.states()


def _one_run(scenario_yaml: str, path: str, r: int, layout: str) -> tuple[dict[str, Any], np.ndarray | None]:
    """One graph run and its summary (a process-pool task)."""
    from rsw_core.scenario import from_text

    row = launch_run(from_text(scenario_yaml), path, r, layout)
    if "error" in row:
        return row, None
    return read_run(row, path)


def _done_before(out: Path, r: int) -> tuple[dict[str, Any], np.ndarray | None] | None:
    """--resume: run r's file from an earlier, interrupted study, if it holds a complete run."""
    path = out / f"run-{r:04d}.mcap"
    if not path.exists():
        return None
    row, x = read_run({"run_index": r, "file": str(path)}, str(path))
    return (row, x) if row.get("complete") and x is not None else None


class StudyInterrupted(Exception):
    """Ctrl-C (or SIGTERM) during a study: the finished runs are on disk; `message` says how to resume."""

    def __init__(self, message: str, signum: int) -> None:
        super().__init__(message)
        self.signum = signum


def run_graph_mc(sc: Scenario, runs: int, outdir: str | Path, parallel: int = 1, progress: bool = True,
                 layout: str = "processes", plot: bool = True, cluster: str | None = None,
                 resume: bool = False) -> dict[str, Any]:
    """R runs of `sc` through the node graph into outdir/run-rrrr.mcap; aggregate.{json,csv}, runs.csv, plots.

    Runs go to a local process pool (`parallel` at a time) or, with `cluster` (rsw_analysis.cluster:
    local[:N] or a scheduler address), to Dask workers. With `resume`, runs whose file in outdir
    already holds a complete run are read, not run again. Returns the aggregate (see
    `aggregate.json`); failed runs are listed and left out of E||x||^2.
    """
    if runs < 1:
        raise ValueError(f"runs must be >= 1, got {runs}")
    if parallel < 1:
        raise ValueError(f"parallel must be >= 1, got {parallel}")
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    ref = simulate(sc, runs=runs)
    bar = _Progress(runs, progress)
    per_run: list[dict[str, Any]] = [{} for _ in range(runs)]
    states: dict[int, np.ndarray] = {}
    text = sc.to_yaml()

    def collect(r: int, row: dict[str, Any], x: np.ndarray | None) -> None:
        if x is not None:
            row["equals_simulator"] = bool(x.shape == ref.x[r].shape and np.array_equal(x, ref.x[r]))
            if row.get("complete"):
                states[r] = x
        per_run[r] = row
        bar.step(bool(row.get("complete")))

    t0 = time.monotonic()
    todo = []
    for r in range(runs):
        before = _done_before(out, r) if resume else None
        if before is None:
            todo.append(r)
        else:
            before[0]["worker"] = "earlier study (--resume)"
            collect(r, *before)
    try:
        if cluster is not None:
            _on_cluster(cluster, text, todo, out, layout, collect)
        elif parallel == 1:
            for r in todo:
                row, x = _one_run(text, str(out / f"run-{r:04d}.mcap"), r, layout)
                collect(r, {**row, "worker": "local"}, x)
        else:
            # launcher.run handles SIGINT/SIGTERM, which Python allows only in a main thread: one
            # worker process per concurrent run (each leases its own ROS domain).
            ctx = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(max_workers=min(parallel, max(1, len(todo))), mp_context=ctx) as pool:
                futs = {pool.submit(_one_run, text, str(out / f"run-{r:04d}.mcap"), r, layout): r for r in todo}
                try:
                    for fut in as_completed(futs):
                        row, x = fut.result()
                        collect(futs[fut], {**row, "worker": "local"}, x)
                except BaseException:
                    pool.shutdown(wait=True, cancel_futures=True)
                    raise
    except (KeyboardInterrupt, Exception) as exc:
        from rsw_bringup.launcher import Interrupted

        bar.close()

        if not isinstance(exc, (KeyboardInterrupt, Interrupted)):
            raise
        finished = sum(1 for row in per_run if row.get("complete"))
        raise StudyInterrupted(f"study interrupted: {finished} of {runs} runs finished and kept in {out}; run the "
                               f"same command with --resume to run only the others",
                               exc.signum if isinstance(exc, Interrupted) else 2) from None
    bar.close()
    good = sorted(states)
    agg: dict[str, Any] = {
        "source": "graph", "scenario": sc.name, "seed": sc.seed, "runs": runs, "runs_complete": len(good),
        "steps": sc.steps, "sample_time": sc.sample_time, **_bound(sc), "layout": layout,
        "parallel": None if cluster is not None else parallel, "cluster": cluster, "resumed": resume,
        "seconds": round(time.monotonic() - t0, 3),
        "all_equal_simulator": all(bool(r.get("equals_simulator")) for r in per_run),
        "k": list(range(sc.steps + 1)), "ms_x": [], "chi": [], "per_run": per_run,
        "failed": [r["run_index"] for r in per_run if not r.get("complete")],
    }
    if good:
        X = np.stack([states[r] for r in good])  # (R, N+1, n_x), the simulator's layout
        agg["ms_x"] = sqnorm(X).mean(axis=0).tolist()
        agg["chi"] = (np.sqrt(sqnorm(X.sum(axis=0))) / X.shape[0]).tolist()
        # xbar is not a recorded topic of its own; every good run equals simulator run r bit for bit
        # (checked above), so E||xtilde||^2 comes from those simulator runs, and only then.
        if all(per_run[r].get("equals_simulator") for r in good):
            agg["ms_xtilde"] = _ms_xtilde(sc, ref, good)
        add_exact(agg, sc, sqnorm(X))
    write_aggregate(agg, out)
    if plot and good:
        from rsw_tools.plots import plot_mc

        agg["plots"] = [str(p) for p in plot_mc(agg, out)]
        (out / "aggregate.json").write_text(json.dumps(agg, indent=1))
    return agg


def _on_cluster(spec: str, text: str, todo: list[int], out: Path, layout: str,
                collect: Callable[[int, dict[str, Any], np.ndarray | None], None]) -> None:
    """Each run a Dask task; its file written into `out` under its run index as it comes back."""
    from distributed import as_completed as dask_completed

    from rsw_analysis import cluster

    with cluster.connect(spec) as client:
        futs = {client.submit(cluster.graph_task, text, r, layout, key=f"rsw-run-{r:04d}-{uuid.uuid4().hex[:8]}",
                              pure=False): r for r in todo}
        try:
            for fut in dask_completed(list(futs)):
                r = futs[fut]
                res = fut.result()
                row = res["row"]
                path = out / f"run-{r:04d}.mcap"
                if res["mcap"] is not None:
                    part = path.with_name(path.name + ".part")
                    part.write_bytes(res["mcap"])
                    os.replace(part, path)
                collect(r, {**row, "file": str(path), "worker": res["worker"]}, res["x"])
        except BaseException:
            client.cancel(list(futs))
            raise


def write_aggregate(agg: dict[str, Any], outdir: Path) -> None:
    """aggregate.json (everything), aggregate.csv (k, t, E||x||^2, ||chi||), runs.csv (per-run summaries)."""
    (outdir / "aggregate.json").write_text(json.dumps(agg, indent=1))
    dt = float(agg.get("sample_time", 1.0))
    with open(outdir / "aggregate.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["k", "t_s", "ms_x", "chi"])
        for k, (ms, chi) in enumerate(zip(agg["ms_x"], agg["chi"], strict=True)):
            w.writerow([k, repr(k * dt), repr(ms), repr(chi)])
    if agg.get("per_run"):
        with open(outdir / "runs.csv", "w", newline="") as f:
            dw = csv.DictWriter(f, fieldnames=list(PER_RUN_FIELDS), extrasaction="ignore")
            dw.writeheader()
            for row in agg["per_run"]:
                dw.writerow(row)
