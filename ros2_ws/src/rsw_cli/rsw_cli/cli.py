"""The `rsw` command line: run scenarios through the node graph, simulate, benchmark."""

from __future__ import annotations

import argparse
import importlib
import json
import os
import re
import sys
import time
from pathlib import Path
from typing import Any

from rsw_cli.errors import (
    EXIT_FAIL,
    EXIT_OK,
    EXIT_SIGNAL_BASE,
    UsageError,
    handled_errors,
    quiet_broken_pipe,
    report,
)
from rsw_core import scenario as scn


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
    from rsw_analysis import inspect_run
    from rsw_bringup import launcher

    _check_run_flags(args)
    if args.runs is not None:
        if args.ros_args or args.namespace != "/rsw":
            raise UsageError("--namespace and --ros-args are for single runs, not with --runs")
        return _run_many(args)
    sc = _load(args.scenario, args.steps, args.seed, args.law)
    out = Path(args.out) if args.out else _default_out(sc)
    if out.suffix != ".mcap":
        raise UsageError(f"--out must name a .mcap file, got '{out}'")
    if out.exists() and not args.force:
        raise UsageError(f"--out '{out}' exists; pass --force to overwrite it")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out folder '{out.parent}' cannot be created: {exc.strerror}") from None
    if not os.access(out.parent, os.W_OK):
        raise UsageError(f"--out folder '{out.parent}' is not writable")
    layout = "in-process" if args.in_process else "processes"
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        raise UsageError(f"--domain-id must be in 0..232, got {args.domain_id}")
    if args.stall_timeout is not None and not args.stall_timeout > 0:
        raise UsageError(f"--stall-timeout must be > 0 seconds, got {args.stall_timeout}")
    if args.stall_periods is not None and args.stall_periods < 1:
        raise UsageError(f"--stall-periods must be >= 1, got {args.stall_periods}")
    try:
        namespace = launcher.check_namespace(args.namespace)
    except launcher.RunError as exc:
        raise UsageError(str(exc)) from None
    foxglove = _foxglove(args)
    timing = launcher.Timing(mode=args.mode, period_ms=DEFAULT_PERIOD_MS if args.period_ms is None else args.period_ms,
                             on_miss=args.on_miss or DEFAULT_ON_MISS)
    try:
        with launcher.interruptible():
            res = launcher.run(sc, out, layout=layout, domain_id=args.domain_id, timeout_s=args.timeout,
                               discovery=args.discovery, timing=timing, stall_timeout_s=args.stall_timeout,
                               stall_periods=args.stall_periods, namespace=namespace, ros_args=args.ros_args,
                               foxglove=foxglove)
    except launcher.Interrupted as exc:
        print(f"rsw run: {exc}; {_partial(out)}", file=sys.stderr)
        return EXIT_SIGNAL_BASE + exc.signum
    except launcher.RunError as exc:
        print(f"rsw run: failed: {exc}\n{_partial(out)}\nnode logs: {launcher.logs_dir(out)}", file=sys.stderr)
        return EXIT_FAIL
    s: dict[str, Any] = {**inspect_run.inspect(out), "run_id": res.run_id, "domain_id": res.domain_id,
                         "seconds": round(res.seconds, 3), "logs": str(res.logs)}
    if args.json:
        print(json.dumps(s))
    else:
        print(f"run {res.run_id}: {sc.name} seed {sc.seed}, {s['steps']} steps in {res.seconds:.2f} s "
              f"(domain {res.domain_id}, {layout})")
        print(f"  file:       {out}")
        if foxglove:
            print(f"  live view:  served on ws://{foxglove[0]}:{foxglove[1]} while the run went on (Foxglove)")
        print(f"  node logs:  {res.logs}")
        print(f"  attacks:    {s['deception_steps']} deception steps delivered "
              f"({s['deception_attempts']} attempted), {s['dos_steps']} DoS steps")
        print(f"  final ||x||: {s['final_norm']:.6g}")
        if args.mode == "realtime":
            print(f"  real time:  period {timing.period_ms:g} ms, {s['deadline_misses']} deadline misses "
                  f"({s['deadline_misses_without_dos']} without DoS), jitter p50 {s['jitter_ms_p50']:.3f} ms, "
                  f"p99 {s['jitter_ms_p99']:.3f} ms")
    return EXIT_OK if s["complete"] else EXIT_FAIL


