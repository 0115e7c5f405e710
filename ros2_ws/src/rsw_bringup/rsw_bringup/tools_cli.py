"""`rsw inspect|recover|plot|mc`: look at recorded runs, recover killed ones, plot, Monte Carlo.

`add_parsers(sub)` registers the subcommands on the `rsw` parser's subparsers; each sets
`func(args) -> int` (0 ok, 1 a run failed, 2 bad input, with a one-line message and no traceback).
`python -m rsw_bringup.tools_cli CMD ...` runs them on their own.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

EXIT_OK, EXIT_FAIL, EXIT_USAGE = 0, 1, 2


def _fail(cmd: str, msg: str) -> int:
    print(f"rsw {cmd}: error: {msg}", file=sys.stderr)
    return EXIT_USAGE


def cmd_inspect(args: argparse.Namespace) -> int:
    from rsw_bringup.inspect_run import InspectError, format_summary, inspect

    try:
        s = inspect(args.file)
    except InspectError as exc:
        return _fail("inspect", str(exc))
    print(json.dumps(s) if args.json else format_summary(s))
    return EXIT_OK


def cmd_recover(args: argparse.Namespace) -> int:
    from rsw_bringup.recover import RecoverError, recover

    out = Path(args.out)
    if out.exists() and not args.force:
        return _fail("recover", f"'{out}' exists; pass --force to overwrite it")
    try:
        n = recover(args.file, out, force=args.intact)
    except RecoverError as exc:
        return _fail("recover", str(exc))
    print(f"recovered {n} messages from {args.file} into {out}")
    return EXIT_OK


def cmd_plot(args: argparse.Namespace) -> int:
    from rsw_bringup.inspect_run import InspectError
    from rsw_bringup.plots import plot_run

    out = Path(args.out) if args.out else Path(args.file).resolve().parent
    try:
        paths = plot_run(args.file, out, logy=not args.linear)
    except InspectError as exc:
        return _fail("plot", str(exc))
    for p in paths:
        print(p)
    return EXIT_OK


def cmd_mc(args: argparse.Namespace) -> int:
    import time

    from rsw_bringup.montecarlo import run_graph_mc, simulate_aggregate, write_aggregate
    from rsw_core import scenario as scn

    if args.runs < 1:
        return _fail("mc", f"--runs must be >= 1, got {args.runs}")
    if args.parallel < 1:
        return _fail("mc", f"--parallel must be >= 1, got {args.parallel}")
    try:
        sc = scn.load(args.scenario)
        if args.steps is not None or args.seed is not None:
            sc = sc.with_overrides(steps=args.steps, seed=args.seed)
    except scn.ScenarioError as exc:
        return _fail("mc", str(exc))
    root = Path.cwd()
    out = Path(args.out) if args.out else root / "runs" / f"mc-{sc.name}-s{sc.seed}-{time.strftime('%Y%m%d-%H%M%S')}"
    if out.exists() and any(out.iterdir()) and not args.force:
        return _fail("mc", f"--out '{out}' is not empty; pass --force to write into it")
    if args.simulate_only:
        agg: dict[str, Any] = simulate_aggregate(sc, args.runs)
        out.mkdir(parents=True, exist_ok=True)
        write_aggregate(agg, out)
        from rsw_bringup.plots import plot_mc

        agg["plots"] = [str(p) for p in plot_mc(agg, out)]
    else:
        agg = run_graph_mc(sc, args.runs, out, parallel=args.parallel, progress=not args.quiet,
                           layout="in-process" if args.in_process else "processes")
    if args.json:
        print(json.dumps({k: v for k, v in agg.items() if k not in ("k", "ms_x", "chi")}))
    else:
        print(f"{sc.name}: {agg.get('runs_complete', args.runs)}/{args.runs} runs x {sc.steps} steps "
              f"(seed {sc.seed}) -> {out}")
        if agg["ms_x"]:
            print(f"  E||x(N)||^2 = {agg['ms_x'][-1]:.6g}, ||chi(N)|| = {agg['chi'][-1]:.6g}")
        if "all_equal_simulator" in agg:
            print(f"  every run equals the reference simulator: {agg['all_equal_simulator']}")
        for r in agg.get("per_run", []):
            if r.get("error"):
                print(f"  run {r['run_index']} failed: {r['error']}")
    return EXIT_OK if not agg.get("failed") else EXIT_FAIL


def add_parsers(sub: Any) -> None:
    """Register inspect, recover, plot and mc on an argparse subparsers object."""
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
                       "(||x|| with psi) and <stem>-states.png (x_i) against time k*sample_time.")
    p.add_argument("file", help="an rsw .mcap file")
    p.add_argument("--out", help="output directory (default: the file's directory)")
    p.add_argument("--linear", action="store_true", help="linear instead of logarithmic ||x|| axis")
    p.set_defaults(func=cmd_plot)

    m = sub.add_parser("mc", help="Monte Carlo: R seeded runs through the node graph, aggregated",
                       description="Run r uses the seed streams of simulator run r. Writes run-rrrr.mcap, "
                       "aggregate.json, aggregate.csv (k, t, E||x||^2, ||chi||), runs.csv and mc.png.")
    m.add_argument("scenario", help="built-in name or path to a scenario YAML")
    m.add_argument("--runs", type=int, required=True, help="number of runs R")
    m.add_argument("--out", help="output directory (default: runs/mc-<name>-s<seed>-<time>)")
    m.add_argument("--parallel", type=int, default=2,
                   help="runs at a time, each in its own processes on its own domain (default 2)")
    m.add_argument("--steps", type=int, help="override the scenario's steps")
    m.add_argument("--seed", type=int, help="override the scenario's seed")
    m.add_argument("--in-process", action="store_true", help="compose each run's nodes in one process")
    m.add_argument("--simulate-only", action="store_true", help="aggregate the reference simulator only (no ROS)")
    m.add_argument("--force", action="store_true", help="write into a non-empty --out")
    m.add_argument("--quiet", action="store_true", help="no progress bar")
    m.add_argument("--json", action="store_true", help="print the aggregate's summary as one JSON object")
    m.set_defaults(func=cmd_mc)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="rsw", description="rsw run tools: inspect, recover, plot, mc.")
    sub = parser.add_subparsers(dest="command", required=True)
    add_parsers(sub)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
