"""`rsw stress`: how far does the paper's guarantee hold under an attack model it does not assume?"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from rsw_core import scenario as scn
from rsw_core import stress


def plot(res: dict[str, Any], path: Path, title: str | None = None) -> None:
    """E||x(k)||^2 under the model and its Bernoulli twin, the worst run, and psi (log scale)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    c = res["_curves"]
    t = c["k"] * c["sample_time"]
    fig, ax = plt.subplots(figsize=(7.5, 4.2), constrained_layout=True)
    floor = 1e-12
    q = "x̃" if res["law"] == "time" else "x"
    ax.semilogy(t, np.maximum(c["model_ms"], floor), color="#c0392b", label=f"E||{q}||² under {res['model']}")
    ax.semilogy(t, np.maximum(c["baseline_ms"], floor), color="#1f4e9c",
                label=f"E||{q}||² under Bernoulli, same mean rates")
    ax.semilogy(t, np.maximum(c["worst"], floor), color="#c0392b", alpha=0.35, lw=0.9,
                label=f"worst run ({res['model_result']['worst_run']}) ||{q}||²")
    if res["psi"] is not None and res["threshold"] > 0:
        label = "psi (designed)" if res["psi"] > 0 else "convergence threshold (psi = 0)"
        ax.axhline(res["threshold"], color="#2e7d32", ls="--", label=label)
    ax.set_xlabel("time [s]" if c["sample_time"] != 1.0 else "step k")
    ax.set_ylabel("||x̃||², x̃ = [x(k); x̄(k-1)]" if res["law"] == "time" else "||x||²")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8.5, loc="best")
    ax.set_title(title or f"{res['scenario']} ({res['law']} law), {res['runs']} runs: {res['model']} "
                 f"{_params(res['params'])}", fontsize=10.5)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _params(p: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in p.items())


def fmt_value(v: Any, digits: int = 4) -> str:
    """A table cell: '-' for None, floats to `digits` significant digits, anything else as is."""
    return "-" if v is None else (f"{v:.{digits}g}" if isinstance(v, float) else str(v))


_fmt = fmt_value


def report(res: dict[str, Any]) -> str:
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
    for label, key in rows:
        lines.append(f"  {label:24} {_fmt(m[key]):>16} {_fmt(b[key]):>16}")
    for label, key in (("DoS rate", "dos_rate"), ("mean DoS burst", "mean_burst"), ("max DoS burst", "max_burst"),
                       ("deception rate", "deception_rate"), ("max ||x_a||", "max_x_a_norm")):
        lines.append(f"  {label:24} {_fmt(m['attack'][key]):>16} {_fmt(b['attack'][key]):>16}")
    if "monitor" in m:
        for label, key in (("runs with DoS alarm", "runs_with_dos_alarm"),
                           ("runs w/ deception alarm", "runs_with_deception_alarm"),
                           ("runs with bound alarm", "runs_with_bound_alarm")):
            lines.append(f"  {label:24} {_fmt(m['monitor'][key]):>16} {_fmt(b['monitor'][key]):>16}")
    lines.append("  verdict: " + stress.verdict(res))
    return "\n".join(lines)


def public(res: dict[str, Any]) -> dict[str, Any]:
    """The JSON result: everything but the raw curves, plus E||x(k)||^2 of both."""
    out = {k: v for k, v in res.items() if k != "_curves"}
    out["model_ms"] = res["_curves"]["model_ms"].tolist()
    out["baseline_ms"] = res["_curves"]["baseline_ms"].tolist()
    return out


def cmd_stress(args: argparse.Namespace) -> int:
    sc = scn.load(args.scenario)
    if args.seed is not None:
        sc = sc.with_overrides(seed=args.seed)
    if args.steps is not None and args.steps < 1:
        raise scn.ScenarioError("--steps", f"must be >= 1, got {args.steps}")
    png = Path(args.plot) if args.plot else None
    if png is not None and png.suffix != ".png":
        raise scn.ScenarioError("--plot", f"must name a .png file, got '{png}'")
    res = stress.stress(sc, args.attack, stress.parse_params(args.param), runs=args.runs, steps=args.steps,
                        psi=args.psi, with_monitor=not args.no_monitor)
    if png is not None:
        png.parent.mkdir(parents=True, exist_ok=True)
        plot(res, png)
    if args.json:
        print(json.dumps(public(res)))
    else:
        print(report(res))
        if png is not None:
            print(f"plot: {png}")
    return 0


def add_parser(sub: Any) -> None:
    s = sub.add_parser("stress", help="Monte Carlo under an attack model beside Bernoulli at the same mean rates",
                       description="Runs the reference simulator (no ROS) under --attack MODEL and under the paper's "
                       "Bernoulli attacks with the same mean rates, and reports E||x(k)||^2 against the designed psi, "
                       "the fraction of runs whose tail (last quarter) exceeds psi, the worst run, and the online "
                       "monitor's alarms.")
    s.add_argument("scenario", help="built-in name or scenario YAML")
    s.add_argument("--attack", required=True, choices=stress.MODELS)
    s.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                   help="model parameter (burst=5; window=20 max_intervals=1 max_steps=5 length=5 "
                   "placement=after_switch; record_from=0 window=30 start=100 duration=50) or attack rate "
                   "(alpha_bar, beta_bar, gamma); repeatable")
    s.add_argument("--runs", type=int, default=1000)
    s.add_argument("--steps", type=int)
    s.add_argument("--seed", type=int)
    s.add_argument("--psi", type=float, help="test against this bound instead of the designed psi")
    s.add_argument("--no-monitor", action="store_true", help="skip the online monitor's replay over the runs")
    s.add_argument("--plot", help="write the E||x(k)||^2 figure here (.png)")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=cmd_stress)


if __name__ == "__main__":
    sys.exit("use: scripts/rsw stress ...")