DEFAULT_PERIOD_MS, DEFAULT_ON_MISS, DEFAULT_PARALLEL = 10.0, "hold", 2


def _foxglove(args: argparse.Namespace) -> tuple[str, int] | None:
    """(host, port) of the live view, checked free before anything starts; None without --foxglove."""
    if not args.foxglove:
        return None
    from rsw_bringup.live import DEFAULT_HOST, DEFAULT_PORT, port_problem

    host = args.foxglove_host or DEFAULT_HOST
    port = DEFAULT_PORT if args.foxglove_port is None else args.foxglove_port
    why = port_problem(host, port)
    if why:
        raise UsageError("--foxglove-port" if args.foxglove_host is None else "--foxglove-host",
                         f"{why}; pick another with --foxglove-port PORT")
    return host, port


def _check_run_flags(args: argparse.Namespace) -> None:
    """A flag that does not apply to what was asked is an error, never ignored; all of them at once."""
    bad: list[str] = []
    realtime = args.mode == "realtime"
    if args.period_ms is not None and not realtime:
        bad.append("--period-ms: applies only with --mode realtime")
    if args.period_ms is not None and not args.period_ms > 0:
        bad.append(f"--period-ms: must be > 0, got {args.period_ms}")
    if args.on_miss is not None and not realtime:
        bad.append("--on-miss: applies only with --mode realtime")
    for flag, value in (("--foxglove-port", args.foxglove_port), ("--foxglove-host", args.foxglove_host)):
        if value is not None and not args.foxglove:
            bad.append(f"{flag}: applies only with --foxglove")
    if args.foxglove_port is not None and not 1 <= args.foxglove_port <= 65535:
        bad.append(f"--foxglove-port: must be in 1..65535, got {args.foxglove_port}")
    if args.runs is not None and args.foxglove:
        bad.append("--foxglove: serves one run live; a Monte Carlo (--runs) is not served: drop --foxglove or --runs")
    if args.runs is None:
        if args.parallel is not None:
            bad.append("--parallel: applies only with --runs")
        if args.cluster is not None:
            bad.append("--cluster: applies only with --runs (a study of many runs)")
        if args.resume:
            bad.append("--resume: applies only with --runs")
    else:
        if realtime:
            bad.append("--mode realtime: a Monte Carlo (--runs) runs in lockstep only; drop --mode or --runs")
        if args.law is not None:
            bad.append("--law: with --runs, write the law into the scenario file (switching.law)")
        if args.domain_id is not None:
            bad.append("--domain-id: with --runs every run leases a domain of its own; drop --domain-id")
        if args.discovery != "localhost":
            bad.append("--discovery: with --runs every run stays on localhost; drop --discovery")
        if args.timeout is not None:
            bad.append("--timeout: not used by --runs (each run has its own time limit); drop --timeout")
    if bad:
        raise UsageError("; ".join(bad))


def _partial(out: Path) -> str:
    """What a failed or interrupted run left behind."""
    from rsw_analysis import inspect_run

    if not out.exists():
        return "no file was written"
    s = inspect_run.inspect(out)
    state = "truncated (no summary)" if s["truncated"] else "finalized, marked incomplete"
    return f"{out}: {s['steps']} of {s['planned_steps']} steps recorded, {state}"


