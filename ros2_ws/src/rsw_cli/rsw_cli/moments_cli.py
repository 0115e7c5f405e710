"""`rsw moments`: the exact mean-square curves of a scenario (no Monte Carlo), its steady state, and psi."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from rsw_cli.emit import emit, png_path
from rsw_core import moments
from rsw_core import scenario as scn


def _g(v: Any) -> str:
    return "-" if v is None else f"{v:.6g}"


def _plot_moments(res: dict[str, Any], png: Path) -> None:
    from rsw_tools.plots import plot_moments  # matplotlib only when a figure is asked for

    plot_moments(res, png)


def report(res: dict[str, Any]) -> str:
    ss = res["steady_state"]
    lines = [f"{res['scenario']}: exact moments over {res['steps']} steps ({res['switching']} switching, "
             f"{res['dos']} DoS; {res['jump_states']} jump states, {res['unknowns']} unknowns; "
             f"{1000 * res['seconds']:.1f} ms)",
             f"  E||x(N)||^2 = {_g(res['ms_x'][-1])}, E||xtilde(N)||^2 = {_g(res['ms_xtilde'][-1])}, "
             f"E[x(N)] = [{', '.join(_g(v) for v in res['mean_x'][-1])}]",
             f"  max over k = 0..N of E||xtilde(k)||^2 = {_g(res['sup_ms_xtilde_over_steps'])}"]
    if ss["stable"]:
        lines.append(f"  steady state (period {ss['period']} steps; mean-square radius per period "
                     f"{ss['ms_radius']:.4g}): sup E||xtilde||^2 = {_g(ss['sup_ms_xtilde'])}, "
                     f"sup E||x||^2 = {_g(ss['sup_ms_x'])}")
    else:
        lines.append(f"  NOT mean-square stable: radius of the one-period second-moment map {ss['ms_radius']:.4g} "
                     f">= 1, E||x(k)||^2 grows without bound")
    if "psi" in res:
        if res["psi"] is None:
            lines.append(f"  psi: none ({res['psi_source']})")
        else:
            r = res["psi_over_sup"]
            lines.append(f"  psi = {_g(res['psi'])} ({res['psi_source']}); psi / sup E||xtilde||^2 = {_g(r)}"
                         + ("" if res["psi_holds"] is None else
                            f" (the bound {'holds' if res['psi_holds'] else 'is VIOLATED'})"))
    return "\n".join(lines)


def cmd_moments(args: argparse.Namespace) -> int:
    sc = scn.load(args.scenario)
    if args.steps is not None and not 1 <= args.steps <= scn.MAX_STEPS:
        raise scn.ScenarioError("--steps", f"must be in 1..{scn.MAX_STEPS}, got {args.steps}")
    png = png_path(args.plot)
    res = moments.analyse(sc, args.steps, psi=args.psi, with_psi=not args.no_psi)
    return emit(res, as_json=args.json, report=report, png=png, plot=_plot_moments)


def add_parser(sub: Any) -> None:
    s = sub.add_parser("moments", help="exact E||x(k)||^2 and E||xtilde(k)||^2 (no Monte Carlo), steady state vs psi",
                       description="The attacked loop under Bernoulli (independent or dependent) or Gilbert-Elliott "
                       "attacks with a state-free generator (ball, sphere, constant) and time-dependent switching "
                       "(periodic or random dwell) is a Markov jump linear system: its moments follow a linear "
                       "recursion. Prints E||x(N)||^2, E||xtilde(N)||^2, E[x(N)], the periodic steady state "
                       "(solved directly) and psi beside its supremum. Other attack models are refused: use "
                       "`rsw simulate`.")
    s.add_argument("scenario", help="built-in name or scenario YAML")
    s.add_argument("--steps", type=int, help="override the scenario's steps")
    s.add_argument("--psi", type=float, help="compare with this bound instead of the designed psi")
    s.add_argument("--no-psi", action="store_true", help="skip psi (no LMI solve)")
    s.add_argument("--plot", help="write the exact curves here (.png)")
    s.add_argument("--json", action="store_true", help="print one JSON object (k, ms_x, ms_xtilde, mean_x, "
                   "steady_state, psi, psi_source, psi_over_sup, psi_holds)")
    s.set_defaults(func=cmd_moments)


if __name__ == "__main__":
    sys.exit("use: scripts/rsw moments ...")
