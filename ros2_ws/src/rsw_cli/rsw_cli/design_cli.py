"""`rsw design` and `rsw sweep`: the paper's LMI design from the command line (no rclpy).

Exit codes: 0 feasible and certified, 3 infeasible (or certificate failed), 2 bad input.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from rsw_cli.errors import EXIT_INFEASIBLE, EXIT_OK, EXIT_USAGE, UsageError
from rsw_core import attack_models, lmi, scenario
from rsw_core.scenario import ScenarioError


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def attack_model_note(sc: scenario.Scenario) -> str:
    """What the LMIs assume when the scenario's attacks are not the paper's Bernoulli ones."""
    att, (a, b) = sc.attack, sc.design_rates
    beyond = [note for note in (attack_models.model_of("dos", att.dos).note(att),
                                attack_models.model_of("deception", att.deception).note(att)) if note]
    if att.generator == "adaptive":
        beyond.append("adaptive deception (within the bound, which the theorems cover)")
    if not beyond:
        return ""
    return (f"the LMIs assume independent Bernoulli attacks at alpha_bar = {a}, beta_bar = {b}; this scenario's "
            f"attacks are {', '.join(beyond)}: check them with `rsw stress`")


def _report(r: lmi.Result, sc: scenario.Scenario) -> str:
    what = f"Corollary {r.theorem[len('corollary'):]}" if r.theorem.startswith("corollary") else f"Theorem {r.theorem}"
    lines = [f"scenario {sc.name}: {what} ({r.form} form), solver {r.solver or '-'}, "
             f"status {r.status or '-'}, {r.seconds:.2f} s",
             "  parameters: " + ", ".join(f"{k}={_fmt(v)}" for k, v in r.params.items())]
    lines.append(f"  result: {'FEASIBLE (certified)' if r.feasible else 'INFEASIBLE'}")
    note = attack_model_note(sc)
    if note:
        lines.append(f"  note: {note}")
    if r.K is not None:
        for p, gain in enumerate(r.K):
            head = f"  K_{p + 1} = "
            lines.append(head + np.array2string(np.asarray(gain), precision=4, separator=", ", prefix=head))
    if r.spectral_radius:
        lines.append("  spectral radius of A_p + B_p K_p: " + ", ".join(f"{x:.4f}" for x in r.spectral_radius))
    if r.feasible:
        lines.append(f"  eps = {_fmt(r.eps)}")
        for k, v in r.figures.items():
            if v is not None:
                lines.append(f"  {k} = {_fmt(v)}")
        if r.P is not None:
            lines.append("  min eig P_p: " + ", ".join(f"{float(np.linalg.eigvalsh(p).min()):.6g}" for p in r.P))
    if r.margins:
        lines.append(f"  certificate margins (>= -{r.tol_abs:.2g} passes; -lambda_max of NSD blocks, lambda_min of "
                     f"PSD ones):")
        lines.extend(f"    {k}: {v:.3e}" for k, v in r.margins.items())
    if r.synthesis is not None:
        s = r.synthesis
        lines.append(f"  synthesis LMIs: {'certified' if s.certified else 'not certified'}, eps = {_fmt(s.eps)}, "
                     f"margins " + ", ".join(f"{k}={v:.2e}" for k, v in s.margins.items()))
        if r.feasible:
            lines.append("  (figures above come from the Theorem 1 re-check of the synthesised K)")
    if r.conflicts:
        lines.append("  dropping any one of these groups restores feasibility: " + ", ".join(r.conflicts))
    if r.best_margin is not None:
        lines.append(f"  best margin reached (max over P of -lambda_max, all groups): {r.best_margin:.4g}")
    for sc_note, stated in (("tau_d_star", "tau_d_star"), ("eps", "epsilon")):
        val = r.figures.get(sc_note) if sc_note != "eps" else r.eps
        if r.feasible and r.theorem in ("1", "2") and stated in sc.stated and val is not None:
            lines.append(f"  paper states {stated} = {sc.stated[stated]}, computed {val:.6g}")
    lines.extend(f"  note: {n}" for n in r.notes)
    if r.synthesis is not None:
        lines.extend(f"  note (synthesis): {n}" for n in r.synthesis.notes if n not in r.notes)
    return "\n".join(lines)


def _write(r: lmi.Result, sc: scenario.Scenario, out: str) -> list[str]:
    data = sc.to_dict()
    msgs = []
    assert r.K is not None
    data["controller"]["K"] = [np.asarray(k).tolist() for k in r.K]
    if r.P is not None:  # the certificate's V(x) = x^T P_p x (what the adaptive deception attacks)
        data["controller"]["P"] = [((np.asarray(p) + np.asarray(p).T) / 2).tolist() for p in r.P]
    data["name"] = f"{sc.name}_thm{r.theorem}" if r.theorem in ("1", "2") else f"{sc.name}_{r.theorem}"
    data["description"] = (sc.description + f" Gains/figures from rsw design (Theorem {r.theorem}, {r.form} form).")
    stated: dict[str, float] = {}
    if r.eps is not None:
        stated["epsilon"] = float(r.eps)
    for k in ("tau_d_star", "psi", "ell"):
        v = r.figures.get(k)
        if v is not None:
            stated[k] = float(v)
    data["stated"] = stated
    if r.theorem == "3" and r.Q is not None:
        # Mixed switching: Q_p and mu for phi(k); tau_d1 >= tau_d1*, tau_d2 <= tau_d2* (an integer >= 0).
        data["stated"] = {k: v for k, v in stated.items() if k == "epsilon"}
        mu = float(r.params["mu"])
        t1 = r.figures.get("tau_d1_star")
        t2 = r.figures.get("tau_d2_star")
        tau_d2 = max(0, math.floor(t2 + 1e-12)) if t2 is not None else 0
        data["supervisor"] = {"Q": [np.asarray(q).tolist() for q in r.Q], "mu": mu, "tau_d2": tau_d2}
        sw = data.setdefault("switching", {})
        sw.update(law="mixed", kind="periodic")
        sw.pop("dwell_max", None)
        need = max(1, math.ceil((t1 or 1) - 1e-12))
        if sw.get("dwell", 10) < need:
            msgs.append(f"switching.dwell (tau_d1) raised from {sw.get('dwell', 10)} to {need} = ceil(tau_d1*)")
            sw["dwell"] = need
        msgs.append(f"switching.law set to mixed; supervisor: mu = {mu}, tau_d2 = {tau_d2} (tau_d2* = {t2:.4g})"
                    if t2 is not None else f"switching.law set to mixed; supervisor mu = {mu}")
    elif "tau_d_star" in stated:
        need = max(1, math.ceil(stated["tau_d_star"] - 1e-12))
        sw = data.setdefault("switching", {})
        if sw.get("dwell", 10) < need:
            msgs.append(f"switching.dwell raised from {sw.get('dwell', 10)} to {need} = ceil(tau_d*)")
            sw["dwell"] = need
            if sw.get("kind") == "random" and sw.get("dwell_max", 0) < need:
                sw["dwell_max"] = 2 * need
    scenario.from_dict(data)  # validate before writing
    Path(out).write_text(scenario.from_dict(data).to_yaml())
    return msgs


def cmd_design(args: argparse.Namespace) -> int:
    sc = scenario.load(args.scenario)
    if args.corollary is not None and args.theorem not in (None, 1):
        raise UsageError("--corollary cannot be combined with --theorem 2 or 3")
    theorem = args.theorem or 1
    kw: dict[str, Any] = {"form": args.form, "solver": args.solver}
    if theorem == 3 and args.corollary is None:
        kw.update(lam=args.lam, mu=args.mu if args.mu is not None else 1.05, mu1=args.mu1, mu2=args.mu2)
    elif args.mu is not None:
        kw["mu"] = args.mu
    if theorem in (2, 3) and args.corollary is None:  # seconds, not a blink: say what is going on
        print(f"rsw design: solving Theorem {theorem}'s LMIs for {sc.name} ({sc.n_modes} modes, n_x = {sc.n_x}) ...",
              file=sys.stderr, flush=True)
    r = lmi.design(sc, theorem=theorem, corollary=args.corollary, **kw)
    msgs: list[str] = []
    if r.feasible and args.write:
        try:
            msgs = _write(r, sc, args.write)
        except (OSError, ScenarioError) as exc:
            raise UsageError(f"--write {args.write}: {exc}") from exc
        msgs.append(f"wrote {args.write}")
    if args.json:
        obj = r.to_json()
        obj["scenario"] = sc.name
        obj["written"] = msgs
        obj["attack_model_note"] = attack_model_note(sc) or None
        print(json.dumps(obj, indent=None))
    else:
        print(_report(r, sc))
        for m in msgs:
            print(f"  {m}")
    return EXIT_OK if r.feasible else EXIT_INFEASIBLE


def _values(text: str) -> list[float]:
    try:
        if ":" in text:  # start:stop:step
            a, b, c = (float(x) for x in text.split(":"))
            n = round((b - a) / c) + 1
            return [round(a + i * c, 12) for i in range(n)]
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise UsageError(f"--values must be a comma list or start:stop:step, got {text!r}") from None


def _check_sweep_values(sc: scenario.Scenario, param: str, vals: list[float]) -> None:
    """Every sweep value is checked before the first point is solved; all bad ones named at once."""
    if not vals:
        raise UsageError("--values", "is empty")
    a0, b0 = sc.design_rates
    bad = []
    for v in vals:
        if not math.isfinite(v) or v < 0 or (param != "gamma" and v > 1):
            bad.append(f"{v:g} is out of range (allowed: {'[0, 1]' if param != 'gamma' else '>= 0'})")
        elif sc.attack.dependent and param in ("alpha", "beta") and (v + (b0 if param == "alpha" else a0)) > 1:
            bad.append(f"{v:g} makes alpha_bar + beta_bar > 1, which dependent attacks (attack.dependent) forbid")
    if bad:
        raise UsageError("--values", f"for --param {param}: " + "; ".join(bad))


EXACT_COLS = ["exact_sup_ms_xtilde", "psi_over_exact"]


def cmd_sweep(args: argparse.Namespace) -> int:
    sc = scenario.load(args.scenario)
    vals = _values(args.values)
    _check_sweep_values(sc, args.param, vals)
    if args.exact:
        from rsw_core import moments

        moments.check_covered(sc)
    if args.cluster is not None:
        from rsw_analysis import cluster

        cluster.parse(args.cluster)  # a bad value is an error before anything starts
    # tqdm is off when stderr is not a terminal (disable=None): no control characters in a redirected stream.
    with tqdm(total=len(vals), desc=f"sweep {args.param}", unit="point", file=sys.stderr,
              disable=True if args.no_progress else None, leave=False) as bar:
        def progress(i: int, n: int) -> None:
            bar.update(i - bar.n)

        if args.cluster is None:
            rows = lmi.sweep(sc, args.param, vals, theorem=args.theorem, form=args.form, solver=args.solver,
                             progress=progress)
        else:
            rows = cluster.sweep_blocks(args.cluster, sc, args.param, vals, theorem=args.theorem, form=args.form,
                                        solver=args.solver, progress=progress)
    if args.exact:
        moments.beside_sweep(sc, args.param, rows)
    cols = [args.param, "feasible", "eps", "psi", "ell", "tau_d_star", *(EXACT_COLS if args.exact else []),
            *(["worker"] if args.cluster is not None else []), "seconds"]
    if args.json:
        print(json.dumps({"scenario": sc.name, "param": args.param, "theorem": args.theorem, "rows": rows}))
    elif args.csv:
        buf = io.StringIO()
        wr = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore")
        wr.writeheader()
        wr.writerows(rows)
        print(buf.getvalue(), end="")
    else:
        print("  ".join(f"{c:>11}" for c in cols[:-1]))
        for row in rows:
            print("  ".join(f"{_fmt(row[c]):>11}" for c in cols[:-1]))
    return EXIT_OK if all(r["feasible"] for r in rows) else EXIT_INFEASIBLE


def _theorem(text: str) -> int:
    if text not in ("1", "2", "3"):
        raise argparse.ArgumentTypeError(f"must be 1, 2 or 3, got {text!r}")
    return int(text)


class _Parser(argparse.ArgumentParser):
    """Bad arguments: `rsw <cmd>: error: <message>` and exit 2, as everywhere else."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_USAGE, f"rsw {self.prog.split()[-1]}: error: {message}\n")