def _run_many(args: argparse.Namespace) -> int:
    """`rsw run --runs R`: R seeded runs through the graph, one MCAP per run in one folder."""
    from rsw_cli import tools_cli

    mc = argparse.Namespace(scenario=args.scenario, runs=args.runs, out=args.out,
                            parallel=DEFAULT_PARALLEL if args.parallel is None else args.parallel,
                            parallel_given=args.parallel is not None,
                            steps=args.steps, seed=args.seed, in_process=args.in_process, simulate_only=False,
                            force=args.force, quiet=False, json=args.json, cluster=args.cluster,
                            resume=args.resume)
    return tools_cli.cmd_mc(mc)


def cmd_simulate(args: argparse.Namespace) -> int:
    from rsw_analysis.montecarlo import simulate_aggregate

    sc = _load(args.scenario, args.steps, args.seed, args.law)
    if args.runs < 1:
        raise UsageError(f"--runs must be >= 1, got {args.runs}")
    if args.cluster is not None:
        from rsw_analysis import cluster

        cluster.parse(args.cluster)  # a bad value is an error before anything starts
    out = simulate_aggregate(sc, args.runs, cluster=args.cluster)
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{sc.name}: {args.runs} runs x {sc.steps} steps (seed {sc.seed})")
        print(f"  E||x(N)||^2 = {out['ms_x'][-1]:.6g}, ||chi(N)|| = {out['chi'][-1]:.6g}")
        print(exact_line(out))
    return EXIT_OK


def exact_line(agg: dict[str, Any]) -> str:
    """One line: the exact E||x(N)||^2 beside the Monte Carlo one, or why there is none."""
    ex = agg.get("exact") or {}
    if not ex.get("covered"):
        return f"  exact: not available ({ex.get('what', 'no Monte Carlo curve')}; see rsw moments)"
    se = (agg.get("ms_x_se") or [None])[-1]
    within = ex["mc_within_95"]
    return (f"  exact E||x(N)||^2 = {ex['final']:.6g} (rsw moments; Monte Carlo {agg['ms_x'][-1]:.6g}"
            + (f" +- {1.96 * se:.2g}" if se is not None else "") + "); the Monte Carlo mean is within its 95% "
            f"band of the exact curve at {100 * within:.1f}% of steps" if within is not None else ")")


BENCH_SUITES = ("loop", "realtime", "lmi", "sim", "stress", "moments", "soak", "parallel", "cluster")
"""rsw_bench.bench.SUITES, named here so `--help` needs no benchmark import (a test keeps them equal)."""


# Flags of `rsw bench`: (default, the suites that use it).
BENCH_FLAGS = {"steps": (3000, ("loop", "parallel", "cluster")), "soak_steps": (100_000, ("soak",)),
               "period_ms": (10.0, ("realtime",)), "rt_seconds": (30.0, ("realtime",))}


def _check_bench_flags(args: argparse.Namespace) -> None:
    """A size flag for a suite that is not run is an error (it would change nothing); then fill defaults."""
    suites = [w.strip() for w in str(args.only or ",".join(s for s in BENCH_SUITES if s not in ("soak", "cluster")))
              .split(",")
              if w.strip()]
    def names(users: tuple[str, ...]) -> str:
        return users[0] if len(users) == 1 else f"{', '.join(users[:-1])} and {users[-1]} suites"

    bad = [f"--{flag.replace('_', '-')}: applies only to the {names(users)}{' suite' if len(users) == 1 else ''}"
           f", not run by --only {args.only}"
           for flag, (_, users) in BENCH_FLAGS.items()
           if getattr(args, flag) is not None and not set(users) & set(suites)]
    if bad:
        raise UsageError("; ".join(bad))
    for flag, (default, _) in BENCH_FLAGS.items():
        if getattr(args, flag) is None:
            setattr(args, flag, default)


def cmd_bench(args: argparse.Namespace) -> int:
    from rsw_bench import bench

    _check_bench_flags(args)
    return bench.main(args)


def first_sentence(text: str) -> str:
    """Up to the first full stop that ends a sentence (not the one in 0.13)."""
    m = re.search(r"\.(\s|$)", text)
    return text[: m.start() + 1] if m else text


