"""Monte Carlo through the node graph: R seeded runs, one MCAP each, aggregated like the paper.

Run r is launched with run_index r, so it consumes the seed streams of simulator run r:
`rsw_core.simulate.simulate(sc, runs=R)` run r equals graph run r exactly, and the aggregate
records, per run, whether it did (`equals_simulator`).
"""

from __future__ import annotations

import csv
import json
import multiprocessing
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

from rsw_core.linalg import sqnorm
from rsw_core.scenario import Scenario
from rsw_core.simulate import simulate

PER_RUN_FIELDS = ("run_index", "file", "complete", "steps", "deception_steps", "dos_steps", "async_steps",
                  "mode_switches", "final_norm", "tail_ms", "equals_simulator", "seconds", "error")


def _psi(sc: Scenario) -> float | None:
    v = sc.stated.get("psi")
    return None if v is None else float(v)


def simulate_aggregate(sc: Scenario, runs: int, steps: int | None = None, seed: int | None = None) -> dict[str, Any]:
    """E||x(k)||^2 and ||chi(k)|| over R simulator runs (no ROS), as lists over k = 0..N."""
    n = sc.steps if steps is None else steps
    s = sc.seed if seed is None else seed
    tr = simulate(sc, runs=runs, steps=n, seed=s)
    return {
        "source": "simulator", "scenario": sc.name, "seed": s, "runs": runs, "steps": n,
        "sample_time": sc.sample_time, "psi": _psi(sc),
        "k": list(range(n + 1)), "ms_x": tr.ms_x.tolist(), "chi": tr.chi.tolist(),
    }


class _Progress:
    """A one-line progress bar on stderr (a line per run when stderr is not a terminal)."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.enabled, self.done, self.failed = total, enabled, 0, 0
        self.start = time.monotonic()
        self.tty = sys.stderr.isatty()
        self.lock = threading.Lock()
        self._draw()

    def step(self, ok: bool) -> None:
        with self.lock:
            self.done += 1
            self.failed += 0 if ok else 1
            self._draw()

    def _draw(self) -> None:
        if not self.enabled:
            return
        width = 30
        filled = int(width * self.done / max(1, self.total))
        el = time.monotonic() - self.start
        eta = el / self.done * (self.total - self.done) if self.done else float("nan")
        line = (f"[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} runs"
                f"{f', {self.failed} failed' if self.failed else ''}  {el:.1f} s"
                + (f", ~{eta:.0f} s left" if self.done and self.done < self.total else ""))
        if self.tty:
            sys.stderr.write("\r" + line + ("\n" if self.done == self.total else ""))
        elif self.done:
            sys.stderr.write(line + "\n")
        sys.stderr.flush()


def _one_run(scenario_yaml: str, path: str, r: int, layout: str) -> tuple[dict[str, Any], np.ndarray | None]:
    """One graph run (in this process's main thread) and its summary; x(k) when it could be read."""
    from rsw_bringup import launcher
    from rsw_bringup.inspect_run import InspectError, inspect_columns
    from rsw_core.scenario import from_text

    sc = from_text(scenario_yaml)
    row: dict[str, Any] = {"run_index": r, "file": path}
    try:
        res = launcher.run(sc, Path(path), run_index=r, layout=layout)
        row["seconds"] = round(res.seconds, 3)
    except launcher.Interrupted:
        raise
    except launcher.RunError as exc:
        row.update(complete=False, error=str(exc).splitlines()[0])
        return row, None
    try:
        summary, data = inspect_columns(path)
    except InspectError as exc:
        row.update(complete=False, error=str(exc))
        return row, None
    row.update({k: summary[k] for k in PER_RUN_FIELDS if k in summary})
    return row, data.states()


def run_graph_mc(sc: Scenario, runs: int, outdir: str | Path, parallel: int = 1, progress: bool = True,
                 layout: str = "processes", plot: bool = True) -> dict[str, Any]:
    """R runs of `sc` through the node graph into outdir/run-rrrr.mcap; aggregate.{json,csv}, runs.csv, plots.

    Returns the aggregate (see `aggregate.json`); failed runs are listed and left out of E||x||^2.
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
    if parallel == 1:
        for r in range(runs):
            collect(r, *_one_run(text, str(out / f"run-{r:04d}.mcap"), r, layout))
    else:
        # launcher.run handles SIGINT/SIGTERM, which Python allows only in a main thread: one
        # worker process per concurrent run (each leases its own ROS domain).
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(parallel, runs), mp_context=ctx) as pool:
            futs = {pool.submit(_one_run, text, str(out / f"run-{r:04d}.mcap"), r, layout): r for r in range(runs)}
            try:
                for fut in as_completed(futs):
                    collect(futs[fut], *fut.result())
            except BaseException:
                pool.shutdown(wait=True, cancel_futures=True)
                raise
    good = sorted(states)
    agg: dict[str, Any] = {
        "source": "graph", "scenario": sc.name, "seed": sc.seed, "runs": runs, "runs_complete": len(good),
        "steps": sc.steps, "sample_time": sc.sample_time, "psi": _psi(sc), "layout": layout, "parallel": parallel,
        "seconds": round(time.monotonic() - t0, 3),
        "all_equal_simulator": all(bool(r.get("equals_simulator")) for r in per_run),
        "k": list(range(sc.steps + 1)), "ms_x": [], "chi": [], "per_run": per_run,
        "failed": [r["run_index"] for r in per_run if not r.get("complete")],
    }
    if good:
        X = np.stack([states[r] for r in good])  # (R, N+1, n_x), the simulator's layout
        agg["ms_x"] = sqnorm(X).mean(axis=0).tolist()
        agg["chi"] = (np.sqrt(sqnorm(X.sum(axis=0))) / X.shape[0]).tolist()
    write_aggregate(agg, out)
    if plot and good:
        from rsw_bringup.plots import plot_mc

        agg["plots"] = [str(p) for p in plot_mc(agg, out)]
        (out / "aggregate.json").write_text(json.dumps(agg, indent=1))
    return agg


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
            w = csv.DictWriter(f, fieldnames=list(PER_RUN_FIELDS), extrasaction="ignore")
            w.writeheader()
            for row in agg["per_run"]:
                w.writerow(row)
