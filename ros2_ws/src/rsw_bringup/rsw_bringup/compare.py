"""`rsw compare`: the switching laws side by side in the reference simulator (no ROS)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from rsw_core import scenario as scn
from rsw_core.linalg import sqnorm
from rsw_core.simulate import simulate


def compare(sc: scn.Scenario, laws: list[str], runs: int, reach: float) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for law in laws:
        tr = simulate(sc.with_overrides(law=law), runs=runs)
        norms = np.sqrt(sqnorm(tr.x))  # (R, N+1)
        below = norms <= reach
        # first k from which the run stays below `reach` for good
        stays = np.flip(np.cumprod(np.flip(below, axis=1), axis=1), axis=1).astype(bool)
        first = np.where(stays.any(axis=1), np.argmax(stays, axis=1), -1)
        switches = (np.diff(tr.sigma, axis=1) != 0).sum(axis=1)
        strat = (np.diff(tr.strategy, axis=1) != 0).sum(axis=1)
        out[law] = {
            "ms_x": tr.ms_x.tolist(),
            "chi": tr.chi.tolist(),
            "mode_switches_mean": float(switches.mean()),
            "strategy_changes_mean": float(strat.mean()),
            "final_ms_x": float(tr.ms_x[-1]),
            "reach_norm": reach,
            "time_to_reach_mean_steps": float(first[first >= 0].mean()) if (first >= 0).any() else None,
            "runs_reaching": int((first >= 0).sum()),
            "max_abs_u_in_strategy2": float(np.abs(tr.u[tr.strategy[:, :-1] == 2]).max())
            if (tr.strategy[:, :-1] == 2).any() else None,
        }
    return out


def plot(result: dict[str, Any], sc: scn.Scenario, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    for law, r in result.items():
        t = np.arange(len(r["ms_x"])) * sc.sample_time
        axes[0].semilogy(t, np.maximum(r["ms_x"], 1e-300), label=f"{law} ({r['mode_switches_mean']:.1f} switches)")
        axes[1].semilogy(t, np.maximum(r["chi"], 1e-300), label=law)
    axes[0].set_title(r"$\mathbb{E}\,\|x(k)\|^2$ over runs")
    axes[1].set_title(r"$\|\chi(k)\| = \|\sum_i x^i(k)\|/R$")
    for ax in axes:
        ax.set_xlabel("time [s]" if sc.sample_time != 1.0 else "step k")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.suptitle(f"{sc.name}: switching laws under deception and DoS "
                 f"(alpha={sc.attack.alpha_bar}, beta={sc.attack.beta_bar}, gamma={sc.attack.gamma})")
    fig.savefig(path, dpi=130)
    plt.close(fig)


def cmd_compare(args: argparse.Namespace) -> int:
    sc = scn.load(args.scenario)
    if args.steps is not None or args.seed is not None:
        sc = sc.with_overrides(steps=args.steps, seed=args.seed)
    laws = [w.strip() for w in args.laws.split(",") if w.strip()]
    bad = [w for w in laws if w not in scn.LAWS]
    if not laws or bad:
        raise scn.ScenarioError("--laws", f"must be a comma-separated list of {', '.join(scn.LAWS)}; got {args.laws!r}")
    if sc.supervisor is None and any(w != "time" for w in laws):
        raise scn.ScenarioError("supervisor", "the state and mixed laws need the scenario's supervisor section")
    if args.runs < 1:
        raise scn.ScenarioError("--runs", f"must be >= 1, got {args.runs}")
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
    print(f"{'law':6} {'E||x(N)||^2':>12} {'switches':>9} {'strategy':>9} {'k to ||x||<=' + str(args.reach):>16}")
    for law, r in result.items():
        ttr = "never" if r["time_to_reach_mean_steps"] is None else f"{r['time_to_reach_mean_steps']:.1f}"
        print(f"{law:6} {r['final_ms_x']:12.3g} {r['mode_switches_mean']:9.1f} {r['strategy_changes_mean']:9.2f} "
              f"{ttr:>16}")
    if png is not None:
        print(f"plot: {png}")
    return 0


def add_parser(sub: Any) -> None:
    c = sub.add_parser("compare", help="compare switching laws in the reference simulator",
                       description="E||x(k)||^2, ||chi(k)||, switches, strategy changes and time to reach a "
                       "norm, for each law over R seeded runs (no ROS).")
    c.add_argument("scenario")
    c.add_argument("--laws", default="time,state,mixed")
    c.add_argument("--runs", type=int, default=100)
    c.add_argument("--steps", type=int)
    c.add_argument("--seed", type=int)
    c.add_argument("--reach", type=float, default=1e-3, help="norm whose reaching time is reported")
    c.add_argument("--plot", help="write a PNG like the paper's Figs. 6-8 here")
    c.add_argument("--json", action="store_true")
    c.set_defaults(func=cmd_compare)
