"""`rsw inspect|recover|plot|report|mc`: look at recorded runs, recover killed ones, plot, report, Monte Carlo.

`add_parsers(sub)` registers the subcommands on the `rsw` parser's subparsers; each sets
`func(args) -> int` (0 ok, 1 a run failed, 2 bad input, with a one-line message and no traceback).
`python -m rsw_cli.tools_cli CMD ...` runs them on their own.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from rsw_cli.errors import EXIT_FAIL, EXIT_OK, UsageError


def cmd_inspect(args: argparse.Namespace) -> int:
    from rsw_analysis.inspect_run import foreign_summary, format_foreign, format_summary, read_columns, summarize

    run = read_columns(args.file)
    if "rsw_run" not in run.metadata:  # someone else's recording: say so, list what it holds
        f = foreign_summary(run)
        print(json.dumps(f) if args.json else format_foreign(f))
        return EXIT_OK
    s = summarize(run)
    print(json.dumps(s) if args.json else format_summary(s))
    return EXIT_OK


def cmd_recover(args: argparse.Namespace) -> int:
    from rsw_analysis.recover import recover

    out = Path(args.out)
    if out.exists() and not args.force:
        raise UsageError(f"'{out}' exists; pass --force to overwrite it")
    n = recover(args.file, out, force=args.intact)
    print(f"recovered {n} messages from {args.file} into {out}")
    return EXIT_OK


def cmd_plot(args: argparse.Namespace) -> int:
    from rsw_tools.plots import plot_run

    out = Path(args.out) if args.out else Path(args.file).resolve().parent
    paths = plot_run(args.file, out, logy=not args.linear)
    for p in paths:
        print(p)
    return EXIT_OK


def cmd_report(args: argparse.Namespace) -> int:
    from rsw_tools.report import ReportError, report

    out = Path(args.out)
    if out.suffix.lower() not in (".html", ".htm"):
        raise UsageError("--out", f"must name an .html file, got '{out}'")
    if out.exists() and not args.force:
        raise UsageError("--out", f"'{out}' exists; pass --force to overwrite it")
    src = Path(args.source)
    if not src.exists():
        raise UsageError(f"'{src}' does not exist: give a run's .mcap file or a Monte Carlo folder (rsw run --runs)")
    try:
        res = report(src, out)
    except ReportError as exc:
        raise UsageError(str(exc)) from None
    print(f"{res['out']}: {res['kind']} report, {res['charts']} charts, {res['bytes'] / 1e3:.0f} kB (self-contained)")
    return EXIT_OK


def cmd_mc(args: argparse.Namespace) -> int:
    import time

    from rsw_analysis.montecarlo import run_graph_mc, simulate_aggregate, write_aggregate
    from rsw_core import scenario as scn

    if args.runs < 1:
        raise UsageError(f"--runs must be >= 1, got {args.runs}")
    parallel_given = bool(getattr(args, "parallel_given", args.parallel is not None))
    if args.parallel is None:
        args.parallel = 2
    if args.parallel < 1:
        raise UsageError(f"--parallel must be >= 1, got {args.parallel}")
    sc = scn.load(args.scenario)
    if args.steps is not None or args.seed is not None:
        sc = sc.with_overrides(steps=args.steps, seed=args.seed)
    root = Path.cwd()
    out = Path(args.out) if args.out else root / "runs" / f"mc-{sc.name}-s{sc.seed}-{time.strftime('%Y%m%d-%H%M%S')}"
    cluster = getattr(args, "cluster", None)
    resume = bool(getattr(args, "resume", False))
    bad = []
    if cluster is not None and args.simulate_only:
        bad.append("--cluster: applies to graph runs, not with --simulate-only")
    if cluster is not None and parallel_given:
        bad.append("--parallel: the cluster's workers decide how many runs go at a time; drop --parallel")
    if resume and args.simulate_only:
        bad.append("--resume: applies to graph runs, not with --simulate-only")
    if resume and not args.out:
        bad.append("--resume: needs the --out folder of the interrupted study")
    if bad:
        raise UsageError("; ".join(bad))
    if cluster is not None:
        from rsw_analysis import cluster as dask_cluster

        dask_cluster.parse(cluster)  # a bad value is an error before anything starts
    if out.exists() and any(out.iterdir()) and not args.force and not resume:
        raise UsageError(f"--out '{out}' is not empty; pass --force to write into it, or --resume to continue "
                         f"the study in it")
    if args.simulate_only:
        agg: dict[str, Any] = simulate_aggregate(sc, args.runs)
        out.mkdir(parents=True, exist_ok=True)
        write_aggregate(agg, out)
        from rsw_tools.plots import plot_mc

        agg["plots"] = [str(p) for p in plot_mc(agg, out)]
    else:
        agg = run_graph_mc(sc, args.runs, out, parallel=args.parallel, progress=not args.quiet,
                           layout="in-process" if args.in_process else "processes", cluster=cluster,
                           resume=resume)
    if args.json:
        summary = {k: v for k, v in agg.items() if k not in ("k", "ms_x", "chi", "ms_x_se", "ms_xtilde")}
        if isinstance(summary.get("exact"), dict):  # the curves are in aggregate.json
            summary["exact"] = {k: v for k, v in summary["exact"].items() if k not in ("ms_x", "ms_xtilde")}
        print(json.dumps(summary))
    else:
        print(f"{sc.name}: {agg.get('runs_complete', args.runs)}/{args.runs} runs x {sc.steps} steps "
              f"(seed {sc.seed}) -> {out}")
        if agg["ms_x"]:
            print(f"  E||x(N)||^2 = {agg['ms_x'][-1]:.6g}, ||chi(N)|| = {agg['chi'][-1]:.6g}")
            from rsw_cli.cli import exact_line

            print(exact_line(agg))
        if "all_equal_simulator" in agg:
            print(f"  every run equals the reference simulator: {agg['all_equal_simulator']}")
        for r in agg.get("per_run", []):
            if r.get("error"):
                print(f"  run {r['run_index']} failed: {r['error']}")
    return EXIT_OK if not agg.get("failed") else EXIT_FAIL


def add_parsers(sub: Any) -> None:
    """Register inspect, recover, plot, report and mc on an argparse subparsers object."""
    i = sub.add_parser("inspect", help="summarize a recorded run (also a truncated one)",
                       description="Scenario, seed, steps, message counts, attack and switching counts, "
                       "final and tail ||x||, and whether the file is complete or truncated.")
    i.add_argument("file", help="an rsw .mcap file")
    i.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    i.set_defaults(func=cmd_inspect)

    r = sub.add_parser("recover", help="rewrite a truncated run (writer killed) as a valid MCAP file",
                       description="Keeps every schema, channel, message and metadata record up to the last "
                       "complete chunk and adds rsw_result with complete=false, recovered=true.")
    r.add_argument("file", help="the truncated .mcap file")
    r.add_argument("out", help="where to write the recovered .mcap file")
    r.add_argument("--force", action="store_true", help="overwrite OUT if it exists")
    r.add_argument("--intact", action="store_true", help="rewrite even a file that is not truncated")
    r.set_defaults(func=cmd_recover)

    p = sub.add_parser("plot", help="paper-style figures of a recorded run (PNG)",
                       description="Writes <stem>-modes.png (sigma, sigma_bar, attacks), <stem>-norm.png "
                       "(||x|| of the run), <stem>-states.png (x_i) and, when the monitor was recorded, "
                       "<stem>-monitor.png (its estimates, intervals, design rates and alarms) and, with a scenario "
                       "`detector` block, <stem>-detector.png (its statistic, threshold, alarms and the deceived "
                       "steps), against time k*sample_time.")
    p.add_argument("file", help="an rsw .mcap file")
    p.add_argument("--out", help="output directory (default: the file's directory)")
    p.add_argument("--linear", action="store_true", help="linear instead of logarithmic ||x|| axis")
    p.set_defaults(func=cmd_plot)

    h = sub.add_parser("report", help="one self-contained HTML page of a run or a Monte Carlo folder",
                       description="Interactive charts (uPlot, inlined with the data: the page needs no network) "
                       "and the full-resolution numbers. For a run: the scenario, the `rsw inspect` summary, x(k) "
                       "beside the received xbar(k), ||x(k)||, sigma/sigma_bar with the attack lanes, the monitor's "
                       "estimates and alarms, and a hosted detector's statistic, threshold and alarms (noisy "
                       "scenarios with `detector:`). For a folder of `rsw run --runs`: E||x(k)||^2 and ||chi(k)|| "
                       "with the per-run spread, psi beside E||xtilde||^2, and the per-run table. Charts keep the min "
                       "and max per bucket of steps; tables are never downsampled.")
    h.add_argument("source", help="an rsw .mcap file or a Monte Carlo folder (with aggregate.json)")
    h.add_argument("--out", required=True, help="the .html file to write")
    h.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    h.set_defaults(func=cmd_report)

    m = sub.add_parser("mc", help="Monte Carlo: R seeded runs through the node graph, aggregated",
                       description="Run r uses the seed streams of simulator run r. Writes run-rrrr.mcap, "
                       "aggregate.json, aggregate.csv (k, t, E||x||^2, ||chi||), runs.csv and mc.png.")
    m.add_argument("scenario", help="built-in name or path to a scenario YAML")
    m.add_argument("--runs", type=int, required=True, help="number of runs R")
    m.add_argument("--out", help="output directory (default: runs/mc-<name>-s<seed>-<time>)")
    m.add_argument("--parallel", type=int, default=None,
                   help="runs at a time, each in its own processes on its own domain (default 2)")
    m.add_argument("--steps", type=int, help="override the scenario's steps")
    m.add_argument("--seed", type=int, help="override the scenario's seed")
    m.add_argument("--in-process", action="store_true", help="compose each run's nodes in one process")
    m.add_argument("--simulate-only", action="store_true", help="aggregate the reference simulator only (no ROS)")
    m.add_argument("--force", action="store_true", help="write into a non-empty --out")
    m.add_argument("--cluster", metavar="ADDRESS", help="run on a Dask cluster: local[:N] (an embedded cluster of N "
                   "workers, default 2) or a scheduler address such as tcp://HOST:8786 (see docs/CLUSTER.md)")
    m.add_argument("--resume", action="store_true", help="continue an interrupted study in --out: runs whose file "
                   "holds a complete run are kept, the others run")
    m.add_argument("--quiet", action="store_true", help="no progress bar")
    m.add_argument("--json", action="store_true", help="print the aggregate's summary as one JSON object")
    m.set_defaults(func=cmd_mc)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="rsw", description="rsw run tools: inspect, recover, plot, mc.")
    sub = parser.add_subparsers(dest="command", required=True)
    add_parsers(sub)
    args = parser.parse_args(argv)
    from rsw_cli.cli import dispatch

    return dispatch(args.command, args)


if __name__ == "__main__":
    sys.exit(main())
