"""`rsw stress`: how far does the paper's guarantee hold under an attack model it does not assume?"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping
from typing import Any

from rsw_cli.emit import emit, png_path
from rsw_cli.errors import UsageError
from rsw_core import attack_models, stress
from rsw_core import scenario as scn
from rsw_core.stress import StressResult
from rsw_tools.figures import fmt_value as _fmt
from rsw_tools.plots import params_text as _params
from rsw_tools.plots import plot_stress as plot


def report(res: StressResult) -> str:
    m, b = res["model_result"], res["baseline_result"]
    lines = [f"{res['scenario']} ({res['law']} law): {res['runs']} runs x {res['steps']} steps, seed {res['seed']}, "
             f"attack {res['model']} {_params(res['params'])}",
             f"  psi = {_fmt(res['psi'])} ({res['psi_source']}); tail = last {m['tail_steps']} steps; "
             f"compared: {res['quantity']}"]
    lines += [f"  note: {n}" for n in res["notes"]]
    rows = [("tail mean", "tail_ms"), ("tail mean of ||x||^2", "plant_tail_ms"),
            ("max of the mean in tail", "max_ms_in_tail"), ("runs exceeding", "runs_exceeding"),
            ("fraction exceeding", "fraction_exceeding"), ("worst run tail mean", "worst_run_tail_ms"),
            ("run tail p95", "run_tail_ms_p95")]
    lines.append(f"  {'':24} {res['model']:>16} {'bernoulli twin':>16}")
    mt: Mapping[str, Any] = m  # rows by name: the TypedDict read as a plain mapping
    bt: Mapping[str, Any] = b
    for label, key in rows:
        lines.append(f"  {label:24} {_fmt(mt[key]):>16} {_fmt(bt[key]):>16}")
    for label, key in (("DoS rate", "dos_rate"), ("mean DoS burst", "mean_burst"), ("max DoS burst", "max_burst"),
                       ("deception rate", "deception_rate"), ("max ||x_a||", "max_x_a_norm")):
        lines.append(f"  {label:24} {_fmt(m['attack'][key]):>16} {_fmt(b['attack'][key]):>16}")
    me, be = m.get("exact", {}), b.get("exact", {})
    if me.get("covered") or be.get("covered"):
        for label, key in (("exact tail mean", "tail_ms"), ("exact max in tail", "max_ms_in_tail"),
                           ("MC within 95% of exact", "mc_within_95")):
            lines.append(f"  {label:24} {_fmt(me.get(key)):>16} {_fmt(be.get(key)):>16}")
    if "monitor" in m and "monitor" in b:
        mm: Mapping[str, Any] = m["monitor"]
        bm: Mapping[str, Any] = b["monitor"]
        for label, key in (("runs with DoS alarm", "runs_with_dos_alarm"),
                           ("runs w/ deception alarm", "runs_with_deception_alarm"),
                           ("runs with bound alarm", "runs_with_bound_alarm")):
            lines.append(f"  {label:24} {_fmt(mm[key]):>16} {_fmt(bm[key]):>16}")
    lines.append("  verdict: " + stress.verdict(res))
    return "\n".join(lines)


def public(res: StressResult) -> dict[str, Any]:
    """The JSON result: everything but the raw curves, plus E||x(k)||^2 of both."""
    out = {k: v for k, v in res.items() if k != "_curves"}
    out["model_ms"] = res["_curves"]["model_ms"].tolist()
    out["baseline_ms"] = res["_curves"]["baseline_ms"].tolist()
    return out


def _check_required(model: str, params: dict[str, Any]) -> None:
    """Every required model parameter at once, named as the --param to type (not as a scenario field)."""
    from rsw_core import attack_models

    for registry in (attack_models.DOS_MODELS, attack_models.DECEPTION_MODELS):
        plugin = registry.get(model)
        if plugin is None or plugin.bernoulli:
            continue
        missing = [k for k in plugin.required if k not in params]
        if missing:
            units = plugin.units
            raise UsageError("--param", f"--attack {model} needs " + " ".join(f"--param {k}=N" for k in missing)
                             + " (" + "; ".join(f"{k}: {units.get(k, '')}" for k in missing) + ")")


def cmd_stress(args: argparse.Namespace) -> int:
    sc = scn.load(args.scenario)
    if args.seed is not None:
        sc = sc.with_overrides(seed=args.seed)
    if args.steps is not None and args.steps < 1:
        raise UsageError("--steps", f"must be >= 1, got {args.steps}")
    png = png_path(args.plot)
    params = stress.parse_params(args.param)
    _check_required(args.attack, params)
    if args.cluster is None:
        res = stress.stress(sc, args.attack, params, runs=args.runs, steps=args.steps,
                            psi=args.psi, with_monitor=not args.no_monitor)
    else:
        from rsw_analysis import cluster

        cluster.parse(args.cluster)  # a bad value is an error before anything starts
        with cluster.simulator(args.cluster) as sim:
            res = stress.stress(sc, args.attack, params, runs=args.runs, steps=args.steps,
                                psi=args.psi, with_monitor=not args.no_monitor, simulate_runs=sim)
    return emit(res, as_json=args.json, report=report, png=png, plot=plot, public=public)


def add_parser(sub: Any) -> None:
    s = sub.add_parser("stress", help="Monte Carlo under an attack model beside Bernoulli at the same mean rates",
                       description="Runs the reference simulator (no ROS) under --attack MODEL and under the paper's "
                       "Bernoulli attacks with the same mean rates, and reports E||x(k)||^2 against the designed psi, "
                       "the fraction of runs whose tail (last quarter) exceeds psi, the worst run, and the online "
                       "monitor's alarms.")
    param_names = "; ".join(f"{m.name}: {' '.join(m.params)}" for kind in attack_models.KINDS
                            for m in attack_models.registry(kind).values() if m.params)
    s.add_argument("scenario", help="built-in name or scenario YAML")
    s.add_argument("--attack", required=True, choices=stress.MODELS, help="the attack model to test")
    s.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                   help=f"model parameter ({param_names}) or attack rate (alpha_bar, beta_bar, gamma); repeatable")
    s.add_argument("--runs", type=int, default=1000, help="simulator runs per model (default %(default)s)")
    s.add_argument("--steps", type=int, help="override the scenario's steps")
    s.add_argument("--seed", type=int, help="override the scenario's seed")
    s.add_argument("--psi", type=float, help="test against this bound instead of the designed psi")
    s.add_argument("--no-monitor", action="store_true", help="skip the online monitor's replay over the runs")
    s.add_argument("--plot", help="write the E||x(k)||^2 figure here (.png)")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("--cluster", metavar="ADDRESS", help="both models' runs as batches on a Dask cluster: local[:N] "
                   "or a scheduler address (docs/CLUSTER.md); the result equals a local one")
    s.set_defaults(func=cmd_stress)


if __name__ == "__main__":
    sys.exit("use: scripts/rsw stress ...")