def cmd_scenarios(args: argparse.Namespace) -> int:
    for name in scn.builtin_names():
        sc = scn.load(name)
        print(f"{name}: {first_sentence(sc.description)}")
    return EXIT_OK


# The commands each CLI module adds, in `rsw --help` order. A module is imported only when one of
# its commands runs (or for --help and unknown commands): cvxpy alone takes 1.5 s to import here and
# `rsw run` needs none of them. A unit test checks each module adds exactly the commands listed.
MODULES: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("design_cli", "add_parsers", ("design", "sweep")),
    ("compare", "add_parser", ("compare",)),
    ("stress_cli", "add_parser", ("stress",)),
    ("detect_cli", "add_parser", ("detect",)),
    ("moments_cli", "add_parser", ("moments",)),
    ("tools_cli", "add_parsers", ("inspect", "recover", "plot", "report", "mc")),
    ("docs_cli", "add_parsers", ("gallery", "beyond", "detection")),
)
OWN = ("run", "simulate", "bench", "scenarios")  # defined here


def parser(command: str | None = None) -> argparse.ArgumentParser:
    """The whole parser, or, for a known `command`, the parser with only the module that defines it."""
    known = command in OWN or any(command in names for _, _, names in MODULES)
    modules = [m for m in MODULES if command in m[2]] if known else list(MODULES)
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
    r.add_argument("--parallel", type=int, help=f"with --runs: runs at a time (default {DEFAULT_PARALLEL})")
    r.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    r.add_argument("--cluster", metavar="ADDRESS", help="with --runs: run on a Dask cluster: local[:N] (embedded, "
                   "N workers, default 2) or a scheduler address such as tcp://HOST:8786 (docs/CLUSTER.md)")
    r.add_argument("--resume", action="store_true", help="with --runs: continue an interrupted study in --out "
                   "(runs whose file holds a complete run are kept)")
    r.add_argument("--in-process", action="store_true",
                   help="compose all nodes in one process, one executor; they hand each other messages "
                        "directly, DDS carries them only to readers elsewhere, and a writer process beside "
                        "it builds the MCAP records")
    r.add_argument("--domain-id", type=int, help="ROS domain id to use (default: a free one from 1..101)")
    r.add_argument("--namespace", default="/rsw", help="the nodes' namespace; topics are NS/plant/state, ... "
                   "(default /rsw). Anything after `--ros-args` at the end of the command line goes to every node")
    r.add_argument("--timeout", type=float, help="seconds before the run is declared stuck")
    r.add_argument("--stall-timeout", type=float, help="lockstep: stop the run (exit 1, naming the stalled "
                   "node) when no step is made for this many seconds (default 10)")
    r.add_argument("--stall-periods", type=int, help="realtime: stop the run when a node makes no progress for "
                   "this many periods (default 500)")
    r.add_argument("--mode", choices=["lockstep", "realtime"], default="lockstep",
                   help="lockstep (deterministic, default) or realtime (plant on a wall-clock timer)")
    r.add_argument("--period-ms", type=float,
                   help=f"with --mode realtime: step period in ms (default {DEFAULT_PERIOD_MS:g})")
    r.add_argument("--on-miss", choices=["hold", "zero"],
                   help="with --mode realtime: the plant's input when u(k) misses its deadline: hold the last u "
                   f"or 0 (default {DEFAULT_ON_MISS})")
    r.add_argument("--discovery", choices=["localhost", "subnet"], default="localhost",
                   help="DDS discovery range (default localhost; subnet opens the run to the network)")
    r.add_argument("--foxglove", action="store_true", help="serve the run live over the Foxglove WebSocket "
                   "protocol while it runs: every recorded topic with its ros2msg schema, CDR as recorded (the file "
                   "is the same without it)")
    r.add_argument("--foxglove-port", type=int, help="with --foxglove: the port (default 8765)")
    r.add_argument("--foxglove-host", help="with --foxglove: the address to bind (default 127.0.0.1, this machine "
                   "only; 0.0.0.0 opens the live view to the network)")
    r.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    r.set_defaults(func=cmd_run)

    s = sub.add_parser("simulate", help="the vectorized reference simulator (no ROS)",
                       description="R seeded runs of the attacked loop in numpy, with the very code the nodes call: "
                       "E||x(k)||^2 and the paper's ||chi(k)|| = ||sum_i x^i(k)||/R. Run r here is the graph run "
                       "with run index r.")
    s.add_argument("scenario", help="built-in name (see `rsw scenarios`) or path to a scenario YAML")
    s.add_argument("--runs", type=int, default=100, help="number of runs R (default %(default)s)")
    s.add_argument("--steps", type=int, help="override the scenario's steps")
    s.add_argument("--seed", type=int, help="override the scenario's seed")
    s.add_argument("--law", choices=list(scn.LAWS), help="override the scenario's switching law")
    s.add_argument("--cluster", metavar="ADDRESS", help="batches of runs on a Dask cluster: local[:N] or a "
                   "scheduler address (docs/CLUSTER.md); the aggregate is bit-identical to a local one")
    s.add_argument("--json", action="store_true", help="print the aggregate as one JSON object")
    s.set_defaults(func=cmd_simulate)

    b = sub.add_parser("bench", help="measure loop speed against rclpy and UDP ring floors",
                       description="In one run: lockstep loop steps/s (recorded, unrecorded, in-process) against "
                       "three-process rings (rclpy SingleThreaded/Events executors, plain UDP); real time (misses, "
                       "jitter); LMI compile/solve times; simulator and inspect speed; rsw stress per attack model; "
                       "exact moments; runs side by side; soak (opt-in).")
    b.add_argument("--steps", type=int, default=None,
                   help="loop and parallel suites: steps (ring cycles) per measurement (default 3000; the "
                        "in-process loop 4 times as many)")
    b.add_argument("--only", help="comma-separated suites: " + ", ".join(BENCH_SUITES)
                   + " (default: all but soak and cluster)")
    b.add_argument("--soak-steps", type=int, default=None, help="soak suite: lockstep steps (default 100000)")
    b.add_argument("--period-ms", type=float, default=None, help="realtime suite: step period (default 10 ms)")
    b.add_argument("--rt-seconds", type=float, default=None, help="realtime suite: duration (default 30 s)")
    b.add_argument("--json", action="store_true", help="print the results as one JSON object")
    b.set_defaults(func=cmd_bench)

    for module, add, _ in modules:
        getattr(importlib.import_module(f"rsw_cli.{module}"), add)(sub)

    c = sub.add_parser("scenarios", help="list the built-in scenarios",
                       description="Each built-in scenario's name and the first sentence of its description.")
    c.set_defaults(func=cmd_scenarios)
    return p


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    # `rsw run ... --ros-args ARGS`: everything from --ros-args on goes to every node unchanged.
    ros_args: list[str] = []
    if "--ros-args" in argv:
        cut = argv.index("--ros-args")
        argv, ros_args = argv[:cut], argv[cut + 1:]
    args = parser(argv[0] if argv and not argv[0].startswith("-") else None).parse_args(argv)
    args.ros_args = ros_args
    if ros_args and args.command != "run":
        return report(args.command, UsageError("--ros-args is only for `rsw run`"))
    return dispatch(args.command, args)


def dispatch(command: str, args: argparse.Namespace) -> int:
    """Run one subcommand; every error that reaches here becomes its message and exit code (rsw_cli.errors)."""
    try:
        code = int(args.func(args))
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit handler
        return code
    except KeyboardInterrupt as exc:
        return report(command, exc)
    except BrokenPipeError:
        quiet_broken_pipe()
    except Exception as exc:
        if isinstance(exc, handled_errors()):
            return report(command, exc)
        raise


if __name__ == "__main__":
    sys.exit(main())
