"""The `rsw` command line: run scenarios through the node graph, simulate, benchmark."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from rsw_bringup import beyond, compare, gallery, stress_cli, tools_cli
from rsw_core import design_cli
from rsw_core import scenario as scn

EXIT_OK, EXIT_FAIL, EXIT_USAGE = 0, 1, 2


class UsageError(ValueError):
    """A command-line option is wrong (exit 2)."""


def _root() -> Path:
    import os

    return Path(os.environ.get("RSW_ROOT", Path.cwd()))


def _load(spec: str, steps: int | None, seed: int | None, law: str | None = None) -> scn.Scenario:
    sc = scn.load(spec)
    if steps is not None or seed is not None or law is not None:
        sc = sc.with_overrides(steps=steps, seed=seed, law=law)
    for w in sc.warnings:
        print(f"warning: {sc.name}: {w}", file=sys.stderr)
    return sc


def _default_out(sc: scn.Scenario) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return _root() / "runs" / f"{sc.name}-s{sc.seed}-{stamp}.mcap"


def cmd_run(args: argparse.Namespace) -> int:
    from rsw_bringup import inspect_run, launcher

    if args.runs is not None:
        return _run_many(args)
    sc = _load(args.scenario, args.steps, args.seed, args.law)
    out = Path(args.out) if args.out else _default_out(sc)
    if out.suffix != ".mcap":
        raise UsageError(f"--out must name a .mcap file, got '{out}'")
    if out.exists() and not args.force:
        raise UsageError(f"--out '{out}' exists; pass --force to overwrite it")
    out.parent.mkdir(parents=True, exist_ok=True)
    layout = "in-process" if args.in_process else "processes"
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        raise UsageError(f"--domain-id must be in 0..232, got {args.domain_id}")
    if not args.period_ms > 0:
        raise UsageError(f"--period-ms must be > 0, got {args.period_ms}")
    timing = launcher.Timing(mode=args.mode, period_ms=args.period_ms, on_miss=args.on_miss)
    try:
        with launcher.interruptible():
            res = launcher.run(sc, out, layout=layout, domain_id=args.domain_id, timeout_s=args.timeout,
                               discovery=args.discovery, timing=timing)
    except launcher.Interrupted as exc:
        print(f"rsw run: {exc}; {_partial(out)}", file=sys.stderr)
        return 128 + exc.signum
    except launcher.RunError as exc:
        print(f"rsw run: failed: {exc}\n{_partial(out)}", file=sys.stderr)
        return EXIT_FAIL
    s = inspect_run.inspect(out)
    s.update(run_id=res.run_id, domain_id=res.domain_id, seconds=round(res.seconds, 3))
    if args.json:
        print(json.dumps(s))
    else:
        print(f"run {res.run_id}: {sc.name} seed {sc.seed}, {s['steps']} steps in {res.seconds:.2f} s "
              f"(domain {res.domain_id}, {layout})")
        print(f"  file:       {out}")
        print(f"  attacks:    {s['deception_steps']} deception steps delivered "
              f"({s['deception_attempts']} attempted), {s['dos_steps']} DoS steps")
        print(f"  final ||x||: {s['final_norm']:.6g}")
        if args.mode == "realtime":
            print(f"  real time:  period {args.period_ms} ms, {s['deadline_misses']} deadline misses "
                  f"({s['deadline_misses_without_dos']} without DoS), jitter p50 {s['jitter_ms_p50']:.3f} ms, "
                  f"p99 {s['jitter_ms_p99']:.3f} ms")
    return EXIT_OK if s["complete"] else EXIT_FAIL


def _partial(out: Path) -> str:
    """What a failed or interrupted run left behind."""
    from rsw_bringup import inspect_run

    if not out.exists():
        return "no file was written"
    s = inspect_run.inspect(out)
    state = "truncated (no summary)" if s["truncated"] else "finalized, marked incomplete"
    return f"{out}: {s['steps']} of {s['planned_steps']} steps recorded, {state}"


def _run_many(args: argparse.Namespace) -> int:
    """`rsw run --runs R`: R seeded runs through the graph, one MCAP per run in one folder."""
    from rsw_bringup import tools_cli

    if args.law is not None:
        raise UsageError("--law with --runs: write the law into the scenario file")
    mc = argparse.Namespace(scenario=args.scenario, runs=args.runs, out=args.out, parallel=args.parallel,
                            steps=args.steps, seed=args.seed, in_process=args.in_process, simulate_only=False,
                            force=args.force, quiet=False, json=args.json)
    return tools_cli.cmd_mc(mc)


def cmd_simulate(args: argparse.Namespace) -> int:
    from rsw_bringup.montecarlo import simulate_aggregate

    sc = _load(args.scenario, args.steps, args.seed, args.law)
    if args.runs < 1:
        raise UsageError(f"--runs must be >= 1, got {args.runs}")
    out = simulate_aggregate(sc, args.runs)
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{sc.name}: {args.runs} runs x {sc.steps} steps (seed {sc.seed})")
        print(f"  E||x(N)||^2 = {out['ms_x'][-1]:.6g}, ||chi(N)|| = {out['chi'][-1]:.6g}")
    return EXIT_OK


def cmd_bench(args: argparse.Namespace) -> int:
    from rsw_bringup import bench

    return bench.main(args)


def cmd_scenarios(args: argparse.Namespace) -> int:
    for name in scn.builtin_names():
        sc = scn.load(name)
        print(f"{name}: {sc.description.split('.')[0]}.")
    return EXIT_OK


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rsw", description="Emulate networked switched control systems under "
                                "deception and DoS attacks as a ROS 2 node graph; record every run to MCAP.")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="run a scenario through the node graph and record it",
                       description="Start plant, attacker, controller and recorder on a domain of their own "
                       "(localhost-only discovery), run in lockstep, write one MCAP file, print a summary.")
    r.add_argument("scenario", help="built-in name (see `rsw scenarios`) or path to a scenario YAML")
    r.add_argument("--steps", type=int, help="override the scenario's steps")
    r.add_argument("--seed", type=int, help="override the scenario's seed")
    r.add_argument("--out", help="output .mcap (default: runs/<name>-s<seed>-<time>.mcap in the checkout)")
    r.add_argument("--law", choices=list(scn.LAWS), help="override the scenario's switching law")
    r.add_argument("--runs", type=int, help="Monte Carlo: R seeded runs (run r = simulator run r); --out is then "
                   "a folder with run-rrrr.mcap, aggregate.json/.csv, runs.csv and mc.png")
    r.add_argument("--parallel", type=int, default=2, help="with --runs: runs at a time (default 2)")
    r.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    r.add_argument("--in-process", action="store_true", help="compose all nodes in one process, one executor")
    r.add_argument("--domain-id", type=int, help="ROS domain id to use (default: a free one from 101..232)")
    r.add_argument("--timeout", type=float, help="seconds before the run is declared stuck")
    r.add_argument("--mode", choices=["lockstep", "realtime"], default="lockstep",
                   help="lockstep (deterministic, default) or realtime (plant on a wall-clock timer)")
    r.add_argument("--period-ms", type=float, default=10.0, help="realtime: step period in ms (default 10)")
    r.add_argument("--on-miss", choices=["hold", "zero"], default="hold",
                   help="realtime: the plant's input when u(k) misses its deadline (hold the last u, or 0)")
    r.add_argument("--discovery", choices=["localhost", "subnet"], default="localhost",
                   help="DDS discovery range (default localhost; subnet opens the run to the network)")
    r.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    r.set_defaults(func=cmd_run)

    s = sub.add_parser("simulate", help="the vectorized reference simulator (no ROS)")
    s.add_argument("scenario")
    s.add_argument("--runs", type=int, default=100)
    s.add_argument("--steps", type=int)
    s.add_argument("--seed", type=int)
    s.add_argument("--law", choices=list(scn.LAWS), help="override the scenario's switching law")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_simulate)

    b = sub.add_parser("bench", help="measure loop speed against rclpy and UDP ring floors",
                       description="Lockstep loop steps/s (recorded, unrecorded, in-process) against "
                       "three-process rings (rclpy SingleThreaded/Events executors, plain UDP), one run.")
    b.add_argument("--steps", type=int, default=3000, help="steps (ring cycles) per measurement")
    b.add_argument("--only", help="comma-separated suites: loop, realtime, lmi, sim, parallel, soak "
                   "(default: all but soak)")
    b.add_argument("--soak-steps", type=int, default=100_000, help="soak suite: lockstep steps (default 100000)")
    b.add_argument("--period-ms", type=float, default=10.0, help="realtime suite: step period (default 10 ms)")
    b.add_argument("--rt-seconds", type=float, default=30.0, help="realtime suite: duration (default 30 s)")
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=cmd_bench)

    design_cli.add_parsers(sub)
    compare.add_parser(sub)
    stress_cli.add_parser(sub)
    beyond.add_parser(sub)
    tools_cli.add_parsers(sub)
    gallery.add_parser(sub)

    c = sub.add_parser("scenarios", help="list the built-in scenarios")
    c.set_defaults(func=cmd_scenarios)
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return int(args.func(args))
    except (scn.ScenarioError, UsageError) as exc:
        print(f"rsw {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