def add_parsers(subparsers: Any) -> None:
    d = subparsers.add_parser("design", help="check (Thm 1, Cor 1-3, Thm 3) or synthesise (Thm 2) gains via LMIs",
                              description=__doc__)
    d.add_argument("scenario", help="built-in scenario name or YAML path")
    d.add_argument("--theorem", type=_theorem, default=None, help="1 (check K, default), 2 (synthesise), 3 (mixed)")
    d.add_argument("--corollary", type=_theorem, default=None, help="1 non-switched, 2 DoS only, 3 deception only")
    d.add_argument("--form", choices=lmi.FORMS, default="derived", help="LMIs re-derived (default) or as printed")
    d.add_argument("--json", action="store_true", help="print one JSON object")
    d.add_argument("--write", metavar="OUT.yaml", help="save a scenario with the designed gains and figures")
    d.add_argument("--solver", choices=("CLARABEL", "SCS"), default=None, help="default Clarabel, SCS fallback")
    d.add_argument("--lam", type=float, default=1.0, help="Theorem 3 lambda (default 1, paper Ex. 2/3)")
    d.add_argument("--mu", type=float, default=None,
                   help="Theorems 1/2: overrides design.mu; Theorem 3: mu (default 1.05, paper Ex. 2)")
    d.add_argument("--mu1", type=float, default=1.1, help="Theorem 3 mu1 (default 1.1)")
    d.add_argument("--mu2", type=float, default=1.7, help="Theorem 3 mu2 (default 1.7)")
    d.set_defaults(func=cmd_design)
    s = subparsers.add_parser("sweep", help="psi and ell against alpha, beta or gamma (paper Tables 1-3)",
                              description="Theorem 1 (the scenario's K) or Theorem 2 (re-synthesised K) at each value "
                              "of one attack parameter, the others at the scenario's values: feasibility, eps, psi, "
                              "ell, tau_d*. Theorem 1 compiles one problem and reuses it across points. Every value "
                              "is checked before the first point is solved. Exit 0 all feasible, 3 some infeasible.")
    s.add_argument("scenario", help="built-in scenario name or YAML path")
    s.add_argument("--param", choices=("alpha", "beta", "gamma"), required=True,
                   help="the attack parameter to sweep (alpha_bar, beta_bar or the deception bound gamma)")
    s.add_argument("--values", required=True, help="comma list, or start:stop:step")
    s.add_argument("--theorem", type=int, choices=(1, 2), default=1, help="1: scenario K (default), 2: re-synthesise")
    s.add_argument("--form", choices=lmi.FORMS, default="derived", help="LMIs re-derived (default) or as printed")
    s.add_argument("--solver", choices=("CLARABEL", "SCS"), default=None, help="default Clarabel, SCS fallback")
    g = s.add_mutually_exclusive_group()
    g.add_argument("--json", action="store_true", help="print one JSON object (rows)")
    g.add_argument("--csv", action="store_true", help="print the rows as CSV")
    s.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    s.add_argument("--exact", action="store_true", help="beside psi, the exact steady-state sup E||xtilde||^2 "
                   "at each value (rsw moments, for the row's gains) and psi over it")
    s.add_argument("--cluster", metavar="ADDRESS", help="blocks of points on a Dask cluster: local[:N] or a scheduler "
                   "address (docs/CLUSTER.md); rows as a local sweep's, plus the worker that solved each")
    s.set_defaults(func=cmd_sweep)


def main(argv: list[str] | None = None) -> int:
    p = _Parser(prog="rsw")
    sub = p.add_subparsers(dest="cmd", required=True, parser_class=_Parser)
    add_parsers(sub)
    args = p.parse_args(argv)
    from rsw_cli.cli import dispatch

    return dispatch(args.cmd, args)


if __name__ == "__main__":
    sys.exit(main())
