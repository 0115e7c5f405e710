"""`rsw compare`: the switching laws side by side in the reference simulator (no ROS)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from rsw_analysis.laws import compare
from rsw_cli.errors import UsageError
from rsw_core import scenario as scn
from rsw_tools.plots import plot_laws as plot


def cmd_compare(args: argparse.Namespace) -> int:
    sc = scn.load(args.scenario)
    if args.steps is not None or args.seed is not None:
        sc = sc.with_overrides(steps=args.steps, seed=args.seed)
    laws = [w.strip() for w in (args.laws or ",".join(scn.LAWS)).split(",") if w.strip()]
    bad = [w for w in laws if w not in scn.LAWS]
    problems = []
    if not laws or bad:
        problems.append(f"--laws: must be a comma-separated list of {', '.join(scn.LAWS)}; got {args.laws!r}")
    elif sc.supervisor is None and any(w != "time" for w in laws):
        asked = "--laws" if args.laws else "the default --laws time,state,mixed"
        problems.append(f"{asked}: the state and mixed laws need the scenario's supervisor section (Q_p, mu), "
                        f"which {sc.name} has not; use --laws time, or a scenario with a supervisor "
                        "(e.g. example2)")
    if args.runs < 1:
        problems.append(f"--runs: must be >= 1, got {args.runs}")
    if problems:
        raise UsageError("; ".join(problems))
    for w in sc.warnings:
        print(f"warning: {w}", file=sys.stderr)
    result = compare(sc, laws, args.runs, args.reach)
    png = Path(args.plot) if args.plot else None
    if png is not None:
        png.parent.mkdir(parents=True, exist_ok=True)
        plot(result, sc, png)
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"{sc.name}: {args.runs} runs x {sc.steps} steps, seed {sc.seed}")
    reach = f"runs staying <= {args.reach:g}"
    print(f"{'law':6} {'E||x(N)||^2':>12} {'switches':>9} {'strategy':>9} {reach:>24} {'mean k from':>12}")
    for law, r in result.items():
        ttr = "-" if r["time_to_reach_mean_steps"] is None else f"{r['time_to_reach_mean_steps']:.1f}"
        print(f"{law:6} {r['final_ms_x']:12.3g} {r['mode_switches_mean']:9.1f} {r['strategy_changes_mean']:9.2f} "
              f"{r['runs_reaching']:>17} of {args.runs:<4} {ttr:>12}")
    print("  (mean k from: the mean, over the runs that get there, of the step from which ||x|| stays below it)")
    if png is not None:
        print(f"plot: {png}")
    return 0


def add_parser(sub: Any) -> None:
    c = sub.add_parser("compare", help="compare switching laws in the reference simulator",
                       description="E||x(k)||^2, ||chi(k)||, switches, strategy changes and time to reach a "
                       "norm, for each law over R seeded runs (no ROS).")
    c.add_argument("scenario", help="built-in name (see `rsw scenarios`) or path to a scenario YAML")
    c.add_argument("--laws", help="comma-separated laws to compare (default time,state,mixed; state and mixed "
                   "need the scenario's supervisor section)")
    c.add_argument("--runs", type=int, default=100, help="seeded simulator runs per law (default %(default)s)")
    c.add_argument("--steps", type=int, help="override the scenario's steps")
    c.add_argument("--seed", type=int, help="override the scenario's seed")
    c.add_argument("--reach", type=float, default=1e-3,
                   help="norm whose reaching step is reported (default %(default)g)")
    c.add_argument("--plot", help="write a PNG like the paper's Figs. 6-8 here")
    c.add_argument("--json", action="store_true", help="print one JSON object keyed by law")
    c.set_defaults(func=cmd_compare)
